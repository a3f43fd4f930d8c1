"""Reading a study configuration: its file with its ``base`` chain merged (:func:`read_config`),
the files it names made absolute or relative (:func:`task_paths`), and the rules between a
condition's keys that a type cannot say (:func:`check_loop`, :func:`check_log`; the types and
ranges are :mod:`~contactbench.study.keys`'). :class:`~contactbench.study.config.StudyConfig`
is what is read.
"""

from __future__ import annotations

from pathlib import Path

from contactbench.datasets.labelled import LOG_SUFFIXES
from contactbench.errors import ContactBenchError
from contactbench.execution.plan import Plan
from contactbench.files import read_toml, resolve_recorded
from contactbench.task import Task

__all__ = ["read_config", "task_paths", "check_loop", "check_log", "is_task_file", "CONDITION_KEYS"]

# a condition's keys that are not dataset options
CONDITION_KEYS = ("name", "tasks", "transfer", "field", "seeds", "methods", "holdout", "trained_on", "train_episodes",
                  "execute", "execute_episodes", "log", "log_reading")


def is_task_file(task: str) -> bool:
    """Whether a task is named by its file (else by a built-in name)."""
    return str(task).endswith(".toml")


_FILE_KEYS = ("tuning_from",)   # top-level keys that name a file or a list of files (read and recorded as task files are)
_CONDITION_FILE_KEYS = ("policy", "execute", "log")   # a condition's keys that name a plan or a log file, likewise


def task_paths(d: dict, convert) -> dict:
    """``d`` (a configuration's data) with ``convert`` applied to every file it names: the
    ``tasks`` entries and the conditions' ``transfer`` that end in ``.toml``, their plan and log
    files, and ``tuning_from``. A value of another type is left as it is, for the typed check
    (:func:`~contactbench.study.keys.check_keys`) to refuse by name."""
    d = dict(d)

    def files(v):
        return convert(v) if isinstance(v, str) else [convert(f) if isinstance(f, str) else f for f in v] \
            if isinstance(v, (list, tuple)) else v

    for k in _FILE_KEYS:
        if d.get(k):
            d[k] = files(d[k])
    if isinstance(d.get("tasks"), (list, tuple)):
        d["tasks"] = [convert(t) if isinstance(t, str) and is_task_file(t) else t for t in d["tasks"]]
    if isinstance(d.get("conditions"), (list, tuple)):
        d["conditions"] = [c if not isinstance(c, dict) else
                           {**c, **({"transfer": convert(c["transfer"])} if isinstance(c.get("transfer"), str)
                                    and is_task_file(c["transfer"]) else {}),
                            **{k: convert(c[k]) for k in _CONDITION_FILE_KEYS if c.get(k) and isinstance(c[k], str)}}
                           for c in d["conditions"]]
    return d


def check_loop(c: dict, d: dict, cls) -> None:
    """A condition's policy and execution keys (see :class:`StudyConfig`): shares in range, a plan
    of the condition's tasks at the study's rate, an execution group with no dataset options of
    its own, no field, transfer, holdout or learning-curve size."""
    name = c["name"]     # the types and ranges are study.keys' (checked before): here, what goes with what
    for key in ("policy_share", "explore"):
        if key in c and "policy" not in c:
            raise ContactBenchError(f"study configuration: condition {name!r}: {key} is a share "
                                    f"({'(0, 1]' if key == 'policy_share' else '[0, 1]'}) of a policy condition's "
                                    f"{'episodes' if key == 'policy_share' else 'decisions'}, got {c[key]!r}")
    if "execute_episodes" in c and "execute" not in c:
        raise ContactBenchError(f"study configuration: condition {name!r}: execute_episodes is a positive number "
                                f"of an execution group's episodes, got {c['execute_episodes']!r}")
    if "execute" in c and (any(k in c for k in ("field", "transfer", "holdout", "train_episodes"))
                           or {k for k in c if k not in CONDITION_KEYS}):
        raise ContactBenchError(f"study configuration: condition {name!r}: an execution group (execute) runs the "
                                "plan in the model's cell with models trained on the nominal rows or on trained_on's: "
                                "no dataset option, field, transfer, holdout or train_episodes")
    for key in ("policy", "execute"):
        if key not in c:
            continue
        plan = Plan.load(c[key])
        tasks = c.get("tasks", list(d.get("tasks", cls.tasks))[:1])
        wrong = [t for t in tasks if Task.load(t).digest != plan.task.digest]
        rate = float(d.get("rate", cls.rate))
        if wrong or plan.rate != rate:
            raise ContactBenchError(f"study configuration: condition {name!r}: {key} {c[key]} is a plan of task "
                                    f"{plan.task.name!r} at {plan.rate:g} Hz; the condition's tasks are "
                                    f"{', '.join(map(str, tasks))} at the study's {rate:g} Hz")


def check_log(c: dict) -> None:
    """A labelled-log condition's keys (see :class:`StudyConfig`): a log file that is there, read
    as it is (no dataset option, transfer, holdout, learning-curve size, trained_on or execution)."""
    name = c["name"]
    if "log_reading" in c and "log" not in c:
        raise ContactBenchError(f"study configuration: condition {name!r}: log_reading says how its labelled log is "
                                "read: give the log (log = \"FILE\")")
    if "log" not in c:
        return
    path = Path(c["log"])
    if any(k in c for k in ("transfer", "holdout", "train_episodes", "trained_on", "execute")) \
            or {k for k in c if k not in CONDITION_KEYS}:
        raise ContactBenchError(f"study configuration: condition {name!r}: a labelled log's group (log) scores the "
                                "log as it was recorded: no dataset option, transfer, holdout, train_episodes, "
                                "trained_on or execute (field = true: trained on the nominal dataset instead)")
    if path.suffix.lower() not in LOG_SUFFIXES or not path.is_file():
        raise ContactBenchError(f"study configuration: condition {name!r}: log {path} is not a labelled log file "
                                f"({', '.join(LOG_SUFFIXES)}) that is there")


def read_config(path: Path, seen: tuple = ()) -> dict:
    """A configuration file's data, its ``base`` chain merged in (see ``StudyConfig.from_toml``);
    task files named relative to the file that names them (as ``base`` is), held absolute."""
    if path.resolve() in seen:
        raise ContactBenchError(f"study configuration {path}: its 'base' chain returns to itself")
    data = read_toml(path, "study configuration")
    data = data.get("study", data) if "study" in data and len(data) == 1 else data
    data = task_paths(data, lambda t: str(resolve_recorded(t, path.parent)))
    if "base" not in data:
        return data
    base_conditions = data.pop("base_conditions", True)
    if not isinstance(base_conditions, bool):
        raise ContactBenchError(f"study configuration {path}: base_conditions is true or false")
    base = read_config(path.parent / str(data.pop("base")), seen + (path.resolve(),))
    merged = {**base, **data}
    for table in ("settings", "tuning"):
        if table in base and table in data:
            merged[table] = {**base[table], **data[table]}
    merged["conditions"] = list(base.get("conditions", []) if base_conditions else []) + list(data.get("conditions", []))
    return merged
