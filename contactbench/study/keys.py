"""The study configuration's keys as typed records (pydantic): every key's type, default and
one-line description, checked before anything runs, and the reference of keys generated from them.

:class:`StudyKeys` is a configuration file's top level (after its ``base`` chain is merged, see
:meth:`~contactbench.study.config.StudyConfig.from_toml`), with its ``[settings]``
(:class:`SettingsKeys`), ``[tuning]`` (:class:`TuningKeys`) and ``[[conditions]]``
(:class:`ConditionKeys`) tables. :func:`check_keys` validates plain data against them and turns
the first problem into one line naming the key, what it got and what is allowed (an unknown key
with its close match); the cross-key rules (a condition's tasks and seeds, a plan of the right
task) are :class:`~contactbench.study.config.StudyConfig`'s. A condition's simulation keys are
the fields of :class:`~contactbench.datasets.conditions.Conditions`, typed and described from
that class (one source). :func:`reference` is the Markdown of ``docs/study-keys.md``
(``contactbench study keys`` prints it; a test keeps the file equal to it).
"""

from __future__ import annotations

import dataclasses
import json
import re
import types
import typing
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, StrictStr, ValidationError, create_model

from contactbench.datasets.conditions import NOISE_MODELS, SENSED_WRENCHES, Conditions
from contactbench.datasets.engines import ENGINES
from contactbench.datasets.episodes import KIND_WEIGHTS
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import DEFAULT_METHODS, Settings
from contactbench.names import suggestion
from contactbench.study.tuning import SELECT

__all__ = ["StudyKeys", "ConditionKeys", "SettingsKeys", "TuningKeys", "LogReadingKeys", "check_keys", "reference", "FILE_KEYS"]

_FORBID = ConfigDict(extra="forbid")
_SETTINGS = Settings()

# keys a configuration file may hold beside the study's own, merged before the check
FILE_KEYS = {"base": "a configuration file this one starts from (relative to it): its keys, then these",
             "base_conditions": "with base: false leaves the base's [[conditions]] out (default true)"}


class SettingsKeys(BaseModel):
    """``[settings]``: the learned methods' sizes (:class:`~contactbench.evaluation.methods.Settings`,
    whose own checks bound each value)."""

    model_config = _FORBID
    svm_max_train: StrictInt = Field(_SETTINGS.svm_max_train, description="training rows of the exact SVM (a stratified subsample)")
    hgb_max_iter: StrictInt = Field(_SETTINGS.hgb_max_iter, description="boosting iterations of the gradient-boosted trees")
    mlp_hidden: list[StrictInt] = Field(list(_SETTINGS.mlp_hidden), description="the MLP's hidden layer widths")
    mlp_epochs: StrictInt = Field(_SETTINGS.mlp_epochs, description="the MLP's epochs at most (early stopping on the validation episodes)")
    gru_window: StrictInt = Field(_SETTINGS.gru_window, description="the GRU's samples of history per prediction")
    gru_hidden: StrictInt = Field(_SETTINGS.gru_hidden, description="the GRU's hidden units")
    gru_epochs: StrictInt = Field(_SETTINGS.gru_epochs, description="the GRU's epochs at most (early stopping on the validation episodes)")
    particles: StrictInt = Field(_SETTINGS.particles, description="particles of the particle filter")
    seed: StrictInt = Field(_SETTINGS.seed, description="the training seed of a lone fit (a study's cells use their own)")
    params: dict[str, dict] = Field({}, description="method → estimator parameters set on top of the sizes (a search's choices, or yours)")


class TuningKeys(BaseModel):
    """``[tuning]``: the validation search (:class:`~contactbench.study.tuning.TuningConfig`)."""

    model_config = _FORBID
    grid: dict[str, dict[str, list]] = Field({}, description="method → parameter → values to try (the first ones are the defaults; \"none\" is None)")
    trials: StrictInt = Field(8, ge=1, description="candidates per method: the budget, in fits")
    trials_per_name: dict[str, StrictInt] = Field({}, description="method → its own number of candidates")
    episodes: StrictInt = Field(160, ge=1, description="training episodes of each search fit (a seeded subset)")
    select: Literal[SELECT] = Field("hard_ambiguity_accuracy", description="the validation score that chooses")
    seed: StrictInt = Field(0, description="seed of the candidates' draw and of the episode subset")


