"""Reliability of the graph in real processes: malformed inputs dropped and counted on
/diagnostics, the plant's command watchdog, the controller's stale-state watchdog, and
killed nodes (docs/reliability.md). Each test removes its protection's effect if the
protection is removed: a NaN would reach the truth's effort, the arm would keep the last
torque, the controller would keep commanding."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32MultiArray

from rig.base import contract

from helpers import BUAP

pytestmark = pytest.mark.timeout(120)
T_S = BUAP["sample_period_s"]

CMD = contract.DEFAULT_COMMAND_TOPIC
GOOD = [1.0, 2.0, 0.5]
TIMEOUT = 80  # samples (200 ms): the test's Python publisher may stall on a loaded machine
BAD = [[math.nan, 0.0, 0.0], [0.0, math.inf, 0.0], [1.0, 2.0], [1.0, 2.0, 0.5, 0.0], [0.0, 1e9, 0.0]]


class Probe:
    """The test's node: records truth, estimates, commands and diagnostics."""

    def __init__(self, graph, truth=True, states=False, commands=False):
        self.graph = graph
        node = graph.node
        self.truth, self.states, self.commands, self.diag = [], [], [], {}
        self.diag_count = 0
        qos = contract.rig_qos(1000)  # deep: a probe lagging on a loaded machine loses nothing
        if truth:
            node.create_subscription(JointState, contract.TRUE_JOINT_STATES, self.truth.append, qos)
        if states:
            node.create_subscription(JointState, contract.JOINT_STATES, self.states.append, qos)
        if commands:
            node.create_subscription(Float64MultiArray, CMD, lambda m: self.commands.append(list(m.data)), qos)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag, 10)

    def settle(self, reports: int = 3):
        """Wait for a few more diagnostics reports (~1 s): what the probe had queued is read."""
        n = self.diag_count
        self.graph.wait(lambda: self.diag_count >= n + reports, what="more diagnostics")

    def _on_diag(self, msg):
        self.diag_count += 1
        for s in msg.status:
            self.diag[s.name.split(":")[0]] = (
                s.level[0] if isinstance(s.level, bytes) else s.level,
                s.message,
                {kv.key: kv.value for kv in s.values},
            )

    def efforts(self):
        return [np.array(m.effort) for m in self.truth]


def _publisher_timer(graph, topic, msg_type, payload):
    """Publish ``payload()`` (None: nothing) every 2.5 ms from the test node."""
    pub = graph.node.create_publisher(msg_type, topic, contract.rig_qos())

    def tick():
        for data in payload():
            pub.publish(msg_type(data=data))

    return pub, graph.node.create_timer(T_S, tick)


