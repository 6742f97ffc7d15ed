"""Encoder quantisation, the 32-bit counter, and the backward-difference estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles import encoder as oracle

from encoder_node.estimator import BackwardDifference
from rig.base.counter import wrap_int32, wrap_int32_array
from rig.base.guard import JUMP, check_counts
from rig.base.robots import load_robot
from robot_sim_node.encoder import quantize

INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1
CPR = [2621440, 4096000, 2621440]  # Table I
T_S = 0.0025


def angle(counts, cpr):
    """The angle of a (possibly fractional) count [rad]."""
    return 2.0 * math.pi * counts / cpr


def test_robot_file_has_table_one_encoders():
    assert load_robot("buap_3dof")["counts_per_rev"] == CPR


# -- quantize -----------------------------------------------------------------------------


@pytest.mark.parametrize("k", [0, 1, 7, 1000, 1234567, -1, -2, -1000, -1234567])
def test_quantize_floors_at_count_boundaries(k):
    """Slightly below the edge of count k reads k − 1, slightly above reads k (floor)."""
    for cpr in sorted(set(CPR)):
        above = angle(k + 1e-3, cpr)
        below = angle(k - 1e-3, cpr)
        np.testing.assert_array_equal(quantize([above], [cpr]), [k])
        np.testing.assert_array_equal(quantize([below], [cpr]), [k - 1])
        mid = angle(k + 0.5, cpr)
        np.testing.assert_array_equal(quantize([mid], [cpr]), [k])


def test_quantize_negative_angles_floor_toward_minus_infinity():
    cpr = CPR[1]
    # half a count below zero is count −1, not 0 (truncation would give 0)
    np.testing.assert_array_equal(quantize([angle(-0.5, cpr)], [cpr]), [-1])
    np.testing.assert_array_equal(quantize([angle(-0.001, cpr)], [cpr]), [-1])
    np.testing.assert_array_equal(quantize([-1e-15], [cpr]), [-1])
    np.testing.assert_array_equal(quantize([0.0], [cpr]), [0])
    np.testing.assert_array_equal(quantize([angle(-2.5, cpr)], [cpr]), [-3])


def test_quantize_is_per_joint_and_matches_floor():
    rng = np.random.default_rng(11)
    q = rng.uniform(-4 * math.pi, 4 * math.pi, (500, 3))
    for row in q:
        c = quantize(row, CPR)
        assert c.shape == (3,) and c.dtype == np.int64
        expected = [math.floor(x * n / (2 * math.pi)) for x, n in zip(row, CPR)]
        np.testing.assert_array_equal(c, expected)
        # the reading is within one count below the true angle
        err = row - 2 * math.pi * c / np.asarray(CPR)
        assert np.all(err >= 0.0) and np.all(err < 2 * math.pi / np.asarray(CPR))


# -- the 32-bit counter --------------------------------------------------------------------


EDGES = [INT32_MAX, INT32_MAX + 1, INT32_MIN, INT32_MIN - 1, 0, -1, 2 ** 32, 2 ** 32 + 5]


def test_wrap_int32_edges():
    expected = [INT32_MAX, INT32_MIN, INT32_MIN, INT32_MAX, 0, -1, 0, 5]
    np.testing.assert_array_equal(wrap_int32_array(np.array(EDGES, dtype=np.int64)), expected)
    np.testing.assert_array_equal(oracle.wrap_int32(EDGES), expected)
    assert [wrap_int32(np.int64(c)) for c in EDGES] == expected  # the kernel, one integer at a time


def test_one_wrap_for_quantize_estimator_and_guard():
    """The guard's jump check and the estimator's difference take the same wrap: +3 counts through 2³¹."""
    c0, c1 = np.array([INT32_MAX - 1]), np.array([INT32_MIN + 1])
    assert check_counts(c1, 1, previous=c0, max_jump_counts=3) == (c1, None)
    assert check_counts(c1, 1, previous=c0, max_jump_counts=2)[1] == JUMP
    est = BackwardDifference([CPR[0]], T_S)
    est.update(c0)
    _, v = est.update(c1)
    assert v[0] == pytest.approx(3 * 2 * math.pi / CPR[0] / T_S, rel=1e-12)


def test_quantize_kernel_equals_the_oracle():
    rng = np.random.default_rng(3)
    cpr = np.array(CPR)
    for scale in (1e-6, 1.0, 1e3, 1e4, 1e13):
        for _ in range(200):
            q = rng.normal(scale=scale, size=3)
            np.testing.assert_array_equal(quantize(q, cpr), oracle.quantize(q, cpr))


@pytest.mark.parametrize("turns", [1e3, 1e4, -1e4, 123456.789])
def test_huge_angle_wraps_into_int32(turns):
    cpr = CPR[1]
    q = 2 * math.pi * turns
    raw = math.floor(q * cpr / (2 * math.pi))
    assert not INT32_MIN <= raw <= INT32_MAX  # these really overflow the counter
    c = int(quantize([q], [cpr])[0])
    assert INT32_MIN <= c <= INT32_MAX
    assert c == (raw - INT32_MIN) % 2 ** 32 + INT32_MIN  # two's complement of the true count
    assert np.int64(c).astype(np.int32) == c  # fits an Int32MultiArray without loss


# -- the estimator ---------------------------------------------------------------------------


def test_first_sample_velocity_is_zero_and_position_is_the_count():
    est = BackwardDifference(CPR, T_S)
    counts = [12345, -67890, 2 ** 31 - 1]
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
    q0, _ = est.update([2 ** 31 - 2])
    q1, v1 = est.update([-(2 ** 31) + 1])
    assert v1[0] == pytest.approx(3 * res / T_S, rel=1e-12)
    assert q1[0] - q0[0] == pytest.approx(3 * res, rel=1e-9)
    # and back down through the wrap
    q2, v2 = est.update([2 ** 31 - 1])
    assert v2[0] == pytest.approx(-2 * res / T_S, rel=1e-12)
    assert q2[0] - q1[0] == pytest.approx(-2 * res, rel=1e-9)


def test_wrap_through_quantize_and_estimator():
    """A joint spinning through the counter's wrap: velocity stays the true one, no spike."""
    cpr = CPR[0]
    est = BackwardDifference([cpr], T_S)
    res = 2 * math.pi / cpr
    speed = 20.0  # rad/s ≈ 8344 counts per sample
    q_wrap = 2 * math.pi * 2 ** 31 / cpr  # angle of the first wrapped count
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