def _markdown(doc: str) -> str:
    """A docstring's first paragraph as Markdown (reST roles and double backquotes made plain)."""
    text = " ".join((doc or "").split("\n\n")[0].split())
    text = re.sub(r":\w+:`~?([\w.]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text)
    text = text.replace("None", "unset") if "None:" in text else text
    return text.replace("``", "`")


def _attributes(doc: str) -> dict[str, str]:
    """``name → first line of its description`` of a numpydoc ``Attributes`` section."""
    out, name = {}, None
    for line in doc.split("Attributes", 1)[-1].splitlines():
        head = re.match(r"^    (\w+) : ", line)
        if head:
            name = head.group(1)
        elif name and line.startswith("        ") and name not in out:
            out[name] = line.strip().rstrip(".")
    return out


_CONDITION_TYPES = {"noise": Literal[NOISE_MODELS], "sensed": Literal[SENSED_WRENCHES], "engine": Literal[ENGINES]}


def _simulation_fields() -> dict:
    """The pydantic fields of a condition's simulation keys: :class:`Conditions`' fields, unset by default."""
    text = _attributes(Conditions.__doc__ or "")
    hints = typing.get_type_hints(Conditions)
    out = {}
    for f in dataclasses.fields(Conditions):
        kind = _CONDITION_TYPES.get(f.name) or (StrictFloat if float in typing.get_args(hints[f.name]) + (hints[f.name],)
                                                else StrictStr)
        default = "the install's" if f.name == "engine" else f.default
        out[f.name] = (kind | None, Field(None, description=_markdown(text.get(f.name, f.name)),
                                          json_schema_extra={"shown": default}))
    return out


class LogReadingKeys(BaseModel):
    """``log_reading``: how a condition's labelled log is read (the options of ``contactbench
    classify``, :func:`~contactbench.datasets.robotlog.read_log`)."""

    model_config = _FORBID
    sensor_pose: list[StrictFloat | StrictInt] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                                                       description="the sensor frame in the gripper frame [m, m, rad]")
    tare: StrictInt = Field(0, ge=0, description="subtract each trial's mean wrench over its first K samples (0: none)")
    angles: Literal["rad", "deg"] = Field("rad", description="the unit of the log's phi")
    skip_bad: StrictBool = Field(False, description="drop rows with NaN or inf (and say how many) instead of refusing the log")
    peg_mass: StrictFloat | StrictInt = Field(0.0, ge=0, description="the peg's mass whose weight is removed from the wrench [kg]")
    peg_com: list[StrictFloat | StrictInt] = Field([0.0, 0.0], min_length=2, max_length=2,
                                                   description="the peg's centre of mass in the gripper frame [m]")


