"""`contactbench ui start|stop`: the MLflow UI started in a process group of its own, and every
process of that group stopped, from any shell (contactbench.serving.ui)."""

from __future__ import annotations

import os
import socket
import urllib.request

import pytest

from contactbench.cli.main import main
from contactbench.serving.ui import group_alive

pytest.importorskip("mlflow")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_the_ui_starts_answers_and_stops_with_every_process(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mlflow.db").write_bytes(b"")       # an empty sqlite store: the server migrates it
    port = _free_port()
    assert main(["ui", "start", "--store", ".", "--port", str(port)]) == 0
    pgid = int((tmp_path / "mlflow-ui.pid").read_text())
    try:
        assert os.getpgid(pgid) == pgid                # the leader of a group of its own
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
            assert page.status == 200
        assert "another server answers there" in _refused(["ui", "start", "--store", ".", "--port", str(port),
                                                            "--pidfile", "second.pid"], capsys)
        assert not (tmp_path / "second.pid").exists()
    finally:
        assert main(["ui", "stop"]) == 0
    assert not group_alive(pgid)
    assert not (tmp_path / "mlflow-ui.pid").exists()
    assert "stopped process group" in capsys.readouterr().out
    assert "no such file" in _refused(["ui", "stop"], capsys)


def _refused(argv, capsys) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err
