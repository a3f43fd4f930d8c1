"""The benchmarks' blocks of the docs pages: each a function of its committed result files in
``benchmarks/results/`` (a dict of file name to its parsed JSON, None where missing), returning the
block's Markdown. ``python tools/docs.py`` writes them between their markers; a test checks that every
page holds what it would write. Each block ends with the record's provenance (commit, machine, date,
wall time, peak memory), or says that the record predates provenance records.
"""

from __future__ import annotations

import math

ROOT_RESULTS = "benchmarks/results"


def made(r: dict | None, name: str) -> str:
    """One sentence on where and when a result was made, from its ``provenance`` record."""
    p = (r or {}).get("provenance")
    if not p:
        return (f"`{name}` holds no provenance record (it was made before the benchmarks recorded one: no "
                "commit, machine or date): a number to re-make before relying on it.")
    dirty = ", with uncommitted changes" if p.get("dirty") else ""
    return (f"`{name}`: made at commit `{(p.get('commit') or '?')[:7]}`{dirty}, {p.get('started', '?')[:10]}, "
            f"on {p.get('cores', '?')} cores ({p.get('cpu', '?')}, Python {p.get('python', '?')}), "
            f"{p.get('wall_seconds', 0):,.0f} s wall, peak {p.get('peak_rss_mib', 0):,.0f} MiB.")


