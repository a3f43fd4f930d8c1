"""Properties that must hold for every input, searched by hypothesis: the geometry (transforms
round-trip, distances, supports, convex pieces), the analytic classifier's soundness (a realization
inside the uncertainty bounds is always among the candidates), the statistics (Holm), and the
online forms of the log pipeline against their batch forms (tare, resampling, the live converter);
and fuzzing of what a user hands in (task files, robot logs, stream rows): a bad input is a
``ContactBenchError`` with a message, never a traceback."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from contactbench import Task
from contactbench.analytic import AnalyticClassifier
from contactbench.datasets.resample import resample
from contactbench.datasets.robotlog import LOG_COLUMNS, LiveConverter, read_log
from contactbench.errors import ContactBenchError
from contactbench.evaluation.statistics import holm
from contactbench.geometry import (arc_support, convex_mask, convex_pieces, gripper_pose, peg_frame,
                                   point_segment_distance, rotate, segment_distance, signed_area)
from contactbench.taring import OnlineTare, tare
from contactbench.serving.stream import Resampler
from contactbench.testing import catalogued, samples

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])

metres = st.integers(-10**6, 10**6).map(lambda k: k * 1e-6)    # within a metre, at a micrometre (GEOS,
# the reference of the distances, answers inf for a segment 1e-198 m long)
angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
points = st.tuples(metres, metres)


# ------------------------------------------------------------------------------- geometry
@FAST
@given(theta=angles, v=points)
def test_a_rotation_keeps_lengths_and_its_inverse_undoes_it(theta, v):
    w = rotate(theta, v)
    assert np.linalg.norm(w) == pytest.approx(np.linalg.norm(v), abs=1e-12)
    assert np.allclose(rotate(-theta, w), v, atol=1e-12)


@FAST
@given(q=st.tuples(metres, metres, angles), grasp=st.tuples(metres, metres, angles))
def test_the_gripper_pose_is_the_inverse_of_the_peg_frame(q, grasp):
    origin, theta = peg_frame(np.array(q), np.array(grasp))
    assert np.allclose(gripper_pose(origin, theta, np.array(grasp)), q, atol=1e-12)


@FAST
@given(p=points, a=points, b=points)
def test_point_segment_distances_are_shapely_s(p, a, b):
    expected = shapely.distance(shapely.Point(p), shapely.LineString([a, b]) if a != b else shapely.Point(a))
    assert float(point_segment_distance(p, a, b)) == pytest.approx(expected, abs=1e-12)
    assert segment_distance(*p, *a, *b) == pytest.approx(expected, abs=1e-12)


@FAST
@given(vec=points, half=st.floats(0.0, math.pi), u=points)
def test_an_arc_s_support_is_the_largest_projection_over_the_arc(vec, half, u):
    d = np.linspace(-half, half, 2001)
    brute = (rotate(d, vec) @ np.asarray(u)).max()
    exact = float(arc_support(vec, half, u))
    scale = np.linalg.norm(vec) * np.linalg.norm(u)
    # the closed form is the maximum: at or above every sampled rotation, and within the sampling's gap
    assert exact >= brute - 1e-12 * max(scale, 1.0)
    assert exact <= brute + scale * (1 - math.cos(half / 2000)) + 1e-12


@st.composite
def star_polygons(draw):
    """A simple counter-clockwise polygon: vertices at increasing angles around the origin."""
    n = draw(st.integers(3, 12))
    cuts = sorted(draw(st.lists(st.floats(0.0, 2 * math.pi, exclude_max=True), min_size=n, max_size=n,
                                unique=True)))
    assume(min(np.diff(cuts + [cuts[0] + 2 * math.pi])) > 0.05 and max(np.diff(cuts + [cuts[0] + 2 * math.pi])) < 3.0)
    radii = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    return np.array([[r * math.cos(t), r * math.sin(t)] for r, t in zip(radii, cuts)])


@FAST
@given(polygon=star_polygons())
def test_convex_pieces_are_convex_and_tile_the_polygon(polygon):
    assume(shapely.Polygon(polygon).is_valid and signed_area(polygon) > 1e-3)
    pieces = convex_pieces(polygon)
    assert all(convex_mask(p).all() for p in pieces)
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    assert union.symmetric_difference(shapely.Polygon(polygon)).area < 1e-9
    assert sum(shapely.Polygon(p).area for p in pieces) == pytest.approx(signed_area(polygon), rel=1e-9)


# ---------------------------------------------------------------------- the domains, sound
@SLOW
@given(seed=st.integers(0, 2**31 - 1), task=st.sampled_from(["paper", "chamfered"]), rim=st.booleans(),
       block=st.sampled_from(["per-vertex", "rigid"]), contact=st.sampled_from(["conditioned", "paper"]))
@pytest.mark.slow
def test_a_realization_inside_the_bounds_is_always_a_candidate(seed, task, rim, block, contact):
    task = Task.builtin(task)
    X, sets, _ = samples(task, 2, 40, seed=seed, rim=rim, block=block)
    X, state = catalogued(task, X, sets)
    assume(len(X))
    cand = AnalyticClassifier(task, contact=contact, block=block).candidates(X)
    missed = ~cand[np.arange(len(X)), state]
    assert not missed.any(), f"{missed.sum()} of {len(X)} true states not among the candidates"


# ----------------------------------------------------------------------------- statistics
@FAST
@given(p=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30), alpha=st.floats(0.001, 0.2))
def test_holm_never_rejects_more_than_the_raw_tests_and_keeps_their_order(p, alpha):
    adjusted = np.array(holm(p))
    raw = np.asarray(p)
    assert (adjusted >= raw - 1e-12).all() and (adjusted <= 1.0).all()
    assert (adjusted < alpha).sum() <= (raw < alpha).sum()
    order = np.argsort(raw, kind="stable")
    assert (np.diff(adjusted[order]) >= -1e-12).all()      # a smaller p is never adjusted above a larger one's


# ------------------------------------------------------------- online forms = batch forms
@st.composite
def trials(draw, columns: int = 3):
    """Rows of several trials: their values, and each row's trial (contiguous)."""
    lengths = draw(st.lists(st.integers(1, 25), min_size=1, max_size=4))
    trial = np.repeat(np.arange(len(lengths)), lengths)
    values = draw(st.lists(st.floats(-50, 50), min_size=len(trial) * columns, max_size=len(trial) * columns))
    return np.array(values).reshape(len(trial), columns), trial


