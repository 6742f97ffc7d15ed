"""The one int32 wrap of rig/base/counter.py, shared by the guard's jump check and the estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encoder_node.estimator import BackwardDifference
from rig.base.counter import wrap_int32, wrap_int32_array
from rig.base.guard import JUMP, check_counts

from helpers import BUAP
from oracles import encoder as oracle

INT32_MIN, INT32_MAX = int(np.iinfo(np.int32).min), int(np.iinfo(np.int32).max)
CPR = BUAP["counts_per_rev"]
T_S = BUAP["sample_period_s"]


EDGES = [INT32_MAX, INT32_MAX + 1, INT32_MIN, INT32_MIN - 1, 0, -1, 2**32, 2**32 + 5]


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
