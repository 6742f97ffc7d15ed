"""rig bench's bookkeeping (no timing assertions: benchmarks measure, tests check logic)."""

import numpy as np

from rig.cli import bench as bench_cli
from rig.engines.batch import run_experiment
from rig.engines.experiment import load_experiment
from rig.studies import bench

T = load_experiment(bench.DEFAULT_CONFIG).robot["sample_period_s"]


def _records(stale_every: int):
    """Monitor records of a run where every ``stale_every``-th tick applies an older command."""
    exp = load_experiment("buap_45_45_90.yaml")
    r = run_experiment(exp, duration_s=0.25)
    N = r.n_samples
    t_ns = lambda k: int(k * T * 1e9)  # noqa: E731
    truth, command = [], []
    expected_fresh = expected_stale = 0
    for k in range(N):
        src = k - 1
        if k >= 2 and k % stale_every == 0:
            src = k - 2
            expected_stale += 1
        elif k >= 2:
            expected_fresh += 1
        effort = tuple(r.tau_cmd[src].tolist()) if k >= 1 else (0.0, 0.0, 0.0)
        truth.append((t_ns(k), k, tuple(r.q[k].tolist()), effort))
        command.append((t_ns(k) + 300_000, tuple(r.tau_cmd[k].tolist())))
    arrivals = [t_ns(k) for k in range(N)]
    rec = {"truth": truth, "command": command, "counts": arrivals, "estimate": arrivals,
           "estimate_stamp": arrivals, "cpu_percent": {}, "rss_mb": {}, "wall_s": N * T}
    return bench._realtime_figures(rec, exp.robot, exp.controller, T), expected_fresh, expected_stale


def test_freshness_and_latency_from_replayed_commands():
    fig, fresh, stale = _records(stale_every=5)
    ticks = fresh + stale
    assert abs(fig["fresh_fraction"] - fresh / ticks) < 1e-9
    assert abs(fig["stale_fraction"] - stale / ticks) < 1e-9
    assert fig["unmatched_fraction"] == 0.0
    assert abs(fig["latency_p50_us"] - 300.0) < 1e-6
    assert fig["per_node"]["robot_sim_node"]["late_periods"] == 0
    assert fig["per_node"]["robot_sim_node"]["period_error_p99_us"] < 1e-6


def test_period_stats_counts_late_periods():
    t = np.cumsum([0, 2500, 2500, 6000, 2500]) * 1000  # ns
    s = bench._period_stats(t.tolist(), T)
    assert s["late_periods"] == 1 and s["periods"] == 4
    assert abs(s["period_error_max_us"] - 3500.0) < 1e-6


def test_bench_is_a_rig_command():
    from rig.cli import build_parser

    args = build_parser().parse_args(["bench", "--quick", "--json"])
    assert args.quick and args.json and args.func is bench_cli.cmd_bench