def heavy_cell_section(result: dict | None) -> str:
    """The README's lines on the analytic classifier in the heavier cell (``heavy_cell.json`` of
    ``benchmarks/heavy_cell.py``); without the file, it says so."""
    if not result:
        return "The heavier cell's benchmark (`benchmarks/results/heavy_cell.json`) has not been run yet.\n"
    runs = result["runs"]
    columns = [(mass, label) for mass, by_label in runs.items() for label in by_label]
    first = runs[columns[0][0]][columns[0][1]]
    names = list(first["compensations"])
    box = result["sensor_box"]
    spread, sensor = result["spreads"], result["sensor"]
    lines = [f"From `benchmarks/results/heavy_cell.json` (made by `{result['command']}`; "
             f"{first['test_episodes']} test episodes per dataset; 95 % bootstrap intervals over test episodes). "
             f"The plain `analytic` classifier (the task's sensor box, ±{box[0]:g} N and ±{box[2] * 1000:g} mN·m) "
             f"on data with gravity (`--peg-mass`: the mass within ±{spread['mass_spread']:.0%}, the centre of mass "
             f"within ±{spread['com_spread'] * 1000:g} mm per axis) and, in the `+sensor` columns, an offset, a drift "
             "and a filter (" + " ".join(f"`--{k} {v:g}`" for k, v in sensor.items()) + "): soundness (the true "
             "state among the candidates) after each compensation, accuracy in brackets.", "",
             "| compensation | " + " | ".join(f"{m}, {label}" for m, label in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name in names:
        cells = []
        for mass, label in columns:
            v = runs[mass][label]["compensations"][name]
            lo, hi = v["soundness"]["interval"]
            cells.append(f"{v['soundness']['value']:.3f} [{lo:.3f}, {hi:.3f}] ({v['accuracy']['value']:.3f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    heavy = max(runs, key=lambda m: float(m.split()[0]))
    g = runs[heavy]["gravity"]["compensations"]

    def sound(name, label="gravity"):
        return runs[heavy][label]["compensations"][name]["soundness"]

    nominal, tared, check = sound("nominal weight"), sound("nominal weight + tare"), sound("actual weight, true angle")
    verdict = ("the model sound" if nominal["interval"][0] >= 0.999 else
               f"the model unsound (soundness {nominal['value']:.3f})")
    lines += ["", f"At {heavy}, removing the nominal payload's weight at the sensed angle leaves "
              f"{g['nominal weight']['residual_p99'][0]:.2f} N and {g['nominal weight']['residual_p99'][2] * 1000:.0f} "
              "mN·m of residual (99th percentile) — the payload's spread, and the robot's angle error of up to "
              f"{math.degrees(result['robot_angle_bound_rad']):.0f}° that turns the weight with it — and "
              f"{verdict}; the tare after it, which removes what stays constant over an episode, gives "
              f"{tared['value']:.3f} [{tared['interval'][0]:.3f}, {tared['interval'][1]:.3f}]. With each episode's own "
              f"payload at the true angle (the simulation's own check) the soundness is {check['value']:.3f}."]
    return "\n".join(lines) + "\n"


def analytic_speed_section(r: dict | None) -> str:
    """The analytic classifier's speed, tightness and goals, from ``benchmarks/analytic_speed.py``."""
    if not r:
        return "The analytic classifier's benchmark (`benchmarks/results/analytic_speed.json`) has not been run yet.\n"
    v = r["mean_candidates_by_variant"]
    names = {"candidates_tests_per_s": ("batch rate", lambda x: f"≥ {x / 1e6:.2f} M tests/s"),
             "speedup_vs_reference": ("over the LP reference", lambda x: f"≥ {x:,.0f}×"),
             "single_sample_latency_us_median": ("one sample, paper", lambda x: f"≤ {x:.0f} µs median"),
             "chamfered_single_sample_latency_us_median": ("one sample, chamfered", lambda x: f"≤ {x:.0f} µs median")}
    goals = "; ".join(f"{names[k][0]} {names[k][1](r['goals'][k])} {'met' if ok else 'not met'}"
                      for k, ok in r["goals_met"].items())
    compiled = r.get("single_sample_compiled")
    c = r["chamfered"]
    one = (f"one sample against the whole catalogue in {r['single_sample_latency_us_median']:.0f} µs (median"
           + (f"; the force and configuration tests compiled by numba, `contactbench/analytic/kernel.py`, against "
              f"{r['single_sample_latency_us_median_numpy']:.0f} µs through the numpy reference on the same samples, "
              f"{r['single_sample_numpy_over_default']:.1f} times as long; a fresh process's first call compiles for "
              f"{r['cold_start_s']['compiling']:.1f} s, or loads numba's cache in {r['cold_start_s']['from_cache']:.2f} s)"
              if compiled else "; numpy, numba not installed)"))
    return (f"Measured here (`{r['command'].strip()}`, into `benchmarks/results/analytic_speed.json`; one core of the "
            f"2-core machine; {r['samples']:,} samples, {r['states']} states): {r['candidates_tests_per_s'] / 1e6:.2f} M "
            f"sample·state tests/s over the whole catalogue"
            + (f" in one compiled call per batch (the numpy reference path {r['candidates_tests_per_s_numpy'] / 1e6:.2f} M/s "
               f"on the same samples, {'the same candidates' if r['compiled_equals_numpy'] else 'DIFFERENT candidates'})"
               if compiled else "")
            + f", {r['speedup_vs_reference']:.0f}× the LP reference (which ran at {r['reference_tests_per_s']:,} tests/s "
            f"in the same run), {one}; the chamfered task's {c['states']} states {c['candidates_tests_per_s'] / 1e6:.2f} M "
            f"tests/s and one sample in {c['single_sample_latency_us_median']:.0f} µs; peak RSS "
            f"{r['provenance']['peak_rss_mib']:.0f} MiB; "
            f"{r['mean_candidates']:.2f} candidates per "
            f"sample against the reference's {r['reference_mean_candidates']:.2f} (ours "
            f"{'a subset' if r['ours_subset_of_reference'] else 'NOT a subset'} of its; configuration alone "
            f"{v['configuration only']:.1f}, `contact=\"paper\"` {v['contact=paper']:.2f}, `block=\"rigid\"` "
            f"{v['block=rigid (samples drawn per-vertex)']:.2f} on the same samples). Goals (issue 28's, scaled by the "
            f"reference's rate where it ran below 2,000 tests/s): {goals}.\n")


def _minutes(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s} s" if m else f"{s} s"


def ci_times_section(r: dict | None) -> str:
    """What each of CI's stages took in one fresh-clone run (``benchmarks/ci_times.py``)."""
    if not r:
        return "The CI's times (`benchmarks/results/ci_times.json`) have not been recorded yet.\n"
    m, t, d, p = r["provenance"], r["tests"], r["demo"], r["python_3_12"]
    phases = ", ".join(f"{name} {_minutes(d[key])}" for name, key in (("generation", "generate_s"), ("comparison", "compare_s"))
                       if d.get(key) is not None)
    return (f"Times as measured here ({m['cores']} cores, {m['memory_gib']:.0f} GiB, an {m['cpu']}, the cores otherwise idle; "
            f"the fresh-clone CI run of commit `{r['commit']}`, `benchmarks/results/ci_times.json`, made from its output by "
            "`python benchmarks/ci_times.py`):\n"
            f"- **set-up**, the first `make` of either command: {_minutes(r['setup_s'])} (CI's, before its tests: the\n"
            "  virtual environment and every package, Ray's included, the torch wheel found locally;\n"
            "  downloading torch takes longer);\n"
            f"- **the demo**, after set-up (about 2.5 minutes on 2 cores, as its help says): {_minutes(d['wall_s'])} wall\n"
            + (f"  ({phases}) in this run;\n" if phases else "  in this run;\n")
            + f"- **the tests**, after set-up: {_minutes(t['pytest_s'])} wall for the {t['passed']} tests (pytest's own count and time;\n"
            "  the first run also computes the two shipped tasks' state catalogues and compiles the analytic\n"
            "  kernel, about 6 s);\n"
            "- **the suite on Python 3.12** (CI's third stage, the command above): its own set-up from PyPI,\n"
            "  then the tests that run without pybullet, torch, numba and ray, the others skipped with their\n"
            f"  reason ({p['passed']} passed, {p['skipped']} skipped, {_minutes(p['pytest_s'])} of pytest's time, "
            f"{_minutes(p['wall_s'])} with its set-up); the whole of CI took {_minutes(r['total_s'])}.\n")


ENGINE_NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}


def datasets_speed_section(result: dict | None) -> str:
    """Each engine's raw stepping and generation rates, in one run of ``benchmarks/datasets_speed.py``."""
    if not result or "engines" not in result:
        return "The generation benchmark (`benchmarks/results/datasets_speed.json`) has not been run on both engines yet.\n"
    e = result["engines"]
    spread = max(max(r["raw_runs_steps_per_s"]) / min(r["raw_runs_steps_per_s"]) for r in e.values())
    machine = result["provenance"]
    load = (result["load_average"]["start"] or [None])[0]
    lines = [f"Both engines' speed, in one run (`{result['command']}`, into `datasets_speed.json`; "
             f"{machine['cores']} cores, Python {machine['python']}, the benchmark alone"
             + (f", load average {load:.1f} at its start" if load is not None else "")
             + f"; each raw rate is the fastest of three timings, which varied by up to {spread:.1f}×"
             + ("; the one-worker generation the faster of two" if any(
                 "generation_1_worker_runs_steps_per_s" in e for e in result["engines"].values()) else "") + "):", "",
             "| engine | raw step in contact | through the controller | generation, 1 worker | of raw | "
             "of the controller's | 2 workers over 1 | same hash |",
             "|---|---|---|---|---|---|---|---|"]
    for name, r in e.items():
        one = r["generation_1_worker"]
        lines.append(f"| {ENGINE_NAMES.get(name, name)} | {r['raw_steps_per_s_in_contact']:,.0f} steps/s | "
                     f"{r['controlled_steps_per_s_in_contact']:,.0f} steps/s ({r['controlled_over_raw']:.2f} of raw) | "
                     f"{one['steps_per_s']:,.0f} steps/s ({one['samples_per_s']:,.0f} samples/s) | "
                     f"{r['generation_over_raw']:.2f} | {r['generation_over_controlled']:.2f} | "
                     f"{r['two_over_one_worker']:.2f}× | {'yes' if r['same_content_hash'] else 'no'} |")
    pb = e.get("pybullet")
    if pb:
        lines += ["", "*Through the controller* is the pressed world stepped by the cell's own step (the damping "
                  "controller's joint states, torques and Python every step, as generation steps it) with nothing "
                  f"sampled: what generation would run at in contact if the sampling cost nothing. In PyBullet it is {pb['controlled_over_raw']:.2f} of the "
                  f"raw rate (its three timings {', '.join(f'{v:,.0f}' for v in pb['controlled_runs_steps_per_s'])} "
                  f"steps/s), so generation ≥ {result['goals']['generation_over_raw']} of raw asks for "
                  f"{result['goals']['generation_over_raw'] / pb['controlled_over_raw']:.2f} of the controller's rate; "
                  f"it runs at {pb['generation_over_controlled']:.2f} of it (the sampling, the labels, the episodes' "
                  "set-up and the files take the rest)."]
    rel = {k: v for k, v in result.items() if k.startswith("relative_to_")}
    for key, others in rel.items():
        base = ENGINE_NAMES.get(key.removeprefix("relative_to_"), key)
        for name, v in others.items():
            lines += ["", f"{ENGINE_NAMES.get(name, name)} steps the pressed world {v['raw']:.1f} times as fast as "
                          f"{base} and generates {v['generation_1_worker']:.1f} times as fast (one worker): with a step "
                          "that cheap, the Python around it (the damping controller every step, the labels, the "
                          "files) is most of the time, which its fraction of raw says. The goals (generation ≥ "
                          f"{result['goals']['generation_over_raw']} of raw, 2 workers ≥ "
                          f"{result['goals']['two_over_one_worker']}× one) are PyBullet's; two workers need two free "
                          "cores."]
    return "\n".join(lines) + "\n"


SCALING_JOBS = {"generate": "`generate`", "study": "`study`", "plan": "`plan`", "execute": "`execute`"}


def scaling_section(results: dict) -> str:
    """The four commands on 1 and 2 local workers and on Ray with 2 CPUs (``benchmarks/scaling.py``)."""
    r = results.get("scaling.json")
    if not r:
        return "The scaling benchmark (`benchmarks/results/scaling.json`) has not been run yet.\n"
    tasks = list(dict.fromkeys(x["task"] for x in r["runs"]))
    lines = [f"From `benchmarks/results/scaling.json` (`{r['command']}`; one run on this machine, "
             f"{r['provenance']['cores']} cores, each job in a fresh process; wall seconds, Ray's own start "
             "apart; the answer — `content_hash`, the study's cell rows, the plan, the execution's scores — "
             "compared across the three modes; memory: the largest peak resident set of one worker):", "",
             "| task | job | 1 worker | 2 workers | Ray, 2 CPUs | 2 workers / 1 | Ray / 1 | same answer | "
             "worker peak (local / Ray) |", "|---|---|---|---|---|---|---|---|---|"]
    for task in tasks:
        for job in SCALING_JOBS:
            mine = {x["mode"]: x for x in r["runs"] if x["task"] == task and x["job"] == job}
            s = r["summary"][f"{task}/{job}"]
            lines.append(f"| {task} | {SCALING_JOBS[job]} | {mine['local-1']['seconds']:.1f} s | "
                         f"{mine['local-2']['seconds']:.1f} s | {mine['ray-2']['seconds']:.1f} s | "
                         f"{s['local_2_over_1']:.2f}× | {s['ray_2_over_local_1']:.2f}× | "
                         f"{'yes' if s['same_answer'] else '**no**'} | "
                         f"{mine['local-2']['worker_peak_mb']:.0f} / {mine['ray-2']['worker_peak_mb']:.0f} MB |")
    rays = [x for x in r["runs"] if x["mode"] == "ray-2"]
    starts = sorted(x["ray_start_s"] for x in rays)
    services = max(x["ray_services_mb"] for x in rays)
    lines += ["", f"Ray's private instance takes {starts[0]:.1f}–{starts[-1]:.1f} s to start and its own services "
              f"(GCS, raylet, agents) hold up to {services:.0f} MB beside the workers. The 1-minute load average at "
              f"each job's start, which still holds the job before it, was {min(x['load_average_1min_at_start'] for x in r['runs']):.2f}–"
              f"{max(x['load_average_1min_at_start'] for x in r['runs']):.2f} on 2 cores: two workers reach 2× "
              "only with both cores free."]
    if len(tasks) > 1:
        ratio = ", ".join(f"{SCALING_JOBS[j]} {r['summary'][f'{tasks[1]}_over_{tasks[0]}/{j}']:.2f}×" for j in SCALING_JOBS)
        lines.append(f"The {tasks[1]} task ({tasks[1]} / {tasks[0]}, one worker): {ratio} the time.")
    return "\n".join(lines) + "\n"


def stream_rate_section(results: dict) -> str:
    """Every default method's stream against a 1 kHz sensor (``benchmarks/stream_rate.py``), with
    the machine's speed that day against the analytic benchmark's run."""
    r, speed = results.get("stream_rate.json"), results.get("analytic_speed.json")
    if not r:
        return "The stream benchmark (`benchmarks/results/stream_rate.json`) has not been run yet.\n"
    ms = r["methods"]
    slow = [n for n, m in ms.items() if not m["keeps_up_with_1khz"]]
    rounds = (f"; each figure the median over {r['rounds']} rounds interleaved over the methods, the machine "
              "being shared" if r.get("rounds", 1) > 1 else "")
    lines = [f"From `benchmarks/results/stream_rate.json` (`{r['command']}`; {r['rows']:,} rows per method through "
             "the stream, the sensor-frame conversion included; rows/s from the first answer on; one core of the "
             f"2-core machine{rounds}):", "",
             "| method | rows/s | median | p99 | 1 kHz | goal |", "|---|---|---|---|---|---|"]
    for name, m in ms.items():
        g = m.get("goal")
        goal = (f"{'p99' if g['statistic'] == 'latency_p99_us' else 'median'} ≤ {g['us']:.0f} µs: "
                f"{'met' if g['met'] else 'not met'}") if g else ""
        lines.append(f"| `{name}` | {m['rows_per_s']:,.0f} | {m['latency_median_us']:.0f} µs | "
                     f"{m['latency_p99_us']:.0f} µs | {'keeps up' if m['keeps_up_with_1khz'] else '**too slow**'} | "
                     f"{goal} |")
    y = r.get("yardstick")
    lines.append("")
    text = (f"{len(ms) - len(slow)} of the {len(ms)} default methods keep up with 1 kHz (≥ 1,000 rows/s and p99 "
            f"≤ 1 ms)" + (f"; not {', '.join(f'`{n}`' for n in slow)}" if slow else "") + ".")
    if y and speed:
        here, there = y["candidates_one_sample_us_median"], speed["single_sample_latency_us_median"]
        text += (f" The machine's speed that day: one sample's analytic candidates took {here:.0f} µs (median) in "
                 f"this run against {there:.0f} µs in `analytic_speed.json`'s, {here / there:.1f} times as long, so "
                 "the latencies here are that much longer than on the faster day.")
    lines.append(text)
    return "\n".join(lines) + "\n"


def particle_counts_section(r: dict | None) -> str:
    """The particle filter's cost and accuracy by particle count (``benchmarks/particle_filter.py``)."""
    if not r or "by_particles" not in r:
        return "The particle filter's benchmark by particle count (`benchmarks/results/particle_filter.json`) has not been run yet.\n"
    lines = [f"From `benchmarks/results/particle_filter.json` (`{r['command']}`; {r['test_rows']:,} test rows in "
             f"{r['test_episodes']} test episodes, {r['hard_rows']:,} of them hard-ambiguity rows; a demo's size, so the "
             "95 % intervals over test episodes are wide; one core of the 2-core machine):", "",
             "| particles | median | p99 | 1 kHz | accuracy | Δ to 1000 | hard-ambiguity accuracy | Δ to 1000 |",
             "|---|---|---|---|---|---|---|---|"]

    def iv(e: dict, key: str = "") -> str:
        v, lo, hi = e[key or "value"], e[(key + "_" if key else "") + "lo"], e[(key + "_" if key else "") + "hi"]
        sign = "+" if key else ""
        return f"{v:{sign}.3f} [{lo:{sign}.3f}, {hi:{sign}.3f}]"

    for n, e in sorted(r["by_particles"].items(), key=lambda kv: int(kv[0])):
        sp = r["speed"][n]
        a, h = e["accuracy"], e["hard_ambiguity_accuracy"]
        da = iv(a, "diff") + ("" if a.get("significant") else " (n.s.)") if a.get("diff") is not None else "—"
        dh = iv(h, "diff") + ("" if h.get("significant") else " (n.s.)") if h.get("diff") is not None else "—"
        lines.append(f"| {int(n):,} | {sp['median_ms']:.2f} ms | {sp['p99_ms']:.2f} ms | "
                     f"{'keeps up' if sp['keeps_up_with_1khz'] else 'too slow'} | {iv(a)} | {da} | {iv(h)} | {dh} |")
    return "\n".join(lines) + "\n"


def dataset_coverage_section(r: dict | None) -> str:
    """What a generated dataset holds and how often its labels are among the analytic candidates
    (``benchmarks/dataset_coverage.py``)."""
    if not r:
        return "The coverage benchmark (`benchmarks/results/dataset_coverage.json`) has not been run yet.\n"
    a = r["analytic_at_paper_bounds"]
    required = ", ".join(f"{s} {n:,}" for s, n in r["required_states"].items())
    misses = ", ".join(f"{n} {s}" for s, n in a["misses"].items()) or "none"
    return (f"From `benchmarks/results/dataset_coverage.json` (`{r['command']}`): {r['episodes']} episodes, "
            f"{r['samples']:,} samples; the states the paper names, with the jam and the seated goal: {required} "
            f"samples; `other` {r['other_share_of_contact_samples']:.2%} of the contact samples. The labelled state is "
            f"among the analytic candidates (the paper's bounds, no widening) for {a['soundness']:.3%} of the "
            f"samples (missed: {misses}); {a['mean_candidates']:.2f} candidates per sample, a unique one for "
            f"{a['unique_rate']:.1%}.\n")


def log_calibration_section(r: dict | None) -> str:
    """The analytic classifier's free/contact answer on a noisier sensor, with and without
    ``classify --calibrate`` (``benchmarks/log_calibration.py``)."""
    if not r:
        return "The calibration benchmark (`benchmarks/results/log_calibration.json`) has not been run yet.\n"
    n = r["noise"]
    lines = [f"From `benchmarks/results/log_calibration.json` (`{r['command']}`; {r['test_episodes']} test episodes, "
             f"{r['rows']:,} rows, a sensor error of ±{n['force']:g} N and ±{n['torque'] * 1000:g} mN·m with an offset of "
             f"{n['offset']:g} N added to the log; 95 % intervals over test episodes):", "",
             "| log, classified | free/contact agreement | accuracy | rows with a consistent state | measured box |",
             "|---|---|---|---|---|"]

    def iv(e):
        return f"{e['value']:.3f} [{e['interval'][0]:.3f}, {e['interval'][1]:.3f}]"

    for name, a in r["arms"].items():
        c = a.get("calibration")
        box = f"{c['sensor_force']:.2f} N, {c['sensor_torque'] * 1000:.1f} mN·m" if c else ""
        lines.append(f"| {name} | {iv(a['free_contact_agreement'])} | {iv(a['accuracy'])} | {iv(a['consistent'])} | {box} |")
    return "\n".join(lines) + "\n"


def startup_section(r: dict | None) -> str:
    """How long ``classify`` and ``stream`` take to answer a 10-row log, per model, and what
    they import (``benchmarks/startup.py``)."""
    if not r:
        return "The start-up benchmark (`benchmarks/results/startup.json`) has not been run yet.\n"
    load = ", ".join(f"{v:.2f}" for v in r["load_average"]["start"])
    lines = [f"From `benchmarks/results/startup.json` (`{r['command']}`; a new process per run, median [min, max] "
             f"of {next(iter(r['models'].values()))['classify']['runs']} runs; load average before {load}):", "",
             "| model | command | wall time | goal | heavy imports |", "|---|---|---|---|---|"]
    for method, m in r["models"].items():
        for command in ("classify", "stream"):
            c = m[command]
            met = "met" if c["goal_met"] else "**not met**"
            lines.append(f"| {method} | {command} | {c['median_s']:.2f} s [{c['min_s']:.2f}, {c['max_s']:.2f}] | "
                         f"{r['goals_s'][method]:g} s: {met} | {', '.join(c['imports'])} |")
    imports = ", ".join(f"{k} {v:.2f} s" for k, v in r["imports_s"].items())
    lines += ["", f"Each dependency imported alone, beyond a bare interpreter ({r['interpreter_s']:.2f} s): {imports}."]
    return "\n".join(lines) + "\n"


def real_logs_section(r: dict | None) -> str:
    """A real robot's logs classified plain, tared and calibrated, against its phases
    (``benchmarks/real_logs.py``)."""
    if not r:
        return "The real-log walk-through (`benchmarks/results/real_logs.json`) has not been run yet.\n"
    rows = ", ".join(f"{p} {n:,}" for p, n in r["phase_rows"].items())
    lines = [f"From `benchmarks/results/real_logs.json` (`{r['command']}`; {r['source']}; {len(r['trials'])} "
             f"trials, {r['rows']:,} rows at 200 Hz: {rows}):", "",
             "| classified | free/contact agreement with the phases | rows with a consistent state | measured box |",
             "|---|---|---|---|"]
    for name, a in r["arms"].items():
        e, c = a["free_contact_agreement"], a["consistent"]
        cal = a.get("calibration")
        box = f"{cal['sensor_force']:.2f} N, {cal['sensor_torque'] * 1000:.1f} mN·m" if cal else ""
        lines.append(f"| {name} | {e['value']:.3f} [{e['interval'][0]:.3f}, {e['interval'][1]:.3f}] | "
                     f"{c['value']:.3f} [{c['interval'][0]:.3f}, {c['interval'][1]:.3f}] | {box} |")
    if r.get("warnings"):
        lines += ["", "What the log checks said: " + " ".join(f"“{w}”" for w in r["warnings"])]
    return "\n".join(lines) + "\n"


# (block name, the page it is in, its function, the result files it reads: one name, or a tuple)
SECTIONS = (("ci-times", "docs/install.md", ci_times_section, "ci_times.json"),
            ("scaling", "docs/ray.md", scaling_section, ("scaling.json",)),
            ("analytic-speed", "docs/analytic.md", analytic_speed_section, "analytic_speed.json"),
            ("particle-counts", "docs/history.md", particle_counts_section, "particle_filter.json"),
            ("stream-rate", "docs/robot-logs.md", stream_rate_section, ("stream_rate.json", "analytic_speed.json")),
            ("log-calibration", "docs/robot-logs.md", log_calibration_section, "log_calibration.json"),
            ("real-logs", "docs/real-logs.md", real_logs_section, "real_logs.json"),
            ("startup", "docs/robot-logs.md", startup_section, "startup.json"),
            ("heavy-cell", "docs/cell.md", heavy_cell_section, "heavy_cell.json"),
            ("dataset-coverage", "docs/cell.md", dataset_coverage_section, "dataset_coverage.json"),
            ("generation-speed", "docs/cell.md", datasets_speed_section, "datasets_speed.json"))
