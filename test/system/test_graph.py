"""The node graph in real processes over DDS: regulation, law swaps, rejected
parameters, and the plant switching between two running controllers."""

import json

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from controller_node.laws import LAWS
from rig.base import contract
from rig.engines.experiment import load_experiment

from helpers import EXPERIMENT, rig

pytestmark = pytest.mark.timeout(120)

CMD = contract.DEFAULT_COMMAND_TOPIC
RAW = contract.controller_topic("torque_raw")
# The graph's experiment file (helpers.Graph.start_rig's default). With the brake on at home
# (q = q̇ = 0, where ĝ = 0) toward its target every law's torque is constant:
_EXPERIMENT = load_experiment(EXPERIMENT.removesuffix(".yaml"))
EXP, ROBOT = _EXPERIMENT.controller, _EXPERIMENT.robot
HE1_RAW = np.array(EXP["he1.kp_nm"])  # Kp f(λ q̃) = Kp to double precision for q̃ ≥ 45°
PD_RAW = np.array(EXP["pd.kp_nm_per_deg"]) * np.array(EXP["target_deg"])


def rig_cli(*args, domain_id, timeout=60):
    return rig(*args, "--domain-id", str(domain_id), timeout_s=timeout)


def test_rig_run_regulates_he1_to_within_one_degree(domain_id, tmp_path):
    duration_s = 5.0
    out = rig("run", "--json", "--domain-id", str(domain_id), "--duration", str(duration_s), "--log-dir", str(tmp_path))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["law"] == EXP["law"] == "he1" and summary["target_deg"] == EXP["target_deg"]
    assert summary["samples"] == round(duration_s / ROBOT["sample_period_s"])
    assert all(abs(e) < 1.0 for e in summary["final_error_deg"]), summary
    assert all(peak <= limit for peak, limit in zip(summary["peak_torque_nm"], ROBOT["torque_limit_nm"]))


def _raw_torques(graph, depth: int = contract.QOS_DEPTH):
    return graph.collect(Float64MultiArray, RAW, lambda m: np.array(m.data), depth=depth)


def test_law_swap_shows_on_the_torque_topic_within_two_samples(graph):
    graph.start_rig(plant_enabled=False)
    graph.rclpy_node()
    # depth 2: what the probe takes after the set is what the controller sent then, not a
    # backlog queued while the probe was not spinning (the rig's depth is 100 samples)
    raw = _raw_torques(graph, depth=2)
    graph.wait(lambda: len(raw) > 5 and np.allclose(raw[-1], HE1_RAW), what="HE1 torques")
    ok, reason = graph.param_client(contract.CONTROLLER_NODE).set("law", "pd")
    assert ok, reason
    seen = len(raw)
    graph.wait(lambda: len(raw) >= seen + 10, what="torques after the swap")
    after = raw[seen:]
    first_pd = next(i for i, t in enumerate(after) if np.allclose(t, PD_RAW))
    assert first_pd <= 2, f"the swap took {first_pd} samples"
    assert all(np.allclose(t, PD_RAW) for t in after[first_pd:])


@pytest.mark.parametrize(
    "name,value,reason_part",
    [
        ("law", "bogus", "known: " + ", ".join(LAWS)),
        ("he1.kv_nm", "[-1.0, 0.5, 0.1]", "must be >= 0"),
        ("target_deg", "[45.0, 45.0, 400.0]", "outside"),
        ("target_deg", "[45.0, 45.0]", "3 values"),
        ("target_deg", "fast", "type"),
        ("state_timeout_samples", "5", "read-only"),
    ],
)
def test_rejected_parameter_leaves_law_and_gains_unchanged(graph, name, value, reason_part):
    graph.start_rig(plant_enabled=False)
    graph.rclpy_node()
    raw = _raw_torques(graph)
    graph.wait(lambda: len(raw) > 5, what="torques")
    client = graph.param_client(contract.CONTROLLER_NODE)
    before = {p: client.get(p) for p in ("law", "target_deg", "he1.kv_nm", "he1.kp_nm")}
    out = rig_cli("param", "set", contract.CONTROLLER_NODE, name, value, domain_id=graph.domain_id)
    assert out.returncode == 1, out.stdout + out.stderr
    assert reason_part in out.stderr and "\n" not in out.stderr.strip()
    assert {p: client.get(p) for p in before} == before
    seen = len(raw)
    graph.wait(lambda: len(raw) >= seen + 5, what="torques after the refusal")
    assert all(np.allclose(t, HE1_RAW) for t in raw[seen:])


def test_plant_switches_between_two_running_controllers(graph):
    graph.start_rig(plant_enabled=True)
    # A second controller under another name that commands exactly zero torque.
    zero = [
        "-p",
        "law:=pd_nocomp",
        "-p",
        "pd.kp_nm_per_deg:=[0.0, 0.0, 0.0]",
        "-p",
        "pd.kv_nms_per_deg:=[0.0, 0.0, 0.0]",
    ]
    graph.start_node(contract.CONTROLLER_NODE, "-r", "__node:=ctrl_b", *zero, name="ctrl_b")
    graph.rclpy_node()
    efforts = graph.collect(JointState, contract.TRUE_JOINT_STATES, lambda m: np.array(m.effort))
    graph.wait(lambda: len(efforts) > 5 and np.any(efforts[-1] != 0), what="the plant driven by controller_node")
    plant = graph.param_client(contract.PLANT_NODE)
    ok, reason = plant.set("command_topic", contract.controller_topic("torque_command", "ctrl_b"))
    assert ok, reason
    graph.wait(
        lambda: len(efforts) > 20 and all(np.all(e == 0) for e in efforts[-20:]),
        what="the plant driven by ctrl_b (zero torque)",
    )
    ok, reason = plant.set("command_topic", CMD)
    assert ok, reason
    graph.wait(lambda: np.any(efforts[-1] != 0), what="the plant driven by controller_node again")
    ok, reason = plant.set("command_topic", "not a topic!")
    assert not ok and "command_topic" in reason
    assert plant.get("command_topic") == CMD
