"""The backward-difference estimator of encoder_node/estimator.py, through the counter's wrap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encoder_node.estimator import BackwardDifference
from rig.base.robots import load_robot
from robot_sim_node.encoder import quantize

BUAP = load_robot("buap_3dof")
CPR = BUAP["counts_per_rev"]
T_S = BUAP["sample_period_s"]


def test_first_sample_velocity_is_zero_and_position_is_the_count():
    est = BackwardDifference(CPR, T_S)
    counts = [12345, -67890, 2**31 - 1]
    q, v = est.update(counts)
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_allclose(q, 2 * np.pi * np.asarray(counts) / np.asarray(CPR), rtol=1e-15)
    est.reset()
    _, v2 = est.update([1, 1, 1])
    np.testing.assert_array_equal(v2, 0.0)  # after a reset: a first sample again


def test_backward_difference_on_a_sine():
    """q(t) = A sin(ωt): v_k is (q_k − q_{k−1})/T of the true angle to within one count / T."""
    A = np.array([0.8, 1.3, 2.0])
    w = np.array([2.0, 5.0, 11.0])
    est = BackwardDifference(CPR, T_S)
    res = 2 * np.pi / np.asarray(CPR)
    t = np.arange(2000) * T_S + 0.123
    q_true = A * np.sin(np.outer(t, w))
    worst = 0.0
    for k, qk in enumerate(q_true):
        q, v = est.update(quantize(qk, CPR))
        assert np.all(np.abs(q - qk) < res)  # position: within one count
        if k == 0:
            np.testing.assert_array_equal(v, 0.0)
            continue
        bd = (qk - q_true[k - 1]) / T_S
        err = np.abs(v - bd)
        assert np.all(err < res / T_S), (k, err)
        worst = max(worst, float((err / (res / T_S)).max()))
        # and the estimate tracks the derivative A ω cos(ωt) to O(T)
        assert np.all(np.abs(v - A * w * np.cos(w * t[k])) < A * w * w * T_S + res / T_S)
    assert worst > 0.5  # quantisation error really is present (the bound is not vacuous)


def test_counter_wrap_is_neither_a_jump_nor_a_spike():
    """Counts 2³¹−2 → −2³¹+1 are +3 counts: small positive velocity, continuous position."""
    est = BackwardDifference([CPR[1]], T_S)
    res = 2 * math.pi / CPR[1]
    q0, _ = est.update([2**31 - 2])
    q1, v1 = est.update([-(2**31) + 1])
    assert v1[0] == pytest.approx(3 * res / T_S, rel=1e-12)
    assert q1[0] - q0[0] == pytest.approx(3 * res, rel=1e-9)
    # and back down through the wrap
    q2, v2 = est.update([2**31 - 1])
    assert v2[0] == pytest.approx(-2 * res / T_S, rel=1e-12)
    assert q2[0] - q1[0] == pytest.approx(-2 * res, rel=1e-9)


def test_wrap_through_quantize_and_estimator():
    """A joint spinning through the counter's wrap: velocity stays the true one, no spike."""
    cpr = CPR[0]
    est = BackwardDifference([cpr], T_S)
    res = 2 * math.pi / cpr
    speed = 20.0  # rad/s ≈ 8344 counts per sample
    q_wrap = 2 * math.pi * 2**31 / cpr  # angle of the first wrapped count
    wrapped = False
    q_first = None
    for k in range(200):
        qk = q_wrap + speed * (k - 100) * T_S
        c = quantize([qk], [cpr])
        wrapped |= bool(c[0] < 0)
        q, v = est.update(c)
        if q_first is None:
            q_first = q[0]
            continue
        assert abs(v[0] - speed) < res / T_S
        assert abs((q[0] - q_first) - speed * k * T_S) < 2 * res
    assert wrapped


def test_estimator_rejects_bad_setup():
    with pytest.raises(ValueError):
        BackwardDifference([0, 100], T_S)
    with pytest.raises(ValueError):
        BackwardDifference(CPR, 0.0)
    with pytest.raises(ValueError):
        BackwardDifference(CPR, T_S).update([1, 2])
