"""The topic contract lists only topics a node publishes (a listed, unpublished topic misleads readers)."""

from __future__ import annotations

import ast
from pathlib import Path

from rig.base import contract
from rig.base.robots import ROBOTS, load_robot

ROOT = Path(__file__).resolve().parents[2]


def _published_constants(node_file: Path) -> set:
    """The ``contract.X`` names passed as the topic of ``create_publisher(type, topic, ...)`` in a node."""
    out = set()
    for call in ast.walk(ast.parse(node_file.read_text())):
        if (
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr == "create_publisher"
            and len(call.args) >= 2
            and isinstance(call.args[1], ast.Attribute)
            and isinstance(call.args[1].value, ast.Name)
            and call.args[1].value.id == "contract"
        ):
            out.add(call.args[1].attr)
    return out


def test_every_private_controller_topic_of_the_contract_is_published_by_the_controller():
    published = {getattr(contract, name) for name in _published_constants(ROOT / "controller_node" / "node.py")}
    assert set(contract.CONTROLLER_TYPES) <= published, set(contract.CONTROLLER_TYPES) - published
    assert not hasattr(contract, "CONTROLLER_REFERENCE")


def test_split_ns_is_the_inverse_of_stamp_to_ns():
    class Stamp:
        sec = nanosec = 0

    for t_ns in (0, 1, 999_999_999, 1_000_000_000, 2_500_000 * 801, 1_765_000_000_123_456_789, -1):
        sec, nanosec = contract.split_ns(t_ns)
        assert 0 <= nanosec < contract.NS_PER_S
        stamp = Stamp()
        contract.ns_to_stamp(t_ns, stamp)
        assert (stamp.sec, stamp.nanosec) == (sec, nanosec)
        assert contract.stamp_to_ns(stamp) == t_ns


def test_sample_time_is_k_periods_in_whole_nanoseconds():
    for name in ROBOTS:
        period_s = load_robot(name)["sample_period_s"]
        period_ns = round(period_s * 1e9)
        for k in (0, 1, 2, 400, 801, 2000, 3_600 * 400):
            assert contract.sample_time_ns(k, period_s) == k * period_ns