@FAST
@given(data=trials(), k=st.integers(1, 8))
def test_the_online_tare_is_the_batch_tare(data, k):
    wrench, trial = data
    online, t = [], None
    for w, tr in zip(wrench, trial):
        if tr != t:
            taring, t = OnlineTare(k), tr
        online.append(taring(w))
    assert np.allclose(np.array(online), tare(wrench, trial, k), atol=1e-9)


@FAST
@given(steps=st.lists(st.floats(0.001, 0.05), min_size=1, max_size=60), rate=st.sampled_from([20.0, 50.0, 200.0]))
def test_the_online_resampler_is_the_batch_resampling(steps, rate):
    time = np.cumsum([0.0, *steps])
    X = np.c_[np.sin(time * 7), np.cos(time * 3), time, time ** 2, -time, np.ones_like(time)]
    batch, _, index = resample(time, X, np.zeros(len(time), dtype=int), rate)
    r = Resampler(rate)
    online = [s for t, x in zip(time, X) for s in r(float(t), x)]
    assert len(online) == len(batch) and np.allclose(np.array(online), batch, atol=1e-9)
    assert (index >= 0).all() and (np.diff(index) >= 0).all() and index[-1] == len(batch) - 1


@pytest.mark.parametrize("jump", [Resampler.MAX_GAP * 1.5, 1e6, 1e300])
def test_a_pause_or_a_glitched_time_stamp_starts_the_resampling_grid_anew(jump):
    """Found by the stream fuzzing below (a run that never ended): a row 1e300 s after the one
    before made the resampler emit a sample per period up to it. A gap over MAX_GAP gives the row
    itself, as a trial's first row, and the grid goes on from there."""
    r = Resampler(50.0)
    assert len(r(0.0, np.zeros(6))) == 1 and len(r(0.1, np.ones(6))) == 5
    assert [s.tolist() for s in r(0.1 + jump, np.full(6, 2.0))] == [[2.0] * 6]
    if jump < 1e15:       # (1e300 + 0.1 is 1e300: a time that does not increase, which the stream refuses first)
        assert len(r(0.1 + jump + 0.1, np.full(6, 3.0))) == 5


