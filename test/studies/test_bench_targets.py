"""rig bench's targets table and scheduling read-back (rig/studies/bench.py; no timing asserted)."""

import os

from rig.studies import bench


def _figures(cpu, p99, late, fresh, latency, duration_s=30.0):
    return {
        "cpu_percent": {"robot_sim_node": cpu[0], "encoder_node": cpu[1], "controller_node": cpu[2], "recorder": 99.0},
        "period_error_p99_us": p99,
        "late_periods": late,
        "duration_s": duration_s,
        "fresh_fraction": fresh,
        "latency_p99_us": latency,
    }


def test_targets_table_compares_each_run_with_each_target():
    rows = bench.targets_table(
        {
            "rt": _figures((12.0, 9.0, 14.0), 250.0, 1, 0.9995, 900.0),
            "no_rt": _figures((20.0, 9.0, 14.0), 2500.0, 30, 0.99, 3000.0),
        }
    )
    by = {r["figure"]: r for r in rows}
    assert set(by) == set(bench.TARGETS)
    assert by["cpu_percent_worst_node"]["rt"] == 14.0 and by["cpu_percent_worst_node"]["no_rt_met"] is False
    assert by["late_periods_per_60s"]["rt"] == 2.0  # 1 in 30 s
    assert all(r["rt_met"] for r in rows) and not any(r["no_rt_met"] for r in rows)


def test_a_missing_figure_is_neither_met_nor_missed():
    fig = _figures((12.0, None, 14.0), None, None, None, None)
    assert all(r["rt"] is None and r["rt_met"] is None for r in bench.targets_table({"rt": fig}))


def test_scheduling_is_read_back_per_process():
    s = bench.scheduling_of({"me": os.getpid(), "gone": 2**22 + 12345})
    assert s["me"]["policy"] == "SCHED_OTHER" and s["me"]["cpus"] == sorted(os.sched_getaffinity(0))
    assert s["gone"] is None
