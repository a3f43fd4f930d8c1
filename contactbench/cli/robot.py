"""``contactbench train``, ``classify`` and ``export``: from simulated data to a robot's logs."""

from __future__ import annotations

import argparse
import math

from contactbench.outputs import OVERWRITE_HELP
from contactbench.cli.flags import add_earlier, add_tare, add_task, given_once

__all__ = ["register"]


def _triple(text: str) -> tuple[float, float, float]:
    try:
        dx, dy, dphi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected DX,DY,DPHI_DEG (metres, metres, degrees), got {text!r}") from None
    return dx, dy, math.radians(dphi)


def _pair(text: str) -> tuple[float, float]:
    try:
        dx, dy = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected DX,DY (metres), got {text!r}") from None
    return dx, dy


def _address(text: str) -> tuple[str, int]:
    """``--udp HOST:PORT`` (or ``:PORT``): the host (default 127.0.0.1) and a port 0-65535."""
    host, colon, port = text.rpartition(":")
    if not colon or not port.isdigit() or int(port) > 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT with a port from 0 to 65535 (127.0.0.1:9870), got {text!r}")
    return host or "127.0.0.1", int(port)


def _reading_options(p: argparse.ArgumentParser, *, bias: str) -> None:
    """How a log's rows are read (classify and stream): frames, bias, units, weight, the cell's task."""
    p.add_argument("--sensor-pose", type=_triple, default=(0.0, 0.0, 0.0), metavar="DX,DY,DPHI_DEG",
                   help="the sensor frame in the gripper frame (default: at P_r, aligned)")
    add_tare(p, bias)
    p.add_argument("--angles", choices=("rad", "deg"), default="rad", help="the unit of phi")
    p.add_argument("--peg-mass", type=float, default=0.0, metavar="KG",
                   help="remove the peg's weight (gravity along the world's -y) from the wrench")
    p.add_argument("--peg-com", type=_pair, default=(0.0, 0.0), metavar="DX,DY",
                   help="the peg's centre of mass in the gripper frame [m] (with --peg-mass)")
    add_task(p, "the cell's task, refused when the model was trained for another one")