@pytest.mark.parametrize("jump", [Resampler.MAX_GAP * 1.5, 1e6, 1e300])
def test_across_a_long_gap_the_batch_resampling_is_the_online_one(jump):
    """The same gap rule in both paths: a logged row far after the one before starts the grid anew
    (a log stamped 1e300 s into a trial was a grid numpy could not hold)."""
    time = np.r_[0.0, 0.013, 0.031, 0.05, 0.05 + jump]
    X = np.c_[time[:, None] % 7.0, np.ones((5, 5))]
    batch, trials, index = resample(time, X, np.zeros(5, dtype=int), 50.0)
    r = Resampler(50.0)
    online = [s for t, x in zip(time, X) for s in r(float(t), x)]
    assert len(online) == len(batch) and np.allclose(np.array(online), batch)
    assert index.tolist() == [0, 0, 1, 2, 3]


@st.composite
def logs(draw):
    """A log in the schema: trials of increasing times, any pose and wrench."""
    values, trial = draw(trials(columns=6))
    gaps = draw(st.lists(st.floats(0.001, 0.1), min_size=len(trial), max_size=len(trial)))
    time = np.concatenate([np.cumsum(np.array(gaps)[trial == k]) for k in np.unique(trial)])
    frame = pd.DataFrame(values, columns=["x", "y", "phi", "fx", "fy", "tau"])
    frame["phi"] = np.clip(frame["phi"] / 10, -6.0, 6.0)                   # radians
    return frame.assign(time=time, trial=trial)[["trial", *LOG_COLUMNS]]


@FAST
@given(log=logs(), pose=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(-3.0, 3.0)),
       bias=st.integers(0, 5))
def test_the_live_converter_is_the_log_reader_row_by_row(log, pose, bias):
    batch = read_log(log, sensor_pose=pose, bias=bias).sensed
    live = LiveConverter(sensor_pose=pose, bias=bias)
    rows = np.array([live.convert(r)[1] for r in log.to_dict("records")])
    assert np.allclose(rows, batch, atol=1e-9)


# ------------------------------------------------------------------------------- fuzzing
BAD_VALUES = st.one_of(st.just(float("nan")), st.just(float("inf")), st.just("oops"), st.just(""), st.just(None),
                       st.floats(1e300, 1e308), st.just(-1e300))


@FAST
@given(log=logs(), row=st.integers(0, 200), column=st.sampled_from(LOG_COLUMNS), value=BAD_VALUES)
def test_a_broken_log_is_refused_with_a_message(log, row, column, value):
    log = log.astype(object)
    log.iloc[row % len(log), log.columns.get_loc(column)] = value
    try:
        read_log(log)
    except ContactBenchError as exc:
        assert str(exc)
    live = LiveConverter()
    for r in log.to_dict("records"):
        try:
            live.convert(r)
        except ContactBenchError as exc:
            assert str(exc)


PAPER_FILE = tomllib.loads(resources.files("contactbench").joinpath("tasks/paper.toml").read_text("utf-8"))


def _paths(tree, prefix=()):
    for key, value in tree.items():
        yield prefix + (key,), value
        if isinstance(value, dict):
            yield from _paths(value, prefix + (key,))


NONSENSE = (1e300, 10.0 ** 6, -(10.0 ** 6), float("nan"), float("inf"), "x", [], True)


@SLOW
@given(data=st.data())
def test_a_mutated_task_file_is_loaded_or_refused_with_a_message(data):
    """Any one value of the paper's task file replaced: the task loads or is refused with a
    ContactBenchError naming the key, and a number replaced by nonsense (huge, not finite, of
    another type) is always refused (before, a 1e300-degree robot angle was accepted)."""
    task = copy.deepcopy(PAPER_FILE)
    path, old = data.draw(st.sampled_from([(p, v) for p, v in _paths(task) if not isinstance(v, dict)]))
    numeric = isinstance(old, (int, float)) and not isinstance(old, bool)
    new = data.draw(st.sampled_from((-1.0, 0.0, *NONSENSE)) if not isinstance(old, str)
                    else st.sampled_from(("", "no such", 1.0)))
    node = task
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = new
    try:
        Task.from_dict(task, source="<mutated>")
    except ContactBenchError as exc:
        assert path[-1] in str(exc)
    else:
        assert not (numeric and any(new is n or new == n for n in NONSENSE if not isinstance(n, float) or n == n)
                    or numeric and new != new), f"{'.'.join(path)} = {new!r} was accepted"


