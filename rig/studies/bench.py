"""``rig bench``: how fast the rig runs on this machine, in one run, side by side.

1. **realtime** — plant, estimator, controller and a recorder as separate processes
   (60 s, 15 s with ``--quick``). The recorder timestamps every message on arrival
   (the bag's log time; a monitor node in this process reads only /diagnostics and, until
   the graph is connected, the commands) and the bench reports, per node, the period
   error of its output stream (|Δt − T|, p50/p99/max [µs]) and the periods longer
   than 2T; the sample-to-command latency (truth of sample k published → the command
   computed from sample k arrives) p50/p99 [µs]; the fraction of plant ticks whose
   applied torque is the command of the preceding sample ("fresh") or of an older one
   ("stale"); CPU % of one core and RSS per process (from /proc).

   Which sample a command was computed from is found without touching the nodes: the
   bench replays the truth through the same cores (encoder quantisation, backward
   difference, regulator) and matches the command values bit for bit.
2. **lockstep** — real-time factor of ``rig run --mode lockstep --no-record`` with the
   nodes in three processes and composed in one, from the difference of two runs of
   different lengths (start-up cancels out).
3. **batch** — real-time factor of one 5 s run of the batch engine; throughput of a
   gain sweep (1,000 runs, or fewer timed and scaled with ``--quick``) on every core;
   the peer a user would reach for — the same closed loop with the plant integrated by
   ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, restarted at every sample) — speed
   ratio and accuracy of both against a reference (the plant's RK4 at h = 1e-5 s).

Timings are noisy on a shared machine: the load average is part of the report.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rig.bags import open_bag, wait_recorder_ready
from rig.base import contract
from rig.base.processes import pick_domain_id, rss_kb
from rig.base.realtime import in_force
from rig.base.timing import window
from rig.engines.batch import run_experiment
from rig.engines.experiment import load_experiment, resolve
from rig.engines.graph import GraphPlan, started_graph
from rig.engines.monitor import GraphMonitor

DEFAULT_CONFIG = "buap_45_45_90.yaml"
#: realtime: the graph at the scheduling asked for (default the nodes' rt_priority); no_rt: the
#: same without real-time scheduling; trigger: the same as realtime with the controller's trigger timer.
SECTIONS = ("realtime", "no_rt", "trigger", "lockstep", "batch")
#: The realtime targets (issue 12): figure key → (target, which way, text).
TARGETS = {
    "cpu_percent_worst_node": (15.0, "max", "CPU per node [% of a core]"),
    "period_error_p99_us": (250.0, "max", "p99 period error in every node [µs] (upper bin edge)"),
    "late_periods_per_60s": (5.0, "max", "periods > 2T per 60 s (all nodes)"),
    "fresh_fraction": (0.999, "min", "fresh ticks"),
    "latency_p99_us": (1000.0, "max", "sample-to-command latency p99 [µs]"),
}


# -- machine ---------------------------------------------------------------------------------


def machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        rclpy_version = version("ros-jazzy-rclpy")
    except Exception:
        rclpy_version = "unknown"
    return {
        "cores": os.cpu_count(),
        "cpu_model": cpu,
        "python": platform.python_version(),
        "rclpy_version": rclpy_version,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }


def _pct(values, q):
    return float(np.percentile(values, q)) if len(values) else None


# -- 1. realtime -----------------------------------------------------------------------------


def _proc_cpu_ticks(pid: int):
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])  # utime + stime
    except (OSError, IndexError, ValueError):
        return None


def _proc_rss_mb(pid: int):
    kb = rss_kb(pid)
    return None if kb is None else kb / 1024.0


def realtime(config: str, duration_s: float, domain_id: int, rt_priority=None, trigger=None) -> dict:
    """Section 1 (module docstring). Returns the figures and the raw period errors.

    ``rt_priority``: the nodes' SCHED_FIFO priority (0: none; None: their default);
    ``trigger``: the controller's ``trigger`` (None: the experiment's).
    """
    cfg_path = resolve(config)
    exp = load_experiment(cfg_path)
    robot, values = exp.robot, exp.controller
    T = robot["sample_period_s"]
    with tempfile.TemporaryDirectory(prefix="rig_bench_rt_") as tmp:
        tmp = Path(tmp)
        # A sample budget the window never reaches: the plant keeps stepping until stopped.
        plan = GraphPlan(
            cfg_path=cfg_path,
            robot=robot,
            controller=values,
            n_samples=round(duration_s / T) + 1000,
            mode="realtime",
            domain_id=domain_id,
            log_dir=tmp,
            bag_dir=tmp / "bag",
            extra={} if trigger is None else {contract.CONTROLLER_NODE: {"trigger": trigger}},
            rt_priority=rt_priority,
        )
        with started_graph(plan) as graph:
            data = _realtime_monitor(graph, domain_id, duration_s, T)
        _window_from_bag(data, plan.bag_dir, round(T * 1e9))
    return _realtime_figures(data, robot, values, T)


#: The sample topics the realtime section reads back from the run's bag → their key in its records.
BAG_TOPICS = {
    contract.TRUE_JOINT_STATES: "truth",
    contract.ENCODER_COUNTS: "counts",
    contract.JOINT_STATES: "estimate",
    contract.DEFAULT_COMMAND_TOPIC: "command",
}


def _window_from_bag(rec: dict, bag_dir: Path, period_ns: int) -> None:
    """The window's messages of :data:`BAG_TOPICS` from the run's bag, each with the recorder's
    receive time (its log time, system clock [ns]) as its arrival time, decoded in place.

    The recorder already reads every rig topic: a monitor reading them too would be one more
    DDS delivery per sample and topic for the nodes it measures (until 2026-12-15 it was)."""
    t0, t1 = rec["window_wall_ns"]
    for key in BAG_TOPICS.values():
        rec[key] = []
    for m in open_bag(bag_dir).messages(list(BAG_TOPICS)):
        if t0 <= m.log_time_ns <= t1:
            rec[BAG_TOPICS[m.topic]].append((m.log_time_ns, m.data))
    _decode(rec, period_ns)


def _realtime_monitor(graph, domain_id: int, duration_s: float, T_s: float) -> dict:
    """Follow the graph over a window of ``duration_s``: its bounds (the recorder's clock and this
    process's), CPU and RSS per process, the nodes' /diagnostics and the DDS deliveries per sample."""
    from diagnostic_msgs.msg import DiagnosticArray

    rec = {"diagnostics": []}
    with GraphMonitor(graph.watched, "realtime", domain_id, depth=100, name="rig_bench_monitor") as mon:
        mon.subscribe(DiagnosticArray, contract.DIAGNOSTICS, _diagnostics_of(rec["diagnostics"]))
        problem = mon.wait_connected()
        if problem:
            raise RuntimeError(problem)
        wait_recorder_ready(graph.recorder.popen, received=False, spin=mon.spin_once)
        problem = mon.enable_drives()
        if problem:
            raise RuntimeError(problem)
        procs = {c.name: c.popen.pid for c in graph.watched}
        rec["scheduling"] = scheduling_of(procs)
        procs["bench_monitor"] = os.getpid()
        rec["deliveries"] = mon.deliveries()
        ticks0 = {name: _proc_cpu_ticks(pid) for name, pid in procs.items()}
        rec["window_ns"], rec["window_wall_ns"] = [time.perf_counter_ns(), None], [time.time_ns(), None]
        wall = mon.spin_for(duration_s)
        rec["window_ns"][1], rec["window_wall_ns"][1] = time.perf_counter_ns(), time.time_ns()
        mon.spin_for(1.5, 0.05)  # the report that closes the window
        ticks1 = {name: _proc_cpu_ticks(pid) for name, pid in procs.items()}
        hz = os.sysconf("SC_CLK_TCK")
        rec["cpu_percent"] = {
            name: (
                None
                if ticks0[name] is None or ticks1[name] is None
                else 100.0 * (ticks1[name] - ticks0[name]) / hz / wall
            )
            for name in procs
        }
        rec["rss_mb"] = {name: _proc_rss_mb(pid) for name, pid in procs.items()}
        rec["wall_s"] = wall
    return rec


def scheduling_of(pids: dict) -> dict:
    """name → the scheduling in force of each process (rig.base.realtime.in_force: policy,
    priority, threads at it, VmLck, CPUs), read from the OS; None for a process that is gone."""
    out = {}
    for name, pid in pids.items():
        try:
            out[name] = in_force(pid).as_dict()
        except OSError:
            out[name] = None
    return out


def _diagnostics_of(reports: list):
    """A /diagnostics callback keeping (arrival [ns], node, values) of the nodes' period meters
    (rig/base/timing.py, reported about once a second)."""

    def on_diagnostics(msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "period_error_hist" in values:
                reports.append((time.perf_counter_ns(), status.name.split(":")[0], values))

    return on_diagnostics


def _decode(rec: dict, period_ns: int) -> None:
    """Deserialise the recorded messages in place: truth (arrival, k, q, τ), command values,
    estimate stamps; counts and estimates keep their arrival times only."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    truth = []
    for arrival, data in rec["truth"]:
        m = deserialize_message(data, JointState)
        k = round(contract.stamp_to_ns(m.header.stamp) / period_ns)
        truth.append((arrival, k, tuple(m.position), tuple(m.effort)))
    rec["truth"] = truth
    rec["command"] = [(a, tuple(deserialize_message(d, Float64MultiArray).data)) for a, d in rec["command"]]
    rec["estimate_stamp"] = [
        contract.stamp_to_ns(deserialize_message(d, JointState).header.stamp) for _, d in rec["estimate"]
    ]
    rec["estimate"] = [a for a, _ in rec["estimate"]]
    rec["counts"] = [a for a, _ in rec["counts"]]


def _period_stats(arrivals_ns, T_s) -> dict:
    t = np.asarray(arrivals_ns, dtype=np.int64)
    if len(t) < 3:
        return {"periods": 0}
    dt_us = np.diff(t) / 1e3
    err = np.abs(dt_us - T_s * 1e6)
    return {
        "periods": len(dt_us),
        "period_error_p50_us": _pct(err, 50),
        "period_error_p99_us": _pct(err, 99),
        "period_error_max_us": float(err.max()),
        "late_periods": int(np.sum(dt_us > 2e6 * T_s)),
        "mean_period_us": float(dt_us.mean()),
        "_errors_us": err.tolist(),
    }


def _node_side_periods(rec) -> dict:
    """Per node, the window's period statistics from its own meter (two /diagnostics reports)."""
    t0, t1 = rec.get("window_ns") or (None, None)
    out = {}
    for name in sorted({n for _, n, _ in rec.get("diagnostics", [])}):
        reports = [(a, v) for a, n, v in rec["diagnostics"] if n == name]
        before = [v for a, v in reports if a <= t0]
        inside = [v for a, v in reports if t0 < a <= t1]
        after = [v for a, v in reports if a > t1]
        seq = before[-1:] + inside + after[:1]
        if len(seq) < 2:
            continue
        first, last = seq[0], seq[-1]
        # maxima of the reports after `first` only: each covers the time since the one before
        stats = window(first, last, [v["period_error_max_since_report_us"] for v in seq[1:]])
        stats["beat"] = last.get("beat")
        out[name] = stats
    return out


def _replay(truth, robot, values, T):
    """The command computed from each sample, replaying the truth through the same cores.

    ``truth``: (arrival [ns], k, q [rad], applied τ [N·m]) per received truth message.
    Returns (command of k, arrival of k [ns], applied torque of k), dicts keyed by sample k.
    """
    from controller_node.settings import regulator
    from encoder_node.estimator import BackwardDifference
    from robot_sim_node.encoder import quantize

    cpr = robot["counts_per_rev"]
    est = BackwardDifference(cpr, T)
    reg = regulator(values, robot)
    cmd_of, arrival_of, effort_of = {}, {}, {}
    last_k = None
    for arrival, k, q, effort in sorted(truth, key=lambda r: (r[1], r[0])):
        if k in arrival_of:
            continue  # a braked/repeated sample
        if last_k is not None and k != last_k + 1:
            est.reset()  # the monitor missed a sample: restart the replay
        q_est, qd_est = est.update(quantize(np.asarray(q), cpr))
        tau, _ = reg.command(q_est, qd_est)
        cmd_of[k] = tuple(tau.tolist())
        arrival_of[k], effort_of[k] = arrival, effort
        last_k = k
    return cmd_of, arrival_of, effort_of


def _freshness(rec, robot, values, T):
    """Sample-to-command latencies [µs] and the fresh, stale and unmatched plant ticks.

    A tick k is fresh when the torque applied over [k−1, k) is the command computed from
    sample k−1, stale when it is that of an older sample (up to 40 back), else unmatched.
    Returns (latencies, fresh, stale, unmatched, the samples k seen).
    """
    cmd_of, arrival_of, effort_of = _replay(rec["truth"], robot, values, T)
    first_arrival = {}
    for arrival, data in rec["command"]:
        first_arrival.setdefault(data, arrival)
    latency, fresh, stale, unmatched = [], 0, 0, 0
    ks = sorted(arrival_of)
    for k in ks:
        if k in cmd_of and cmd_of[k] in first_arrival and first_arrival[cmd_of[k]] >= arrival_of[k]:
            latency.append((first_arrival[cmd_of[k]] - arrival_of[k]) / 1e3)
        if k - 1 not in cmd_of or k < 2:
            continue
        applied = effort_of[k]  # torque applied over [k-1, k)
        if applied == cmd_of[k - 1]:
            fresh += 1
        elif any(applied == cmd_of.get(j) for j in range(k - 2, max(k - 40, -1), -1)):
            stale += 1
        else:
            unmatched += 1
    return latency, fresh, stale, unmatched, ks


def _realtime_figures(rec, robot, values, T) -> dict:
    """The realtime section's figures from the monitor's records (module docstring, 1.)."""
    nodes = {
        "robot_sim_node": _period_stats(rec["counts"], T),
        "encoder_node": _period_stats(rec["estimate"], T),
        "controller_node": _period_stats(rec["command"] and [a for a, _ in rec["command"]], T),
    }
    # The estimator stamps its estimate with its own clock: its period error as the node saw it.
    stamp_stats = _period_stats(rec["estimate_stamp"], T)
    node_side = _node_side_periods(rec)
    latency, fresh, stale, unmatched, ks = _freshness(rec, robot, values, T)
    ticks = fresh + stale + unmatched
    arrival_worst = max((s.get("period_error_p99_us") or 0.0) for s in nodes.values())
    inside = [s.get("period_error_p99_us_at_most") for s in node_side.values()]
    worst = None if not inside or any(v is None for v in inside) else max(inside)  # None: ≥ 10 ms
    out = {
        "duration_s": rec["wall_s"],
        "period_error_p99_us": worst,
        "period_error_p99_note": "worst node, measured inside each node (rig/base/timing.py: steady clock at the "
        "start of its 400 Hz callback): the upper edge of the histogram bin holding the "
        "99th percentile",
        "late_periods": int(sum(s.get("late_periods", 0) for s in node_side.values())) if node_side else None,
        "node_side": node_side,
        "arrival_period_error_p99_us": arrival_worst,
        "arrival_late_periods": int(sum(s.get("late_periods", 0) for s in nodes.values())),
        "fresh_fraction": fresh / ticks if ticks else None,
        "stale_fraction": stale / ticks if ticks else None,
        "unmatched_fraction": unmatched / ticks if ticks else None,
        "latency_p50_us": _pct(latency, 50),
        "latency_p99_us": _pct(latency, 99),
        "latency_max_us": float(max(latency)) if latency else None,
        "cpu_percent": rec["cpu_percent"],
        "rss_mb": rec["rss_mb"],
        "per_node": nodes,
        "estimator_stamp_period": stamp_stats,
        "samples_seen": len(ks),
        "deliveries_per_sample": rec.get("deliveries"),
        "arrival_at": "the recorder (its receive time, the bag's log time)",
        "scheduling": rec.get("scheduling"),
        "trigger_counts": _trigger_counts(rec),
    }
    return out


def _trigger_counts(rec) -> dict | None:
    """The controller's trigger-timer counters (controller_node/trigger.py) over the window, or None."""
    reports = [v for a, n, v in rec.get("diagnostics", []) if n == contract.CONTROLLER_NODE and "trigger_ticks" in v]
    if len(reports) < 2:
        return None
    first, last = reports[0], reports[-1]
    return {k: int(last[k]) - int(first[k]) for k in last if k.startswith("trigger_")}


def realtime_sections(sections, config, duration_s, domain_id, rt_priority=None, say=None) -> dict:
    """The realtime runs of ``sections``, one after the other in this sitting, and their comparisons.

    ``realtime`` at ``rt_priority`` (None: the nodes' default), ``no_rt`` (``realtime_no_rt``:
    rt_priority 0), ``trigger`` (``realtime_trigger_timer``: as ``realtime``, trigger timer).
    With realtime and no_rt: ``realtime_targets`` (:func:`targets_table`); with realtime and
    trigger: ``trigger_comparison``.
    """
    say = say or (lambda msg: None)
    runs = {
        "realtime": ("realtime", rt_priority, None),
        "no_rt": ("realtime_no_rt", 0, None),
        "trigger": ("realtime_trigger_timer", rt_priority, "timer"),
    }
    out = {}
    for section, (key, priority, trigger) in runs.items():
        if section in sections:
            say(f"{key} {duration_s:.0f} s ...")
            out[key] = realtime(config, duration_s, domain_id, priority, trigger)
    if "realtime" in out and "realtime_no_rt" in out:
        out["realtime_targets"] = targets_table({"rt": out["realtime"], "no_rt": out["realtime_no_rt"]})
    if "realtime" in out and "realtime_trigger_timer" in out:
        out["trigger_comparison"] = {
            name: {
                k: out[key].get(k)
                for k in (
                    "fresh_fraction",
                    "stale_fraction",
                    "latency_p50_us",
                    "latency_p99_us",
                    "late_periods",
                    "trigger_counts",
                )
            }
            for name, key in (("sample", "realtime"), ("timer", "realtime_trigger_timer"))
        }
    return out


def target_figures(fig: dict) -> dict:
    """The figures of one realtime section that :data:`TARGETS` names."""
    cpu = [fig["cpu_percent"].get(n) for n in ("robot_sim_node", "encoder_node", "controller_node")]
    late = fig.get("late_periods")
    return {
        "cpu_percent_worst_node": None if None in cpu else max(cpu),
        "period_error_p99_us": fig.get("period_error_p99_us"),
        "late_periods_per_60s": None if late is None else late * 60.0 / fig["duration_s"],
        "fresh_fraction": fig.get("fresh_fraction"),
        "latency_p99_us": fig.get("latency_p99_us"),
    }


def targets_table(runs: dict) -> list:
    """One row per target: ``{"figure", "target", "text", <run>: value, "<run>_met": bool|None}`` for ``runs``
    (run name → realtime section)."""
    figures = {name: target_figures(fig) for name, fig in runs.items()}
    rows = []
    for key, (target, way, text) in TARGETS.items():
        row = {"figure": key, "target": target, "way": way, "text": text}
        for name, fig in figures.items():
            v = fig[key]
            row[name] = v
            row[f"{name}_met"] = None if v is None else (v <= target if way == "max" else v >= target)
        rows.append(row)
    return rows


# -- 2. lockstep -----------------------------------------------------------------------------


def _timed_run(config, duration_s, composed, domain_id) -> float:
    cmd = [
        sys.executable,
        "-m",
        "rig.cli",
        "run",
        "--mode",
        "lockstep",
        "--no-record",
        "--json",
        "--config",
        config,
        "--duration",
        str(duration_s),
        "--domain-id",
        str(domain_id),
    ]
    if composed:
        cmd.append("--composed")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"rig run failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    return wall, summary.get("deliveries_per_sample"), summary.get("loop", {}).get("rtf")


def lockstep(config, short_s, long_s, domain_id) -> dict:
    out = {}
    for key, composed in (("rtf_processes", False), ("rtf_composed", True)):
        w_short, _, _ = _timed_run(config, short_s, composed, domain_id)
        w_long, deliveries, rtf_loop = _timed_run(config, long_s, composed, domain_id)
        dw = w_long - w_short
        out[key] = (long_s - short_s) / dw if dw > 0 else None
        out[key.replace("rtf", "wall_s")] = {f"{short_s}s": w_short, f"{long_s}s": w_long}
        out[key.replace("rtf", "rtf_loop")] = rtf_loop
        out[key.replace("rtf", "deliveries_per_sample")] = deliveries
    out["method"] = (
        f"rig run --mode lockstep [--composed] --no-record for {short_s} s and {long_s} s of "
        "simulated time; RTF = difference of simulated times / difference of wall times; "
        "rtf_loop_*: the long run's truth of sample 1 to sample N at its monitor (no start-up)"
    )
    return out


# -- 3. batch ---------------------------------------------------------------------------------


@functools.lru_cache(maxsize=4)
def _experiment(config):

    return load_experiment(config)


def _sweep_one(args):

    config, kv0 = args
    exp = _experiment(config)  # read once per worker, as rig sweep does
    kv = list(exp.controller["he1.kv_nm"])
    kv[0] = float(kv0)
    exp = exp.with_controller(**{"law": "he1", "he1.kv_nm": kv})
    r = run_experiment(exp, duration_s=5.0)
    return r.wall_s


def sweep(config, runs_timed: int) -> dict:
    """A he1 gain sweep (kv of joint 1 over [0.5, 20]) of 5 s runs on every core."""
    from concurrent.futures import ProcessPoolExecutor

    workers = os.cpu_count() or 1
    gains = np.linspace(0.5, 20.0, runs_timed)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        walls = list(pool.map(_sweep_one, [(config, g) for g in gains], chunksize=max(1, runs_timed // (8 * workers))))
    wall = time.perf_counter() - t0
    return {
        "runs_timed": runs_timed,
        "workers": workers,
        "wall_s_timed": wall,
        "sweep_1000_wall_s": wall * 1000.0 / runs_timed,
        "extrapolated": runs_timed != 1000,
        "throughput_sim_s_per_wall_s": 5.0 * runs_timed / wall,
        "mean_run_wall_s": float(np.mean(walls)),
    }


def _frictionless(exp_robot) -> dict:
    n = exp_robot["n"]
    return {
        "viscous_nms_per_rad": [0.0] * n,
        "coulomb_nm": [0.0] * n,
        "static_nm": [0.0] * n,
        "stribeck_velocity_rad_per_s": [1.0] * n,
    }


def solve_ivp_peer(config, duration_s: float, friction: dict):
    """The same closed loop, plant integrated by solve_ivp (RK45, rtol 1e-8), restarted every sample."""
    from scipy.integrate import solve_ivp

    from controller_node.settings import regulator
    from encoder_node.estimator import BackwardDifference
    from robot_sim_node.dynamics import build_model
    from robot_sim_node.encoder import quantize

    exp = load_experiment(config)
    robot = exp.robot
    n, T, cpr = robot["n"], robot["sample_period_s"], robot["counts_per_rev"]
    model = build_model(robot)
    if exp.plant["gravity_nm"] is not None:
        model.gravity_nm = np.asarray(exp.plant["gravity_nm"], dtype=float)
    fv, fc, fs, vs = (
        np.asarray(friction[k], dtype=float)
        for k in ("viscous_nms_per_rad", "coulomb_nm", "static_nm", "stribeck_velocity_rad_per_s")
    )
    lim = np.asarray(robot["torque_limit_nm"], dtype=float)
    est, reg = BackwardDifference(cpr, T), regulator(exp.controller, robot)
    N = round(duration_s / T)
    x = np.zeros(2 * n)
    qs = np.empty((N + 1, n))
    t0 = time.perf_counter()
    for k in range(N):
        qs[k] = x[:n]
        q_est, qd_est = est.update(quantize(x[:n], cpr))
        tau = np.clip(reg.command(q_est, qd_est)[0], -lim, lim)

        def f(_t, y, tau=tau):
            q, v = y[:n], y[n:]
            u = tau - (fv * v + np.sign(v) * (fc + (fs - fc) * np.exp(-((v / vs) ** 2))))
            return np.concatenate((v, model.forward_dynamics(q, v, u)))

        x = solve_ivp(f, (0.0, T), x, method="RK45", rtol=1e-8, atol=1e-10).y[:, -1]
    qs[N] = x[:n]
    return qs, time.perf_counter() - t0


def batch(config, quick: bool, runs_timed: int) -> dict:

    single = [run_experiment(config, duration_s=5.0).wall_s for _ in range(2 if quick else 3)]
    out = {
        "rtf_single": 5.0 / min(single),
        "single_5s_wall_s": min(single),
        "note_single": "min of repeated 5 s runs of rig/engines/batch.py run_experiment (the loop only)",
    }
    out.update(sweep(config, runs_timed))
    # Peer and accuracy, on the frictionless plant (solve_ivp has no stick-slip model).
    exp = load_experiment(config)
    fr = _frictionless(exp.robot)
    dur = 0.5 if quick else 5.0
    ours = run_experiment(config, duration_s=dur, plant_overrides={"friction": fr})
    ref = run_experiment(config, duration_s=dur, plant_overrides={"friction": fr}, substeps=250)
    q_peer, wall_peer = solve_ivp_peer(config, dur, fr)

    def traj(r):
        return np.vstack([r.q, r.q_final[None, :]])

    q_ref = traj(ref)
    out.update(
        {
            "peer": "scipy.integrate.solve_ivp RK45 rtol 1e-8 atol 1e-10, restarted at every 2.5 ms sample",
            "peer_duration_s": dur,
            "peer_plant": "frictionless (same M, C, g; same quantisation, estimator, law)",
            "wall_s_engine": ours.wall_s,
            "wall_s_solve_ivp": wall_peer,
            "wall_s_reference": ref.wall_s,
            "speedup_vs_solve_ivp": wall_peer / ours.wall_s,
            "max_error_vs_reference_rad": float(np.abs(traj(ours) - q_ref).max()),
            "solve_ivp_max_error_vs_reference_rad": float(np.abs(q_peer - q_ref).max()),
            "reference": "the plant's RK4 at h = 1e-5 s (substeps 250)",
        }
    )
    return out


# -- the command -----------------------------------------------------------------------------


def plot_period_errors(result: dict, folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.logspace(0, 4.5, 80)
    for name, s in result["realtime"]["per_node"].items():
        err = np.asarray(s.get("_errors_us", []))
        if len(err):
            ax.hist(
                np.maximum(err, 1.0),
                bins=bins,
                histtype="step",
                label=f"{name} (p99 {s['period_error_p99_us']:.0f} µs)",
            )
    ax.axvline(250, color="k", ls="--", lw=0.8, label="target p99 250 µs")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("|period − 2.5 ms| [µs] (arrival at the recorder)")
    ax.set_ylabel("periods")
    ax.set_title(f"Realtime, {result['realtime']['duration_s']:.0f} s, load {result['machine']['load_average'][0]}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = folder / "period_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_bench(
    sections=SECTIONS,
    quick: bool = False,
    config: str = DEFAULT_CONFIG,
    realtime_s=None,
    sweep_runs=None,
    domain_id=None,
    plots=None,
    say=None,
    rt_priority=None,
) -> dict:
    """Run the chosen sections (module docstring); returns the report (keys with ``_``: raw data).

    ``realtime_s``, ``sweep_runs``: override the section lengths (default by ``quick``);
    ``domain_id``: default a free one, as ``rig run`` picks; ``plots``: a folder for the
    period-error plot; ``say``: a callable told each section as it starts; ``rt_priority``:
    the nodes' real-time scheduling in the realtime and trigger sections (0: none; None: their default).
    """
    say = say or (lambda msg: None)
    domain_id = domain_id if domain_id is not None else pick_domain_id()
    t0 = time.perf_counter()
    result = {
        "command": "rig bench" + (" --quick" if quick else ""),
        "quick": quick,
        "machine": machine(),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if "batch" in sections:
        say("batch engine ...")
        result["batch"] = batch(config, quick, sweep_runs or (200 if quick else 1000))
    if "lockstep" in sections:
        say("lockstep ...")
        short, long_ = (1.0, 4.0) if quick else (1.0, 21.0)
        result["lockstep"] = lockstep(config, short, long_, domain_id)
    result.update(
        realtime_sections(sections, config, realtime_s or (15.0 if quick else 60.0), domain_id, rt_priority, say)
    )
    result["machine"]["load_average_end"] = [round(v, 2) for v in os.getloadavg()]
    result["wall_s"] = time.perf_counter() - t0
    if plots and "realtime" in result:
        result["plot"] = str(plot_period_errors(result, plots))
    return result