def register(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("train", help="fit one method on a dataset and write a model folder",
                       description="Fit one method on the train split's trainable rows (early stopping on val) and "
                                   "write OUT/ (model files + manifest.json: method, task digest, content_hash, "
                                   "version, training accuracy).")
    t.add_argument("--data", required=True, metavar="DIR")
    t.add_argument("--method", required=True, metavar="NAME", help="a method name (see contactbench compare --help)")
    t.add_argument("--out", default="model", metavar="DIR", help="the model folder, new or empty (default: ./model)")
    t.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    t.add_argument("--settings", default=None, metavar="FILE", help="the learned methods' sizes (TOML)")
    t.add_argument("--study-settings", default=None, metavar="STUDY.json",
                   help="the sizes and validation-search choices a study ran with (e.g. "
                        "benchmarks/results/study/study.json); instead of --settings")
    t.add_argument("--register", default=None, metavar="NAME",
                   help="also log the model to MLflow as a registered pyfunc model NAME (models:/NAME/VERSION)")
    t.add_argument("--tracking-uri", default=None, metavar="URI",
                   help="MLflow store for --register (default: $MLFLOW_TRACKING_URI, else sqlite:///./mlflow.db)")
    t.set_defaults(run=_train)

    c = sub.add_parser("classify", help="label a robot log (CSV or Parquet) with a trained model",
                       description="Read a log in the robot-log schema (time, trial, x, y, phi, fx, fy, tau; the "
                                   "wrench in the sensor frame about its origin; see the README) and write it back "
                                   "with state, the top states and probabilities, the analytic candidates.")
    c.add_argument("--model", required=True, metavar="DIR|models:/NAME/V",
                   help="a folder written by contactbench train, or a registered model")
    c.add_argument("--tracking-uri", default=None, metavar="URI", help="MLflow store of a models:/ URI")
    c.add_argument("--trust", default="", metavar="PKG,...",
                   help="modules whose types the model file may hold (your own classifier's package)")
    c.add_argument("--log", required=True, metavar="LOG", help="the robot log (CSV or Parquet)")
    c.add_argument("--out", default=None, metavar="FILE", help="default: LOG with .states before its suffix")
    c.add_argument("--overwrite", action="store_true",
                   help="replace --out and --plot when classify wrote them earlier (and nobody changed them since)")
    _reading_options(c, bias="subtract each trial's mean wrench over its first K samples (free space)")
    c.add_argument("--skip-bad", action="store_true", help="drop NaN/inf rows (and say how many)")
    c.add_argument("--prefix", default="", metavar="P",
                   help="put P before the names of the added columns (e.g. pred_); needed when the log already "
                        "has a column of that name, such as an exported log's true state")
    c.add_argument("--plot", default=None, metavar="FILE.png", help="a timeline of the first trial")
    c.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="classify the log's rows resampled at this rate, before the tare and the history (default: "
                        "the model's training rate; 0: the log's own); each row gets the answer of the last "
                        "resampled sample at or before it")
    c.add_argument("--calibrate", type=int, default=0, metavar="K",
                   help="measure the sensor's error box on each trial's first K samples (free space), tare on them "
                        "and test against it (the analytic methods); printed, and kept in a Parquet output")
    c.add_argument("--strict", action="store_true",
                   help="refuse a log that looks wrong (a unit, a frame, gaps, jitter, another rate, pose jumps) "
                        "instead of warning")
    c.add_argument("--fallback", action="store_true",
                   help="where no state is consistent, keep an analytic method's fallback (the training prior's "
                        "top state) instead of 'none'")
    c.set_defaults(run=_classify)

    st = sub.add_parser("stream", help="classify a live stream of log rows (stdin, or UDP) with a trained model",
                        description="Read rows of the robot-log schema from standard input (CSV with a header) or "
                                    "from UDP datagrams (one CSV row each, --columns order; END stops) and write one "
                                    "line per row: time, trial, state, its probability, the latency [µs]. A summary "
                                    "(rows, rate, latency percentiles) goes to standard error.")
    st.add_argument("--model", required=True, metavar="DIR|models:/NAME/V")
    st.add_argument("--tracking-uri", default=None, metavar="URI", help="MLflow store of a models:/ URI")
    st.add_argument("--trust", default="", metavar="PKG,...",
                   help="modules whose types the model file may hold (your own classifier's package)")
    st.add_argument("--udp", default=None, type=_address, metavar="HOST:PORT",
                    help="listen for datagrams instead of reading stdin (HOST may be left out: 127.0.0.1; "
                         "PORT 0: any free port)")
    st.add_argument("--columns", default=",".join(("time", "trial", "x", "y", "phi", "fx", "fy", "tau")),
                    metavar="A,B,...", help="the order of a datagram's values")
    _reading_options(st, bias="subtract each trial's mean wrench over its first K samples (the mean so far "
                              "until K)")
    st.add_argument("--rate", type=float, default=None, metavar="HZ",
                    help="classify a trial whose rows come at another rate resampled at this one, before the tare "
                         "and the history (default: the model's training rate; 0: the stream's own)")
    st.add_argument("--calibrate", type=int, default=0, metavar="K",
                    help="measure the sensor's error box on the first trial's first K samples (free space) and "
                         "test against it from then on; each trial tared on its first K")
    st.set_defaults(run=_stream)

    e = sub.add_parser("export", help="write a dataset in the robot-log schema",
                       description="The inverse of classify's reader: a dataset as a robot log (CSV or Parquet).")
    e.add_argument("--data", required=True, metavar="DIR")
    e.add_argument("--out", required=True, metavar="FILE")
    e.add_argument("--overwrite", action="store_true",
                   help="replace --out when export wrote it earlier (and nobody changed it since)")
    e.add_argument("--sensor-pose", type=_triple, default=(0.0, 0.0, 0.0), metavar="DX,DY,DPHI_DEG")
    e.add_argument("--split", default=None, choices=("train", "val", "test"))
    e.set_defaults(run=_export)

    pr = sub.add_parser("project-log", help="map a 3-D log (pose and 6-axis wrench) onto the task's plane",
                        description="Read a 3-D robot log (time, trial, X, Y, Z and roll, pitch, yaw or qw, qx, qy, "
                                    "qz, and a 6-axis wrench) and write it in the planar log schema (x, y, phi, fx, "
                                    "fy, tau) that classify and stream read; its other columns pass through.")
    pr.add_argument("path", metavar="LOG", nargs="?", help="the 3-D log (CSV or Parquet), or --log LOG")
    pr.add_argument("--log", default=None, metavar="LOG", help="the 3-D log, as classify takes one")
    pr.add_argument("--out", required=True, metavar="FILE", help="the planar log (CSV or Parquet)")
    pr.add_argument("--overwrite", action="store_true",
                    help="replace --out when project-log wrote it earlier (and nobody changed it since)")
    pr.add_argument("--normal", type=_vector, default=(0.0, 0.0, 1.0), metavar="NX,NY,NZ",
                    help="the task plane's normal in the log's world frame (default 0,0,1)")
    pr.add_argument("--axis", type=_vector, default=(1.0, 0.0, 0.0), metavar="AX,AY,AZ",
                    help="the task's x axis in the log's world frame (default 1,0,0); its y is normal × axis")
    pr.add_argument("--tool", type=_vector, default=(0.0, 0.0, 1.0), metavar="TX,TY,TZ",
                    help="the gripper's symmetry axis (toward the part) in the tool frame (default 0,0,1)")
    pr.add_argument("--orientation", choices=("rpy", "quat"), default="rpy",
                    help="roll, pitch, yaw [rad] (R = Rz Ry Rx) or a quaternion qw, qx, qy, qz")
    pr.add_argument("--columns", default="fx=Fx,fy=Fy,tau=Mz", metavar="MAP",
                    help="the planar wrench from the logged columns, with signs (e.g. fx=-Fz,fy=-Fx,tau=My)")
    pr.add_argument("--origin", type=_vector, default=(0.0, 0.0, 0.0), metavar="OX,OY,OZ",
                    help="the plane's origin in the log's world [m] (see --registration)")
    pr.add_argument("--registration", dest="register", default=None, metavar="TRIAL=X,Y,PHI_DEG",
                    help="measure the origin and the angle's zero instead: the last row of TRIAL is at this planar "
                         "pose (e.g. the seated pose of a successful trial)")
    add_earlier(pr, "--register", "--registration")
    pr.set_defaults(run=_project)