def test_plant_drops_bad_commands_and_goes_safe_when_they_stop(graph):
    # A longer timeout than the default 8 samples: this test's publisher is a Python timer
    # on a loaded machine and may stall for tens of ms (the default is tested in test_guard).
    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=true", "-p", f"command_timeout_samples:={TIMEOUT}")
    graph.rclpy_node()
    probe = Probe(graph)
    mode = {"send": [GOOD]}
    _publisher_timer(graph, CMD, Float64MultiArray, lambda: mode["send"])
    graph.wait(lambda: probe.truth and np.allclose(probe.efforts()[-1], GOOD), what="the plant applying GOOD")
    # Every good command is followed by bad ones: the plant must keep applying GOOD.
    seen = len(probe.truth)
    mode["send"] = [GOOD, *BAD]
    graph.wait(
        lambda: (
            "robot_sim_node" in probe.diag
            and int(probe.diag["robot_sim_node"][2]["rejected"]) > 100
            and len(probe.truth) > seen + 100
        ),
        what="rejections reported on /diagnostics",
    )
    efforts = probe.efforts()[seen:]
    # GOOD, or zero where the publisher stalled past the timeout (a loaded machine): never
    # anything a bad command would give (NaN, the 50 N m limit of joint 2, ...).
    other = [(i, e) for i, e in enumerate(efforts) if not (np.allclose(e, GOOD) or np.all(e == 0))]
    assert not other, other
    assert sum(np.allclose(e, GOOD) for e in efforts) > 50
    level, message, values = probe.diag["robot_sim_node"]
    assert level == 1 and "malformed" in message
    for key in ("rejected_nonfinite", "rejected_length", "rejected_magnitude"):
        assert int(values[key]) > 0, values
    assert values["watchdog_tripped"] == "False"
    # Commands stop: within the timeout (8 samples, plus scheduling slack) the torque is zero.
    mode["send"] = []
    k_stop = len(probe.truth)
    graph.wait(lambda: len(probe.truth) > k_stop + TIMEOUT + 300, what="samples after the commands stopped")
    efforts = probe.efforts()[k_stop:]
    # Safe from the sample after the last torque on (a stall may trip the watchdog earlier,
    # and a command still in flight switch the torque on once more).
    first_zero = 1 + max([i for i, e in enumerate(efforts) if np.any(e != 0)], default=-1)
    # Bounds in samples received by the probe, which may lag the plant: the exact count is
    # the watchdog's unit test (test_guard.py).
    assert TIMEOUT // 2 <= first_zero <= TIMEOUT + 200, f"zero torque after {first_zero} samples"
    assert all(np.all(e == 0) for e in efforts[first_zero:]), [e[0] for e in efforts]
    graph.wait(lambda: probe.diag["robot_sim_node"][0] == 2, what="the watchdog reported on /diagnostics")
    assert "drives disabled" in probe.diag["robot_sim_node"][1]
    # Only bad commands: still safe (they do not feed the watchdog).
    mode["send"] = BAD
    k = len(probe.truth)
    graph.wait(lambda: len(probe.truth) > k + 40, what="samples under bad commands")
    assert all(np.all(e == 0) for e in probe.efforts()[k:])
    # Commands return: the plant takes them again.
    mode["send"] = [GOOD]
    graph.wait(lambda: np.allclose(probe.efforts()[-1], GOOD), what="the plant taking commands again")
    graph.wait(lambda: probe.diag["robot_sim_node"][0] != 2, what="the watchdog cleared on /diagnostics")
    assert int(probe.diag["robot_sim_node"][2]["watchdog_trips"]) >= 1


def test_estimator_drops_malformed_counts(graph):
    graph.start_node(contract.ESTIMATOR_NODE)
    graph.rclpy_node()
    probe = Probe(graph, truth=False, states=True)
    pub = graph.node.create_publisher(Int32MultiArray, contract.ENCODER_COUNTS, contract.rig_qos(1000))
    good = [[1000 + i, 2000 + 2 * i, -i] for i in range(20)]

    def primed():  # until the estimator answers (both directions matched)
        pub.publish(Int32MultiArray(data=good[0]))
        return probe.states

    graph.wait(primed, what="the estimator answering")
    graph.wait(lambda: "encoder_node" in probe.diag, what="the estimator's diagnostics")
    probe.states.clear()
    bad = [[1, 2], [1, 2, 3, 4], [2**30, 0, 0]]  # short, long, a jump of ~2.6e5 rad/s
    for i, counts in enumerate(good):
        pub.publish(Int32MultiArray(data=counts))
        if i % 4 == 1:
            for b in bad:
                pub.publish(Int32MultiArray(data=b))
        n = len(probe.states)
        graph.wait(lambda n=n: len(probe.states) > n, what=f"the estimate of good reading {i}")
    graph.wait(lambda: len(probe.states) >= len(good), what="estimates of the good counts")
    graph.wait(
        lambda: "encoder_node" in probe.diag and probe.diag["encoder_node"][2]["rejected"] == str(5 * len(bad)),
        what="the rejections on /diagnostics",
    )
    graph.wait(lambda: "encoder_node" in probe.diag and probe.diag["encoder_node"][0] == 1, what="a warning")
    assert len(probe.states) == len(good)
    v = np.array([s.velocity for s in probe.states])
    assert np.all(np.abs(v) < 1.0), "an estimate came from a malformed reading"