class _LoopKeys(BaseModel):
    """The keys of a condition that are the study's, not the simulation's."""

    model_config = _FORBID
    name: StrictStr = Field(description="the group's name, `TASK@NAME` (no '@' or '/')")
    tasks: list[StrictStr] | None = Field(None, description="the study's tasks it runs on (default: the first)")
    seeds: StrictInt = Field(1, ge=1, description="on how many of the study's dataset seeds, the first ones")
    methods: list[StrictStr] | None = Field(None, description="some of the study's methods (default: all)")
    field: StrictBool = Field(False, description="trained on the nominal dataset of the same seed, scored on this one's")
    transfer: StrictStr | None = Field(None, description="a task (file or name): trained on the study task, scored on this one")
    holdout: Literal[tuple(KIND_WEIGHTS)] | None = Field(None, description="a motion family left out of training and scored alone")
    trained_on: StrictStr | None = Field(None, description="another condition: trained on its dataset of the same seed")
    train_episodes: StrictInt | None = Field(None, ge=1, description="a point of the learning curve: trained on this many nominal training episodes")
    policy: StrictStr | None = Field(None, description="a plan file: the datasets are executions of it (what execution visits)")
    policy_share: StrictFloat | None = Field(None, gt=0, le=1, description="with policy: the share of episodes executed, the rest scripted", json_schema_extra={"shown": 1.0})
    explore: StrictFloat | None = Field(None, ge=0, le=1, description="with policy: the share of decisions that run a neighbour's operator", json_schema_extra={"shown": 0.2})
    execute: StrictStr | None = Field(None, description="a plan file: an execution group, every model deployed in its executions")
    execute_episodes: StrictInt | None = Field(None, ge=1, description="with execute: executions per dataset seed", json_schema_extra={"shown": 100})
    log: StrictStr | None = Field(None, description="a labelled robot log (CSV or Parquet): trained and scored on its trials, split by trial; with field, every trial scored")
    log_reading: LogReadingKeys | None = Field(None, description="with log: how it is read ([conditions.log_reading], below)")


ConditionKeys = create_model("ConditionKeys", __base__=_LoopKeys, **_simulation_fields())
ConditionKeys.__doc__ = ("``[[conditions]]``: a named departure from the model's assumptions, a protocol or a group "
                         "of executions (:class:`~contactbench.study.config.StudyConfig`).")


class StudyKeys(BaseModel):
    """A study configuration's top level (see :class:`~contactbench.study.config.StudyConfig`)."""

    model_config = _FORBID
    tasks: list[StrictStr] = Field(["paper"], min_length=1, description="task files or built-in names")
    dataset_seeds: list[StrictInt] = Field([1, 2, 3, 4, 5], min_length=1, description="one dataset per task and seed")
    episodes: StrictInt = Field(700, ge=7, description="episodes per dataset (70 % train, 15 % validation, 15 % test)")
    training_seeds: list[StrictInt] = Field([0, 1, 2], min_length=1, description="training seeds of the learned and hybrid methods")
    training_seeds_on: Literal["first", "every", "all"] = Field(
        "first", description="where they all run: the first dataset seed, every one, or every group's too")
    methods: list[StrictStr] = Field(list(DEFAULT_METHODS), min_length=1, description="the methods, by their registry names")
    settings: SettingsKeys = Field(SettingsKeys(), description="the learned methods' sizes ([settings])")
    rate: StrictFloat = Field(50.0, gt=0, description="samples per second of the datasets [Hz]")
    deviations: Literal["rigid", "per-vertex"] = Field("rigid", description="how the block's deviations are drawn")
    n_boot: StrictInt = Field(1000, ge=10, description="bootstrap draws of every interval")
    workers: StrictInt = Field(2, ge=1, description="processes that generate and run the cells")
    conditions: list[ConditionKeys] = Field([], description="the groups beside the nominal ones ([[conditions]])")
    base_only: list[StrictStr] = Field([], description="methods run on the nominal groups only")
    tuning: TuningKeys | None = Field(None, description="the validation search, run first ([tuning]; none: the settings as they are)")
    tuning_from: StrictStr | list[StrictStr] = Field(
        "", description="finished search records whose choices hold (no search runs)")


def _where(loc: tuple, data: dict) -> tuple[str, str]:
    """A key's place as a user writes it: the table it is in (``condition 'bias-2x': ``,
    ``[settings]: ``, empty at the top level) and the key's path inside it."""
    table, rest = "", list(loc)
    if rest[:1] == ["conditions"] and len(rest) > 1 and isinstance(rest[1], int):
        k = rest[1]
        found = data.get("conditions")
        c = found[k] if isinstance(found, (list, tuple)) and k < len(found) else None
        name = c.get("name") if isinstance(c, dict) and isinstance(c.get("name"), str) else None
        table, rest = (f"condition {name!r}: " if name else f"condition {k + 1}: "), rest[2:]
    elif rest[:1] in (["settings"], ["tuning"]) and len(rest) > 1:
        table, rest = f"[{rest[0]}]: ", rest[1:]
    path = ""
    for part in rest:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return table, path or "conditions"