def _trusted(args) -> tuple[str, ...]:
    return tuple(m.strip() for m in args.trust.split(",") if m.strip())


def _train(args) -> int:
    from contactbench.serving.train import train
    from contactbench.evaluation.methods import Settings, method
    from contactbench.errors import ContactBenchError

    method(args.method)   # an unknown name fails before any work
    if args.settings and args.study_settings:
        raise ContactBenchError("give --settings or --study-settings, not both")
    if args.study_settings:
        from contactbench.study import study_settings

        settings = study_settings(args.study_settings)
    else:
        settings = Settings.from_toml(args.settings) if args.settings else None
    out = train(args.data, args.method, args.out, settings=settings, overwrite=args.overwrite)
    print(f"model: {out}")
    if args.register:
        from contactbench.serving.pyfunc import register

        from contactbench.learned.user import trusted_for

        # the method the user named in this command: its module is trusted by that word
        uri, version = register(out, args.register, tracking_uri=args.tracking_uri, trusted=trusted_for(args.method))
        print(f"registered: models:/{args.register}/{version} ({uri})")
    return 0


def _classify(args) -> int:
    from pathlib import Path

    from contactbench.serving.classify import classify_log, plot_trial
    from contactbench.files import atomic_write
    from contactbench.outputs import claim_file, record_file
    from contactbench.serving.pyfunc import model_folder

    log = Path(args.log)
    inputs = (("--log", args.log), ("--model", args.model), ("--task", args.task))
    out = claim_file(args.out or log.with_name(f"{log.stem}.states{log.suffix}"), "classify",
                     overwrite=args.overwrite, inputs=inputs)
    if args.plot:
        claim_file(args.plot, "classify", overwrite=args.overwrite, inputs=inputs, option="--plot")
    frame, dropped = classify_log(model_folder(args.model, tracking_uri=args.tracking_uri), args.log, sensor_pose=args.sensor_pose, bias=args.bias,
                                  angles=args.angles, skip_bad=args.skip_bad, peg_mass=args.peg_mass,
                                  peg_com=args.peg_com, task=args.task, prefix=args.prefix, trusted=_trusted(args),
                                  strict=args.strict, fallback=args.fallback, rate=args.rate,
                                  calibrate=args.calibrate)
    if out.suffix.lower() in (".parquet", ".pq"):
        atomic_write(out, lambda tmp: frame.to_parquet(tmp, index=False))
    else:
        atomic_write(out, lambda tmp: frame.to_csv(tmp, index=False))
    record_file(out, "classify")
    if dropped:
        print(f"dropped {dropped} rows with NaN or inf values")
    if "calibration" in frame.attrs:
        c = frame.attrs["calibration"]
        print(f"calibrated on {c['samples']} free samples per trial: sensor box {c['sensor_force']:.3g} N, "
              f"{c['sensor_torque'] * 1000:.3g} mN·m (the task's {c['task_sensor_force']:g} N, "
              f"{c['task_sensor_torque'] * 1000:g} mN·m); largest drift {max(c['drift_per_s'][:2]):.3g} N/s")
    if "resampled" in frame.attrs:
        r = frame.attrs["resampled"]
        print(f"resampled from {r['from_hz']:.0f} Hz to the model's {r['to_hz']:g} Hz ({r['rows']} rows classified)")
    print(f"classified {len(frame)} rows: {out}")
    if args.plot:
        print(f"wrote {plot_trial(frame, args.plot, column=args.prefix + 'state')}")
        record_file(args.plot, "classify")
    return 0


