"""rig/base/cdr.py: the nodes' hand-made CDR bytes equal rclpy's serialisation and round-trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.base import cdr

serialization = pytest.importorskip("rclpy.serialization")
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, Int32MultiArray  # noqa: E402


def assert_same(ours: bytes, theirs: bytes, padding) -> None:
    """Equal length, equal bytes but at the padding (rclpy's are uninitialised), ours zero there."""
    assert len(ours) == len(theirs)
    pad = set(padding)
    assert all(ours[i] == 0 for i in pad)
    diff = [i for i in range(len(ours)) if i not in pad and ours[i] != theirs[i]]
    assert not diff, f"bytes differ at {diff[:10]}"


NAMES = (["base_yaw", "shoulder_pitch", "elbow_pitch"], ["j1", "j2"], ["a", "bb", "ccc", "dddd"])


@pytest.mark.parametrize("names", NAMES)
def test_joint_state_bytes_equal_rclpy(names):
    n = len(names)
    rng = np.random.default_rng(n)
    enc = cdr.JointStateEncoder(names, (n, n, n))
    for t_ns in (0, 2_500_000, 1_234_567_890_123, 7 * 10**9 + 999_999_999):
        q, v, e = (rng.normal(size=n).tolist() for _ in range(3))
        msg = JointState(name=list(names), position=q, velocity=v, effort=e)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
        assert_same(enc.encode(t_ns, q, v, e), serialization.serialize_message(msg), enc.padding)


@pytest.mark.parametrize("names", NAMES)
def test_joint_state_with_empty_effort_round_trips(names):
    # rclpy's own bytes end in uninitialised padding here, so compare decoded messages.
    n = len(names)
    enc = cdr.JointStateEncoder(names, (n, n, 0))
    q, v = [0.1 * i for i in range(n)], [-math.pi * i for i in range(n)]
    got = serialization.deserialize_message(enc.encode(5_000_000_001, q, v), JointState)
    assert list(got.name) == list(names) and list(got.position) == q and list(got.velocity) == v
    assert list(got.effort) == [] and (got.header.stamp.sec, got.header.stamp.nanosec) == (5, 1)
    assert got.header.frame_id == ""


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_multi_arrays_equal_rclpy(n):
    rng = np.random.default_rng(n)
    f = rng.normal(scale=100, size=n).tolist()
    enc = cdr.MultiArrayEncoder(n, "float64")
    assert_same(enc.encode(f), serialization.serialize_message(Float64MultiArray(data=f)), enc.padding)
    i = rng.integers(-(2**31), 2**31, size=n).tolist()
    enc = cdr.MultiArrayEncoder(n, "int32")
    assert_same(enc.encode(i), serialization.serialize_message(Int32MultiArray(data=i)), enc.padding)
    back = serialization.deserialize_message(cdr.MultiArrayEncoder(n, "int32").encode(i), Int32MultiArray)
    assert list(back.data) == i


def test_values_that_do_not_fit_are_refused():
    import struct

    with pytest.raises(struct.error):
        cdr.MultiArrayEncoder(3, "int32").encode([2**31, 0, 0])
    with pytest.raises(struct.error):
        cdr.MultiArrayEncoder(3, "float64").encode([1.0, 2.0])


def test_clock_bytes_equal_rclpy():
    from rosgraph_msgs.msg import Clock

    enc = cdr.ClockEncoder()
    for t_ns in (0, 2_500_000, 7 * 10**9 + 999_999_999):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 10**9)
        assert_same(enc.encode(t_ns), serialization.serialize_message(msg), enc.padding)