def _known(loc: tuple) -> list[str]:
    """The keys allowed where an unknown one stands: the top level's, or its table's (the tables'
    own values are free-form: a tuning grid, a method's parameters)."""
    tables = {"settings": SettingsKeys, "tuning": TuningKeys, "conditions": ConditionKeys}
    if loc[:1] == ("conditions",) and "log_reading" in loc[2:-1]:
        return sorted(LogReadingKeys.model_fields)
    return sorted((tables[loc[0]] if len(loc) > 1 else StudyKeys).model_fields)


def check_keys(data: dict) -> StudyKeys:
    """``data`` (a configuration's tables) as :class:`StudyKeys`; the first problem raises
    :class:`~contactbench.errors.ContactBenchError` in one line (``study configuration: ...``)."""
    try:
        return StudyKeys.model_validate(data)
    except ValidationError as exc:
        error = exc.errors()[0]
        loc = tuple(p for p in error["loc"] if not (isinstance(p, str) and "[" in p))   # no union-branch names
        table, where = _where(loc, data)
        if error["type"] == "extra_forbidden":
            known = _known(loc)
            raise ContactBenchError(f"study configuration: {table}unknown key {where!r}{suggestion(str(loc[-1]), known)} "
                                    f"(known: {', '.join(known)})") from None
        raise ContactBenchError(f"study configuration: {table}{where}: {error['msg'][0].lower()}{error['msg'][1:]}, "
                                f"got {error['input']!r}") from None


def _type_name(annotation) -> str:
    """A key's type as a TOML user reads it."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation is type(None):
        return "none"
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(f'"{a}"' for a in args)
    if origin is list:
        return f"list of {_type_name(args[0])}" if args else "list"
    if origin is dict:
        return "table"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table (below)"
    return {"str": "string", "int": "integer", "float": "number", "bool": "true or false"}.get(
        getattr(annotation, "__name__", str(annotation)), str(annotation))


def _rows(model: type[BaseModel]) -> list[str]:
    rows = ["| key | type | default | description |", "|---|---|---|---|"]
    for name, f in model.model_fields.items():
        extra = f.json_schema_extra or {}
        if "shown" in extra:       # the value an unset key stands for
            shown = {"the install's": "the install's engine", None: "unset"}.get(extra["shown"]) or f"`{json.dumps(extra['shown'])}`"
        elif f.is_required():
            shown = "required"
        elif isinstance(f.default, BaseModel):
            shown = "its defaults"
        elif f.default is None:
            shown = "unset"
        else:
            shown = f"`{json.dumps(f.default, ensure_ascii=False)}`"
        rows.append(f"| `{name}` | {_type_name(f.annotation)} | {shown} | {f.description or ''} |")
    return rows


def reference() -> str:
    """The Markdown reference of every key (``docs/study-keys.md``)."""
    lines = ["# The study configuration's keys", "",
             "Generated from the typed model (`contactbench/study/keys.py`) by `contactbench study keys`; a test keeps "
             "this file equal to it. A configuration is a TOML file (`benchmarks/study.toml` is the canonical one); an "
             "unknown or ill-typed key is one error naming the file, the key and what is allowed.", "",
             "## The top level", "", *_rows(StudyKeys), "",
             "A configuration file may also hold:", ""]
    lines += [f"- `{k}`: {v}" for k, v in FILE_KEYS.items()]
    for title, model in (("`[settings]`", SettingsKeys), ("`[tuning]`", TuningKeys), ("`[[conditions]]`", ConditionKeys),
                         ("`[conditions.log_reading]`", LogReadingKeys)):
        lines += ["", f"## {title}", "", _markdown(model.__doc__), "", *_rows(model)]
    return "\n".join(lines) + "\n"