def test_controller_drops_malformed_states_and_withholds_on_stale_state(graph):
    graph.start_node(contract.CONTROLLER_NODE)
    graph.rclpy_node()
    probe = Probe(graph, truth=False, commands=True)
    good = {"position": [0.1, 0.2, 0.3], "velocity": [0.0, 0.0, 0.0]}
    bad = [
        {"position": [math.nan, 0.2, 0.3], "velocity": [0.0] * 3},
        {"position": [0.1, 0.2, 0.3], "velocity": [0.0, math.inf, 0.0]},
        {"position": [0.1, 0.2], "velocity": [0.0] * 3},
        {"position": [1e12, 0.2, 0.3], "velocity": [0.0] * 3},
    ]
    mode = {"send": [good]}
    pub = graph.node.create_publisher(JointState, contract.JOINT_STATES, contract.rig_qos())

    def tick():
        for s in mode["send"]:
            pub.publish(JointState(position=s["position"], velocity=s["velocity"]))

    graph.node.create_timer(T_S, tick)
    graph.wait(lambda: len(probe.commands) > 20, what="commands from good states")
    reference = probe.commands[-1]
    mode["send"] = [good, *bad]
    graph.wait(
        lambda: "controller_node" in probe.diag and int(probe.diag["controller_node"][2]["rejected"]) > 100,
        what="rejected states on /diagnostics",
    )
    seen = len(probe.commands)
    graph.wait(lambda: len(probe.commands) > seen + 20, what="more commands")
    assert all(c == reference for c in probe.commands), "a malformed state reached the law"
    # The state stops: after the timeout the controller commands nothing.
    mode["send"] = []
    graph.wait(lambda: probe.diag["controller_node"][0] == 2, what="the stale state reported")
    probe.settle()
    stopped = len(probe.commands)
    probe.settle()
    assert int(probe.diag["controller_node"][2]["commands_withheld"]) > 100
    assert len(probe.commands) == stopped, "commands while the state was stale"
    mode["send"] = [good]
    graph.wait(lambda: len(probe.commands) > stopped + 10, what="commands again once the state is fresh")


def test_killed_controller_plant_goes_safe_and_a_restarted_one_resumes(graph):
    graph.start_rig(plant_enabled=True)
    graph.rclpy_node()
    probe = Probe(graph)
    graph.wait(lambda: len(probe.truth) > 50 and np.any(probe.efforts()[-1] != 0), what="the arm driven")
    controller = next(c for c in graph.children if c.name == contract.CONTROLLER_NODE)
    graph.kill(controller)
    k = len(probe.truth)
    graph.wait(lambda: len(probe.truth) > k + 300, what="samples after the kill")
    efforts = probe.efforts()[k:]
    first_zero = 1 + max([i for i, e in enumerate(efforts) if np.any(e != 0)], default=-1)
    # (counted in samples the probe had received at the kill, which lag the plant by up to
    # a few hundred ms on a loaded machine; the exact count is test_guard.py's)
    assert first_zero <= 8 + 200, f"torque on until {first_zero} samples after the kill"
    graph.wait(lambda: probe.diag.get("robot_sim_node", (0,))[0] == 2, what="the plant reporting drives disabled")
    graph.start_node(contract.CONTROLLER_NODE, name="controller_node_2")
    graph.wait(lambda: np.any(probe.efforts()[-1] != 0), timeout_s=30, what="the restarted controller driving")
    graph.wait(lambda: probe.diag["robot_sim_node"][0] != 2, what="the watchdog cleared")


def test_killed_estimator_controller_withholds_and_plant_goes_safe(graph):
    graph.start_rig(plant_enabled=True)
    graph.rclpy_node()
    probe = Probe(graph, commands=True)
    graph.wait(lambda: len(probe.truth) > 50 and np.any(probe.efforts()[-1] != 0), what="the arm driven")
    estimator = next(c for c in graph.children if c.name == contract.ESTIMATOR_NODE)
    graph.kill(estimator)
    graph.wait(lambda: probe.diag.get("controller_node", (0,))[0] == 2, what="the controller withholding")
    graph.wait(lambda: probe.diag.get("robot_sim_node", (0,))[0] == 2, what="the plant's drives disabled")
    probe.settle()
    n, k = len(probe.commands), len(probe.truth)
    graph.wait(lambda: len(probe.truth) > k + 40, what="samples after")
    assert len(probe.commands) == n
    assert all(np.all(e == 0) for e in probe.efforts()[k:])


