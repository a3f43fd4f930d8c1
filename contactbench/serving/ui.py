"""The MLflow UI in the background, started and stopped as one process group, from any shell.

``mlflow ui`` is a web server that starts more processes (uvicorn, MLflow's job runner, its huey
workers): stopping its first process alone leaves the others running, and a shell recipe built
on ``setsid … &`` records the pid of a short-lived parent in an interactive shell (where ``&``
makes a process-group leader, which ``setsid`` must fork away from). :func:`start_ui` starts the
server in a new session, so its process group's id is the pid it returns, and writes that to a
pid file; :func:`stop_ui` signals the whole group and waits until every process of it is gone.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.extras import require
from contactbench.outputs import claim_file, record_file

__all__ = ["start_ui", "stop_ui", "store_uri", "group_alive"]

COMMAND = "ui"


def store_uri(store: str | Path | None) -> str:
    """The tracking URI of ``store``: a URI as it is, a folder as its ``mlflow.db`` (the stores
    ``demo``, ``study`` and ``execute`` keep in their ``--out``), a ``.db`` file as a sqlite
    store; None: ``$MLFLOW_TRACKING_URI``, else ``./mlflow.db``."""
    if store is None:
        store = os.environ.get("MLFLOW_TRACKING_URI") or "mlflow.db"
    text = str(store)
    if "://" in text:
        return text
    path = Path(text)
    if path.is_dir():
        path = path / "mlflow.db"
    if not path.is_file():
        raise ContactBenchError(f"--store {store}: no MLflow store there (no {path}); give the folder of a demo, "
                                "study or execution, an mlflow.db file, or a tracking URI")
    return f"sqlite:///{path.resolve()}"


def group_alive(pgid: int) -> bool:
    """Whether any process of process group ``pgid`` is still running (zombies count as gone)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # pragma: no cover - another user's group
        return True
    # a group of zombies still answers signal 0: look at the processes themselves where /proc exists
    proc = Path("/proc")
    if not proc.is_dir():   # pragma: no cover - not Linux
        return True
    for stat in proc.glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def start_ui(store: str | Path | None = None, *, port: int = 5000, pidfile: str | Path = "mlflow-ui.pid",
             timeout: float = 120.0, log=print) -> int:
    """Start ``mlflow ui`` on 127.0.0.1:``port`` for ``store`` (:func:`store_uri`) in a process
    group of its own; returns the group's id, also written to ``pidfile`` (its output goes to the
    file beside it with the suffix ``.log``). Waits until the server answers on the port.

    Raises
    ------
    ContactBenchError
        ``pidfile`` exists (a UI of this pid file may be running: stop it first), the port is
        taken, or the server exits or stays silent for ``timeout`` seconds (its log's last lines).
    """
    require("mlflow")
    uri = store_uri(store)
    pidfile = Path(pidfile)
    logfile = pidfile.with_suffix(".log")
    if pidfile.exists():
        raise ContactBenchError(f"--pidfile {pidfile}: exists, so a UI may be running: `contactbench ui stop "
                                f"--pidfile {pidfile}` first")
    claim_file(pidfile, COMMAND, option="--pidfile")
    claim_file(logfile, COMMAND, overwrite=True, option="--pidfile")   # its own earlier log only
    if _listening(port):
        raise ContactBenchError(f"--port {port}: another server answers there; give another --port")
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": os.environ.get("MLFLOW_DISABLE_TELEMETRY", "true")}
    with open(logfile, "wb") as out:
        server = subprocess.Popen([sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri,
                                   "--host", "127.0.0.1", "--port", str(port)],
                                  stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, env=env,
                                  start_new_session=True)   # its own session: the group's id is its pid
    record_file(logfile, COMMAND)
    pidfile.write_text(f"{server.pid}\n", encoding="utf-8")
    record_file(pidfile, COMMAND)
    t0 = time.monotonic()
    while not _listening(port):
        if server.poll() is not None or time.monotonic() - t0 > timeout:
            if server.poll() is None:
                _stop_group(server.pid)
            _forget(pidfile)
            tail = logfile.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-3:]
            raise ContactBenchError(f"mlflow ui did not start on port {port} ({'exited' if server.poll() is not None else f'silent for {timeout:.0f} s'}): "
                                    + (" | ".join(tail) or f"see {logfile}"))
        time.sleep(0.3)
    log(f"ui: http://127.0.0.1:{port} ({uri}); process group {server.pid} in {pidfile}, output in {logfile}; "
        f"stop it with: contactbench ui stop --pidfile {pidfile}")
    return server.pid


def _forget(pidfile: Path) -> None:
    pidfile.unlink(missing_ok=True)   # written by start_ui just before (its ledger entry stays harmless)


def _stop_group(pgid: int, grace: float = 20.0) -> bool:
    """SIGTERM to the group, SIGKILL to what is left after ``grace`` seconds; True when all exited."""
    try:
        os.killpg(pgid, signal.SIGTERM)
    except ProcessLookupError:
        return True
    t0 = time.monotonic()
    while group_alive(pgid):
        if time.monotonic() - t0 > grace:
            try:
                os.killpg(pgid, signal.SIGKILL)
            except ProcessLookupError:
                break
            time.sleep(0.5)
            return not group_alive(pgid)
        time.sleep(0.2)
    return True


def stop_ui(pidfile: str | Path = "mlflow-ui.pid", *, grace: float = 20.0, log=print) -> int:
    """Stop the UI that :func:`start_ui` recorded in ``pidfile``: every process of its group
    (SIGTERM, then SIGKILL after ``grace`` seconds); removes the pid file. Returns the group id.

    Raises
    ------
    ContactBenchError
        No such pid file, or one that ``contactbench ui start`` did not write.
    """
    pidfile = Path(pidfile)
    if not pidfile.exists():
        raise ContactBenchError(f"--pidfile {pidfile}: no such file; was the UI started with `contactbench ui start`?")
    claim_file(pidfile, COMMAND, resume=True, option="--pidfile")   # ours, or refused: never a stranger's pid
    try:
        pgid = int(pidfile.read_text(encoding="utf-8").strip())
    except ValueError:
        raise ContactBenchError(f"--pidfile {pidfile}: holds no process group id") from None
    if not group_alive(pgid):
        log(f"ui: process group {pgid} had already exited")
    elif _stop_group(pgid, grace):
        log(f"ui: stopped process group {pgid} (every process of it has exited)")
    else:   # pragma: no cover - a process that ignores SIGKILL
        raise ContactBenchError(f"process group {pgid} is still running after SIGKILL")
    _forget(pidfile)
    return pgid
