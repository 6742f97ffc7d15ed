"""The summaries' torque indices and percentages come from rig.analysis.metrics (one implementation).

Oracles here are the readable numpy forms; limits come from the robot file.
"""

from __future__ import annotations

import numpy as np
import pytest

from rig.analysis import metrics
from rig.base.robots import load_robot
from rig.engines.batch import run_experiment
from rig.studies.sweep.run import measure

ROBOT = load_robot("buap_3dof")
LIMITS = np.asarray(ROBOT["torque_limit_nm"], dtype=float)


def test_raw_limit_fraction_counts_a_command_at_or_beyond_the_limit_without_tolerance():
    just_under = LIMITS * (1.0 - 1e-12)  # inside saturation_fraction's tolerance, not at the limit
    tau = np.vstack([LIMITS, -2.0 * LIMITS, just_under, 0.5 * LIMITS, np.full(3, np.nan)])
    oracle = np.array([[abs(v) >= lim for v, lim in zip(row, LIMITS)] for row in tau]).mean(axis=0)
    np.testing.assert_array_equal(metrics.raw_limit_fraction(tau, LIMITS), oracle)
    np.testing.assert_array_equal(oracle, np.full(3, 2 / 5))
    # the applied-torque fraction, with its tolerance, also counts the sample just under
    np.testing.assert_array_equal(metrics.saturation_fraction(tau, LIMITS), np.full(3, 3 / 5))


def test_relative_and_improvement_percentages():
    assert metrics.relative_pct(11.0, 10.0) == pytest.approx(10.0)
    assert metrics.relative_pct(9.0, 10.0) == pytest.approx(-10.0)
    assert metrics.relative_pct(1.0, 0.0) is None and metrics.relative_pct(1.0, None) is None
    assert metrics.improvement_pct(7.0, 10.0) == pytest.approx(30.0)
    assert metrics.improvement_pct(1.0, 0.0) is None


@pytest.fixture(scope="module")
def result():
    return run_experiment("buap_45_45_90", law="pd", duration_s=0.5, seed=1, influences={"torque_noise_frac": 0.002})


def test_the_batch_summary_and_the_sweep_row_take_their_torque_indices_from_metrics(result):
    peak = np.abs(result.tau_applied).max(axis=0)  # oracle: every sample is finite here
    sat = (np.abs(result.tau_raw) >= LIMITS[None, :]).mean(axis=0)
    assert result.summary()["peak_tau_nm"] == [float(v) for v in peak]
    row = measure(result, ROBOT)
    assert row["status"] == "ok"
    for j in range(ROBOT["n"]):
        assert row[f"peak_tau_nm[{j}]"] == float(peak[j])
        assert row[f"sat_frac[{j}]"] == float(sat[j])
    assert sat.max() > 0, "the PD step should saturate some joint's raw command (else the test shows nothing)"