def test_second_command_publisher_is_reported_and_refused_in_strict_mode(graph):
    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=true", "-p", "strict_command_source:=true")
    graph.start_node(contract.ESTIMATOR_NODE)
    graph.start_node(contract.CONTROLLER_NODE)
    graph.rclpy_node("stray_laptop")
    probe = Probe(graph)
    graph.wait(
        lambda: len(probe.truth) > 50 and np.any(probe.efforts()[-1] != 0),
        what="the arm driven by its own controller in strict mode",
    )
    # A stray publisher (another laptop's controller) appears on the command topic.
    stray, timer = _publisher_timer(graph, CMD, Float64MultiArray, lambda: [[0.0, 40.0, 0.0]])
    graph.wait(
        lambda: (
            "robot_sim_node" in probe.diag
            and probe.diag["robot_sim_node"][2]["command_publishers"] == "2"
            and probe.diag["robot_sim_node"][0] >= 1
        ),
        what="the second publisher reported",
    )
    assert "/stray_laptop" in probe.diag["robot_sim_node"][2]["command_publisher_nodes"]
    graph.wait(lambda: int(probe.diag["robot_sim_node"][2]["rejected_source"]) > 0, what="refused commands")
    k = len(probe.truth)
    graph.wait(lambda: len(probe.truth) > k + 40, what="samples with the stray")
    graph.wait(lambda: all(np.all(e == 0) for e in probe.efforts()[-20:]), what="strict mode going safe")
    assert not any(np.isclose(e[1], 40.0) for e in probe.efforts()[k:]), "the stray drove the arm"
    # Not strict: the stray's commands are taken (the arm's owner decides), but reported.
    ok, reason = graph.param_client(contract.PLANT_NODE).set("strict_command_source", False)
    assert ok, reason
    graph.wait(lambda: any(np.isclose(e[1], 40.0) for e in probe.efforts()[-20:]), what="the stray accepted")
    graph.wait(
        lambda: probe.diag["robot_sim_node"][0] == 1 and "accepted" in probe.diag["robot_sim_node"][1],
        what="the second publisher reported as a warning",
    )
    # The stray leaves: strict again, its own controller drives the arm again.
    ok, reason = graph.param_client(contract.PLANT_NODE).set("strict_command_source", True)
    assert ok, reason
    timer.cancel()
    graph.node.destroy_publisher(stray)
    graph.wait(lambda: probe.diag["robot_sim_node"][2]["command_publishers"] == "1", what="the stray gone")
    graph.wait(
        lambda: all(np.any(e != 0) and not np.isclose(e[1], 40.0) for e in probe.efforts()[-20:]),
        what="the arm driven by its own controller again",
    )


def test_strict_mode_refuses_a_stray_that_takes_the_dead_controllers_name(graph):
    """The controller dies; a stray node named controller_node publishes on its topic: same
    name, new DDS writer (GID) — refused until strict mode is set again."""
    import rclpy

    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=true", "-p", "strict_command_source:=true")
    graph.start_node(contract.ESTIMATOR_NODE)
    graph.start_node(contract.CONTROLLER_NODE)
    graph.rclpy_node()
    probe = Probe(graph)
    graph.wait(lambda: len(probe.truth) > 50 and np.any(probe.efforts()[-1] != 0), what="the arm driven")
    graph.wait(
        lambda: probe.diag.get("robot_sim_node", (0, "", {}))[2].get("strict_pinned_gid"),
        what="the controller's writer pinned",
    )
    pinned = probe.diag["robot_sim_node"][2]["strict_pinned_gid"]
    graph.kill(next(c for c in graph.children if c.name == contract.CONTROLLER_NODE))
    impostor = rclpy.create_node(contract.CONTROLLER_NODE)  # the dead controller's name
    graph.executor.add_node(impostor)
    pub = impostor.create_publisher(Float64MultiArray, CMD, contract.rig_qos())
    timer = impostor.create_timer(T_S, lambda: pub.publish(Float64MultiArray(data=[0.0, 40.0, 0.0])))
    try:
        # (the killed writer stays in the DDS graph until its lease expires: refused meanwhile too)
        graph.wait(lambda: "changed" in probe.diag["robot_sim_node"][1], timeout_s=90, what="the new writer reported")
        assert probe.diag["robot_sim_node"][2]["command_publisher_nodes"] == "/" + contract.CONTROLLER_NODE
        assert probe.diag["robot_sim_node"][2]["strict_pinned_gid"] == pinned
        k = len(probe.truth)
        graph.wait(lambda: len(probe.truth) > k + 100, what="samples with the impostor")
        assert not any(np.isclose(e[1], 40.0) for e in probe.efforts()[k:]), "the impostor drove the arm"
        assert int(probe.diag["robot_sim_node"][2]["rejected_source"]) > 0
        # The operator accepts the new writer by setting strict mode again: it is pinned and obeyed.
        ok, reason = graph.param_client(contract.PLANT_NODE).set("strict_command_source", True)
        assert ok, reason
        graph.wait(lambda: any(np.isclose(e[1], 40.0) for e in probe.efforts()[-20:]), what="the new writer accepted")
    finally:
        timer.cancel()
        graph.executor.remove_node(impostor)
        impostor.destroy_node()