def _stream(args) -> int:
    import sys

    import numpy as np

    from contactbench.serving.pyfunc import model_folder
    from contactbench.serving.stream import OUTPUT_COLUMNS, classify_stream, rows_in_file, stdin_rows, udp_rows
    from contactbench.datasets.robotlog import LiveConverter

    converter = LiveConverter(sensor_pose=args.sensor_pose, bias=args.bias, angles=args.angles,
                              peg_mass=args.peg_mass, peg_com=args.peg_com)
    bound = None if args.udp else rows_in_file(sys.stdin)    # a file's rows are known to end
    if args.udp:
        host, port = args.udp
        rows = udp_rows(host, port, tuple(c.strip() for c in args.columns.split(",")),
                        ready=lambda p: print(f"stream: listening on udp {host}:{p}", file=sys.stderr, flush=True))
    else:
        rows = stdin_rows(sys.stdin)
    latencies, bad = [], 0
    print(",".join(OUTPUT_COLUMNS), flush=True)
    for answer in classify_stream(model_folder(args.model, tracking_uri=args.tracking_uri), rows, converter,
                                  task=args.task, trusted=_trusted(args), rate=args.rate,
                                  calibrate=args.calibrate, tare=args.bias, rows_at_most=bound):
        latencies.append(answer["latency_us"])
        bad += answer["state"] == "bad"
        print(",".join(str(answer[c]) for c in OUTPUT_COLUMNS), flush=True)
        if answer["state"] == "bad":
            print(f"stream: row {len(latencies)}: {answer['error']}", file=sys.stderr, flush=True)
    if latencies:
        lat = np.asarray(latencies)
        print(f"stream: {len(lat)} rows ({bad} bad); latency median {np.median(lat):.0f} µs, 99th percentile "
              f"{np.percentile(lat, 99):.0f} µs, max {lat.max():.0f} µs: at most {1e6 / np.percentile(lat, 99):.0f} "
              "rows/s at the 99th percentile", file=sys.stderr)
    return 0


def _vector(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z, got {text!r}") from None
    return x, y, z


def _project(args) -> int:
    from pathlib import Path

    import pandas as pd

    from contactbench.datasets.projection import project_log
    from contactbench.datasets.robotlog import LogError
    from contactbench.files import atomic_write
    from contactbench.outputs import claim_file, record_file

    args.log = given_once(args.path, args.log, "log", "--log LOG")
    log = Path(args.log)
    if not log.is_file():
        raise LogError(f"no log at {log}")
    out = claim_file(args.out, "project-log", overwrite=args.overwrite, inputs=(("--log", args.log),))
    register = None
    if args.register:
        trial, _, pose = args.register.partition("=")
        try:
            x, y, phi = (float(v) for v in pose.split(","))
        except ValueError:
            raise LogError(f"--registration {args.register!r}: write TRIAL=X,Y,PHI_DEG") from None
        register = (trial, (x, y, math.radians(phi)))
    frame = pd.read_parquet(log) if log.suffix.lower() in (".parquet", ".pq") else pd.read_csv(log)
    planar = project_log(frame, normal=args.normal, axis=args.axis, tool=args.tool, columns=args.columns,
                         orientation=args.orientation, origin=args.origin, register=register)
    p = planar.attrs["projection"]
    if out.suffix.lower() in (".parquet", ".pq"):
        atomic_write(out, lambda tmp: planar.to_parquet(tmp, index=False))
    else:
        atomic_write(out, lambda tmp: planar.to_csv(tmp, index=False))
    record_file(out, "project-log")
    print(f"wrote {out}: {len(planar)} rows; the plane's origin {', '.join(f'{v:.4f}' for v in p['origin'])} m"
          + (f", the angle's zero moved by {math.degrees(p['angle_offset']):.2f}°" if register else ""))
    return 0


def _export(args) -> int:
    from contactbench.datasets import load
    from contactbench.datasets.robotlog import export_log
    from contactbench.outputs import claim_file, record_file

    out = claim_file(args.out, "export", overwrite=args.overwrite, inputs=(("--data", args.data),))
    print(f"wrote {export_log(load(args.data), out, sensor_pose=args.sensor_pose, split=args.split)}")
    record_file(out, "export")
    return 0
