"""One angle per count (rig.base.counter.rad_per_count): the estimator reads counts with it and
the initial-angle dither spans one count of it; both agree with the quantiser's cpr / 2π."""

from __future__ import annotations

import math

import numpy as np

from encoder_node.estimator import BackwardDifference
from rig.base.counter import rad_per_count
from rig.base.robots import load_robot
from robot_sim_node.encoder import quantize
from robot_sim_node.influences import draw

ROBOT = load_robot("buap_3dof")
CPR = ROBOT["counts_per_rev"]


def test_rad_per_count_is_a_full_turn_over_the_counts():
    np.testing.assert_array_equal(rad_per_count(CPR), [2 * math.pi / c for c in CPR])


def test_the_estimator_reads_a_count_as_the_quantiser_writes_it():
    est = BackwardDifference(CPR, ROBOT["sample_period_s"])
    np.testing.assert_array_equal(est.rad_per_count, rad_per_count(CPR))
    k = np.array([1, 7, -3], dtype=np.int64)
    q_mid = (k + 0.5) * rad_per_count(CPR)  # the middle of count k
    np.testing.assert_array_equal(quantize(q_mid, CPR), k)


def test_the_dithered_start_lies_inside_the_count_that_reads_zero():
    d = draw(5, CPR, ROBOT["torque_limit_nm"], q0_dither_counts=1.0)
    assert np.all(d.q0_rad >= 0) and np.all(d.q0_rad < rad_per_count(CPR))
    np.testing.assert_array_equal(quantize(d.q0_rad, CPR), np.zeros(len(CPR), dtype=np.int64))
