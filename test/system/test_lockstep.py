"""Lockstep on simulated time: the graph's order is fixed by design, so two runs of
one config publish byte-identical payloads, sample for sample."""

import sys

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32MultiArray

from rig.base import contract
from rig.base.robots import config_dir, load_robot

from helpers import EXPERIMENT, Graph, fresh_domain_id

pytestmark = pytest.mark.timeout(120)
N_SAMPLES = 300
TOPICS = {
    contract.TRUE_JOINT_STATES: JointState,
    contract.ENCODER_COUNTS: Int32MultiArray,
    contract.JOINT_STATES: JointState,
    contract.DEFAULT_COMMAND_TOPIC: Float64MultiArray,
}


def lockstep_run(graph, composed: bool):
    """Raw payloads of every rig topic over one lockstep run of N_SAMPLES samples."""
    graph.rclpy_node()
    got = {t: [] for t in TOPICS}
    deep = contract.rig_qos(contract.LOCKSTEP_QOS_DEPTH)
    subs = [graph.node.create_subscription(typ, t, got[t].append, deep, raw=True) for t, typ in TOPICS.items()]
    # The probe is one observer that every output of the graph waits for.
    lock = ["-p", "mode:=lockstep", "-p", "observers:=1", "-p", "use_sim_time:=true"]
    args = ["-p", "enabled:=false", *lock, "-p", f"max_samples:={N_SAMPLES}"]
    if composed:
        graph.start(
            "composed",
            [
                sys.executable,
                "-m",
                "rig.engines.composed",
                "--ros-args",
                "--params-file",
                str(config_dir() / EXPERIMENT),
                *args,
            ],
        )
    else:
        graph.start_node(contract.PLANT_NODE, *args)
        graph.start_node(contract.ESTIMATOR_NODE, *lock)
        graph.start_node(contract.CONTROLLER_NODE, *lock)
    graph.wait(lambda: all(s.get_publisher_count() >= 1 for s in subs), what="every publisher matched")
    ok, reason = graph.param_client(contract.PLANT_NODE).set("enabled", True)
    assert ok, reason
    # Samples 0..N each go through counts → estimate → command (the plant does not step after N).
    try:
        graph.wait(lambda: all(len(v) >= N_SAMPLES + 1 for v in got.values()), 30.0, what="the last sample")
    except AssertionError as exc:
        cmds = [deserialize_message(b, Float64MultiArray).data for b in got[contract.DEFAULT_COMMAND_TOPIC]]
        counts = {t: len(v) for t, v in got.items()}
        raise AssertionError(f"{exc}: got {counts} first {cmds[:2]} last {cmds[-2:]}") from None
    graph.close()
    return got


@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_two_lockstep_runs_publish_identical_payloads(graph, tmp_path, composed):
    first = lockstep_run(graph, composed)
    second_graph = Graph(fresh_domain_id(), tmp_path / "second")
    try:
        second = lockstep_run(second_graph, composed)
    finally:
        second_graph.close()
    for topic in TOPICS:
        assert len(first[topic]) == len(second[topic]), topic
        assert first[topic] == second[topic], f"{topic}: payloads differ"
    truth = [deserialize_message(b, JointState) for b in first[contract.TRUE_JOINT_STATES]]
    stamps = [contract.stamp_to_ns(m.header.stamp) for m in truth]
    period_ns = round(load_robot("buap_3dof")["sample_period_s"] * 1e9)
    assert stamps == [k * period_ns for k in range(N_SAMPLES + 1)]
    q_end = np.array(truth[-1].position)
    assert np.all(np.abs(q_end) > 0.05), "the arm moved"
