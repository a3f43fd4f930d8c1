"""Every bad input is one clear line (exit 2) naming the key or value and what is allowed,
before any work starts: a study's conditions, --seeds, --udp, settings, a log's cells, an empty
log, a header without rows, a stream's header."""

from __future__ import annotations

import io

import pandas as pd
import pytest

from contactbench.cli.main import main

LOG = {"time": [0.02, 0.04, 0.06], "x": 0.0, "y": 0.1, "phi": -1.5, "fx": 0.0, "fy": 0.0, "tau": 0.0}


def one_line(argv: list[str], capsys) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:     # argparse's refusals of an option's value
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "Traceback" not in err
    return err.splitlines()[-1]


def test_an_unknown_key_of_a_condition_is_named_with_its_file(tmp_path, capsys):
    config = tmp_path / "study.toml"
    config.write_text('tasks = ["paper"]\n[[conditions]]\nname = "biased"\nbais = 2.0\n')
    line = one_line(["study", "--config", str(config), "--out", str(tmp_path / "st")], capsys)
    assert f"study configuration {config}: condition 'biased': unknown key 'bais'; did you mean 'bias'?" in line
    assert not (tmp_path / "st").exists()


@pytest.mark.parametrize("argv, expected", [
    (["study", "--seeds", "a,b"], "argument --seeds: expected comma-separated whole numbers >= 0 (1,2,3), got 'a,b'"),
    (["study", "--seeds", "1,-2"], "argument --seeds: expected comma-separated whole numbers >= 0"),
    (["stream", "--model", "m", "--udp", "nonsense"], "argument --udp: expected HOST:PORT with a port from 0 to 65535"),
    (["stream", "--model", "m", "--udp", "host:99999"], "argument --udp: expected HOST:PORT"),
])
def test_an_option_s_bad_value_is_one_line(argv, expected, capsys):
    assert expected in one_line(argv, capsys)


@pytest.mark.parametrize("flags, expected", [
    (["--sim-mu", "-1"], "--sim-mu must be a number >= 0, got -1.0"),
    (["--mass-spread", "2"], "--mass-spread must be a number in [0, 0.9], got 2.0"),
    (["--noise-sigma", "0"], "--noise-sigma must be a number > 0, got 0.0"),
])
def test_a_condition_flag_s_bad_value_is_named_by_the_flag(flags, expected, tmp_path, capsys):
    """The command's words, not the field it sets ('mu' of Conditions), and nothing is written."""
    line = one_line(["generate", "--out", str(tmp_path / "ds"), "--episodes", "2", *flags], capsys)
    assert expected in line and "parameter of Conditions" not in line
    assert not (tmp_path / "ds").exists()


def test_settings_are_checked_when_read_by_their_own_names(tmp_path, capsys):
    settings = tmp_path / "s.toml"
    settings.write_text("svm_max_train = -3\n")
    # a dataset that does not exist: the settings are refused before any data is read
    line = one_line(["compare", "--data", str(tmp_path / "none"), "--settings", str(settings), "--methods", "svm"],
                    capsys)
    assert line.endswith(f"settings {settings}: The 'svm_max_train' parameter of settings must be an integer >= 3. "
                         "Got -3 instead.")
    settings.write_text("mlp_hidden = [64, 0]\n")
    assert "'mlp_hidden' parameter of settings" in one_line(
        ["train", "--data", str(tmp_path / "none"), "--method", "mlp", "--settings", str(settings)], capsys)


@pytest.mark.parametrize("content, expected", [
    ("", "is empty: a log needs a header"),
    ("time,x,y,phi,fx,fy,tau\n", "the log has a header but no rows"),
    ("time,x,y,phi,fx,fy,tau\n0.02,0,0.1,-1.5,0,0,0\n0.04,0,0.1,-1.5,oops,0,0\n",
     "column 'fx', row 1 (line 3 of a CSV file): 'oops' is not a number"),
])
def test_a_log_that_cannot_be_read_is_one_line(content, expected, tmp_path, capsys, trained):
    log = tmp_path / "log.csv"
    log.write_text(content)
    assert expected in one_line(["classify", "--model", str(trained), "--log", str(log)], capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_a_stream_without_the_schema_s_columns_is_refused(trained, monkeypatch, capsys):
    text = pd.DataFrame(LOG).drop(columns="tau").to_csv(index=False)
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    line = one_line(["stream", "--model", str(trained)], capsys)
    assert "the stream's header has no column 'tau'" in line
    monkeypatch.setattr("sys.stdin", io.StringIO(pd.DataFrame(LOG).to_csv(index=False)))
    assert main(["stream", "--model", str(trained)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "time,trial,state,p,latency_us"


@pytest.mark.parametrize("text, expected", [
    ("episodes = 'many'\n", "episodes: input should be a valid integer, got 'many'"),
    ("episodes = 3\n", "episodes: input should be greater than or equal to 7, got 3"),
    ("dataset_seeds = [1, 2.5]\n", "dataset_seeds[1]: input should be a valid integer, got 2.5"),
    ("workres = 2\n", "unknown key 'workres'; did you mean 'workers'?"),
    ("training_seeds_on = 'each'\n", "training_seeds_on: input should be 'first', 'every' or 'all', got 'each'"),
    ("[settings]\nmlp_epoch = 3\n", "[settings]: unknown key 'mlp_epoch'; did you mean 'mlp_epochs'?"),
    ("[settings]\nmlp_hidden = 64\n", "[settings]: mlp_hidden: input should be a valid list, got 64"),
    ("[[conditions]]\nname = 'b'\nbias = 'big'\n", "condition 'b': bias: input should be a valid number, got 'big'"),
    ("[[conditions]]\nname = 'b'\nfield = 1\n", "condition 'b': field: input should be a valid boolean, got 1"),
    ("[[conditions]]\nname = 'b'\nholdout = 'wiggle'\n", "condition 'b': holdout: input should be 'tilted'"),
    ("[[conditions]]\nname = 'b'\npolicy_share = 2.0\n", "condition 'b': policy_share: input should be less than or equal to 1"),
])
def test_an_ill_typed_or_unknown_key_is_one_line_naming_the_file_and_the_key(text, expected, tmp_path, capsys):
    config = tmp_path / "study.toml"
    config.write_text(text)
    line = one_line(["study", "plan", str(config)], capsys)
    assert f"study configuration {config}: {expected}" in line


def test_the_reference_of_a_task_file_s_keys_is_generated_from_its_typed_model(capsys):
    from pathlib import Path

    from contactbench.cli.main import main
    from contactbench.taskfile import TaskFile, reference

    assert (Path(__file__).parents[1] / "docs" / "task-keys.md").read_text() == reference(), \
        "regenerate it: contactbench task keys > docs/task-keys.md"
    assert main(["task", "keys"]) == 0 and capsys.readouterr().out == reference()
    assert all(f.description for f in TaskFile.model_fields.values())


def test_the_reference_of_keys_is_generated_from_the_typed_model():
    from pathlib import Path

    from contactbench.study.keys import StudyKeys, reference

    assert (Path(__file__).parents[1] / "docs" / "study-keys.md").read_text() == reference(), \
        "regenerate it: contactbench study keys > docs/study-keys.md"
    # every key of the configuration is typed, with a default and a description
    from dataclasses import fields

    from contactbench.study import StudyConfig

    assert {f.name for f in fields(StudyConfig)} == set(StudyKeys.model_fields)
    assert all(f.description for f in StudyKeys.model_fields.values())
