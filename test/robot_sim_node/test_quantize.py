"""Encoder quantisation of robot_sim_node/encoder.py: floor to counts, wrapped into int32,
against the encoders of the robot file, which are the paper's (Table I)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_sim_node.encoder import quantize

from helpers import BUAP, TERNEUS
from oracles import encoder as oracle

INT32_MIN, INT32_MAX = int(np.iinfo(np.int32).min), int(np.iinfo(np.int32).max)
CPR = BUAP["counts_per_rev"]


def angle(counts, cpr):
    """The angle of a (possibly fractional) count [rad]."""
    return 2.0 * math.pi * counts / cpr


def test_robot_file_has_table_one_encoders():
    assert BUAP["counts_per_rev"] == TERNEUS["table_I_actuators"]["counts_per_rev"]
    assert BUAP["sample_period_s"] == TERNEUS["sample_period_s"]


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
    assert c == (raw - INT32_MIN) % 2**32 + INT32_MIN  # two's complement of the true count
    assert np.int64(c).astype(np.int32) == c  # fits an Int32MultiArray without loss