QUICK_STUDY = tomllib.loads((Path(__file__).parents[1] / "benchmarks" / "study-quick.toml").read_text("utf-8"))


@SLOW
@given(data=st.data())
def test_a_mutated_study_configuration_is_planned_or_refused_with_a_message_and_nothing_written(data):
    """Any one value of the quick study's configuration replaced by nonsense (or a key added): it
    is read and planned (``study plan``'s cells, fits and datasets; not its timing of this machine)
    or refused with one ContactBenchError, never a traceback, and nothing is written either way."""
    import tempfile

    from contactbench.study import StudyConfig
    from contactbench.study.plan import plan_study

    config = copy.deepcopy(QUICK_STUDY)
    leaves = [(p, v) for p, v in _paths(config) if not isinstance(v, dict)]
    leaves += [(("conditions", k, key), v) for k, c in enumerate(config["conditions"]) for key, v in c.items()]
    path, old = data.draw(st.sampled_from(leaves))
    new = data.draw(st.sampled_from((-1, 0, 1e300, float("nan"), "x", "", [], [0], {"a": 1}, True, None)))
    node = config
    for key in path[:-1]:
        node = node[key]
    if new is None:
        node[f"{path[-1]}_typo"] = old      # an unknown key beside the known ones
    else:
        node[path[-1]] = new
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "results").symlink_to(Path(__file__).parents[1] / "benchmarks" / "results")   # the plan it names
        (folder / "s.toml").write_text(_toml(config), encoding="utf-8")
        before = sorted(p.name for p in folder.iterdir())
        try:
            plan = plan_study(StudyConfig.from_toml(folder / "s.toml"))
        except ContactBenchError as exc:
            assert str(exc).startswith(f"study configuration {folder / 's.toml'}")
        else:
            assert plan.cells
        assert sorted(p.name for p in folder.iterdir()) == before


def _toml(d: dict) -> str:
    """A configuration's TOML text (top-level keys, then its tables, then its [[conditions]])."""
    import json

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and v != v:
            return "nan"
        if isinstance(v, float) and v in (float("inf"), -float("inf")):
            return "inf" if v > 0 else "-inf"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return json.dumps(v)

    tables = d.get("conditions")
    tables = tables if isinstance(tables, list) and all(isinstance(c, dict) for c in tables) else None
    lines = [f"{k} = {value(v)}" for k, v in d.items()
             if not isinstance(v, dict) and not (k == "conditions" and tables is not None)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{json.dumps(a)} = {value(b)}" for a, b in v.items()]
    for c in tables or []:
        lines += ["", "[[conditions]]"] + [f"{json.dumps(a)} = {value(b)}" for a, b in c.items()]
    return "\n".join(lines) + "\n"


@FAST
@given(log=logs(), row=st.integers(0, 200), column=st.sampled_from(LOG_COLUMNS), value=BAD_VALUES)
def test_a_broken_stream_row_is_answered_bad_with_its_reason_and_the_stream_goes_on(trained, log, row, column, value):
    """One value of a streamed row made nonsense (NaN, inf, text, empty, huge): that row is answered
    ``bad`` with the reason, every other row with a state, and nothing raises — but a huge time
    stamp that is a number is the trial's clock from then on, so the rows after it, whose times do
    not increase past it, are bad too, each saying so."""
    from contactbench.serving.stream import classify_stream

    rows = log.astype(object).to_dict("records")
    broken = row % len(rows)
    rows[broken][column] = value
    answers = list(classify_stream(trained, rows))
    assert len(answers) == len(rows)
    clock = column == "time" and isinstance(value, float) and math.isfinite(value)
    for k, a in enumerate(answers):
        if a["state"] == "bad":
            assert a["error"] and (k == broken or clock and k > broken and rows[k]["trial"] == rows[broken]["trial"]
                                   and "does not increase" in a["error"]), (k, a)
        else:
            assert isinstance(a["state"], str) and a["state"]
