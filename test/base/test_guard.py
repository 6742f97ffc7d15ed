"""The pure guards and watchdog of rig/base/guard.py (no ROS)."""

import math

import numpy as np

from rig.base.guard import Rejections, Watchdog, check_counts, check_vector
from rig.base.robots import load_robot

LIMIT = np.array(load_robot("buap_3dof")["torque_limit_nm"])


def test_check_vector_accepts_a_good_command():
    x, reason = check_vector([1.0, -2.0, 0.5], 3, 10 * LIMIT)
    assert reason is None and np.array_equal(x, [1.0, -2.0, 0.5])


def test_check_vector_rejects_length_nonfinite_and_magnitude():
    assert check_vector([1.0, 2.0], 3, LIMIT) == (None, "length")
    assert check_vector([1.0, 2.0, 3.0, 4.0], 3, LIMIT) == (None, "length")
    assert check_vector([1.0, math.nan, 0.0], 3, LIMIT) == (None, "nonfinite")
    assert check_vector([1.0, 0.0, -math.inf], 3, LIMIT) == (None, "nonfinite")
    assert check_vector([0.0, 0.0, 4.0001], 3, LIMIT) == (None, "magnitude")
    assert check_vector([0.0, 1e300, 0.0], 3, 1e3) == (None, "magnitude")


def test_check_counts_is_wrap_safe_and_rejects_jumps():
    prev = np.array([2**31 - 1, 0, -5])
    c, reason = check_counts([-(2**31), 3, -7], 3, prev, 10)
    assert reason is None and c.tolist() == [-(2**31), 3, -7]
    assert check_counts([0, 0, 0], 3, prev, 10) == (None, "jump")
    assert check_counts([0, 0], 3) == (None, "length")
    assert check_counts([2**31, 0, 0], 3) == (None, "range")
    c, reason = check_counts([123456, 0, 0], 3)  # no previous: only length and range
    assert reason is None


def test_rejections_count_by_reason_and_throttle_the_log():
    r = Rejections(log_period_s=1.0)
    assert r.reject("nonfinite", 0.0) is True
    assert r.take_unlogged() == 1
    assert r.reject("length", 0.5) is False
    assert r.reject("length", 0.9) is False
    assert r.reject("magnitude", 1.2) is True
    assert r.take_unlogged() == 3
    r.accept()
    v = r.values()
    assert v["rejected"] == 4 and v["rejected_length"] == 2 and v["rejected_nonfinite"] == 1
    assert v["accepted"] == 1 and v["last_rejection"] == "magnitude"


def test_watchdog_trips_after_the_timeout_and_clears_on_feed():
    w = Watchdog(8)
    assert not any(w.tick() for _ in range(50))  # never fed: not armed, never trips
    w.feed()
    trips = [w.tick() for _ in range(9)]
    assert trips == [False] * 8 + [True] and w.tripped and w.trips == 1
    assert not w.tick()  # trips once
    assert w.feed() is True and not w.tripped
    assert w.feed() is False


def test_watchdog_zero_timeout_is_off():
    w = Watchdog(0)
    w.feed()
    assert not any(w.tick() for _ in range(1000)) and not w.tripped
