"""rig bench's bookkeeping (no timing assertions: benchmarks measure, tests check logic)."""

import numpy as np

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
    rec = {
        "truth": truth,
        "command": command,
        "counts": arrivals,
        "estimate": arrivals,
        "estimate_stamp": arrivals,
        "cpu_percent": {},
        "rss_mb": {},
        "wall_s": N * T,
    }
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
    period_ns, late_ns = round(T * 1e9), 3_500_000
    t = np.cumsum([0, period_ns, period_ns, period_ns + late_ns, period_ns])
    s = bench._period_stats(t.tolist(), T)
    assert s["late_periods"] == 1 and s["periods"] == 4
    assert abs(s["period_error_max_us"] - late_ns / 1000) < 1e-6
