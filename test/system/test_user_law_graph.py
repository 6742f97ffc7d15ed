"""A user law on the graph: in lockstep it gives byte-identical bags run after run and the batch
engine's bits; in realtime a misbehaving law is never published (withheld, on /diagnostics, one
log line, the plant's watchdog takes over) and the node recovers with it; a runtime ``law`` set
chooses only among the laws loaded at start-up; a law that cannot be imported exits 2 naming it;
the tutorial's law drives the arm within 1 deg of the target."""

import json
import runpy
import subprocess

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig.bags import open_bag
from rig.base import contract
from rig.base.robots import config_dir
from rig.engines.experiment import load_experiment

from helpers import EXPERIMENT, REPO, executable, own_law_registry, rig, ros_env

pytestmark = pytest.mark.timeout(240)
FLAKY = "test/controller_node/faulty_laws.py:Flaky"
EXAMPLE = "examples/my_law.py:FilteredPd"
CONTROL_PLANE = ("/parameter_events", "/rosout")
FAULTS = runpy.run_path(str(REPO / "test/controller_node/faulty_laws.py"))["FAULTS"]


def _payloads(bag):
    out = {}
    for m in open_bag(bag).messages():
        if m.topic not in CONTROL_PLANE:
            out.setdefault(m.topic, []).append(bytes(m.data))
    return out


def test_a_python_law_in_lockstep_is_byte_identical_and_equals_the_batch_engine(domain_id, tmp_path):
    from rig.engines import batch, lockstep

    for name in ("a", "b"):
        out = rig("run", "--mode", "lockstep", "--law", EXAMPLE, "--duration", "0.5", "--domain-id", str(domain_id),
                  "--bag", str(tmp_path / name), timeout_s=150)  # fmt: skip
        assert out.returncode == 0, out.stderr[-2000:]
    first, second = _payloads(tmp_path / "a"), _payloads(tmp_path / "b")
    assert sorted(first) == sorted(second) and all(first[t] == second[t] for t in first), "bags differ"
    with own_law_registry():  # the law loaded in this process is forgotten after the test
        g = lockstep.run_experiment("buap_45_45_90", law=EXAMPLE, duration_s=0.5)
        b = batch.run_experiment("buap_45_45_90", law=EXAMPLE, duration_s=0.5)
    for name in ("q", "qd", "counts", "q_est", "qd_est", "tau_cmd", "tau_raw", "tau_applied", "q_final"):
        assert np.array_equal(getattr(g, name), getattr(b, name)), name
    assert np.abs(b.q[-1]).max() > 0.05, "the arm moved"


def _controller_file(tmp_path, **params) -> str:
    """A second parameter file for the controller (a node's entry in a file beats ``-p``)."""
    path = tmp_path / "controller.yaml"
    path.write_text(json.dumps({contract.CONTROLLER_NODE: {"ros__parameters": params}}))
    return str(path)


def test_a_law_that_cannot_be_imported_exits_2_naming_it(domain_id, tmp_path):
    argv = [executable(contract.CONTROLLER_NODE), "--ros-args", "--params-file", str(config_dir() / EXPERIMENT),
            "--params-file", _controller_file(tmp_path, law="no_such_package.laws:Mine")]  # fmt: skip
    done = subprocess.run(argv, env=ros_env(domain_id), cwd=REPO, capture_output=True, text=True, timeout=60)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "cannot load law 'no_such_package.laws:Mine'" in lines[0], lines
    out = rig("run", "--mode", "batch", "--no-record", "--law", "no_such_package.laws:Mine")
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "no_such_package" in out.stderr, out.stderr


class Probe:
    def __init__(self, graph):
        node = graph.node
        self.truth, self.commands, self.diag, self.errors, self.infos = [], [], [], [], []
        qos = contract.rig_qos(1000)
        node.create_subscription(JointState, contract.TRUE_JOINT_STATES, self.truth.append, qos)
        node.create_subscription(Float64MultiArray, contract.DEFAULT_COMMAND_TOPIC, self.commands.append, qos)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag, 10)
        node.create_subscription(Log, "/rosout", self._on_log, 100)

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.startswith(contract.CONTROLLER_NODE):
                level = s.level[0] if isinstance(s.level, bytes) else s.level
                self.diag.append((level, s.message, {kv.key: kv.value for kv in s.values}))

    def _on_log(self, msg):
        if msg.name == contract.CONTROLLER_NODE and "law" in msg.msg:
            (self.errors if msg.level >= Log.ERROR else self.infos).append(msg.msg)


def test_a_misbehaving_law_never_moves_the_arm_and_the_node_recovers(graph, tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    graph.env["DD_RIG_MARKER"] = str(marker)
    graph.rclpy_node()
    probe = Probe(graph)
    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=true")
    graph.start_node(contract.ESTIMATOR_NODE)
    graph.start_node(contract.CONTROLLER_NODE, "--params-file", _controller_file(tmp_path, law=FLAKY, laws=EXAMPLE))
    ctl = graph.param_client(contract.CONTROLLER_NODE)
    graph.wait(lambda: len(probe.commands) > 200, 30.0, what="the flaky law commanding")
    graph.wait(lambda: len(probe.truth) > 200, 30.0, what="the truth at the probe")  # its own discovery
    for fault, words in sorted(FAULTS.items()):
        ok, reason = ctl.set("flaky.fault", fault)
        assert ok, reason
        graph.wait(lambda w=words: probe.diag and probe.diag[-1][0] == 2 and w in probe.diag[-1][1], 10.0,
                   what=f"fault {fault} on /diagnostics")  # fmt: skip
        before = len(probe.commands)
        graph.wait(lambda: len(probe.diag) >= 2 and probe.diag[-1][0] == 2, 5.0, what="another report")
        assert len(probe.commands) == before, f"fault {fault}: a command was published"
        assert not probe.truth[-1].effort or np.allclose(probe.truth[-1].effort, 0.0), "the plant's watchdog holds"
        ok, reason = ctl.set("flaky.fault", 0)
        assert ok, reason
        graph.wait(lambda b=before: len(probe.commands) > b + 50, 10.0, what=f"commands again after fault {fault}")
    graph.wait(lambda: len(probe.infos) >= len(FAULTS), 10.0, what="the recovery lines")
    assert len(probe.errors) == len(FAULTS), probe.errors  # one line per episode, not one per sample
    assert all(words in line for (_, words), line in zip(sorted(FAULTS.items()), probe.errors)), probe.errors
    # A runtime set never imports code: a law not loaded at start-up is refused, the node as it was.
    ok, reason = ctl.set("law", "test/controller_node/marker_law.py:Marker")
    assert not ok and "never imports code" in reason, reason
    assert not marker.exists(), "the refused law was imported"
    assert ctl.get("law") == FLAKY
    # The law named at start-up (laws) is swapped in and holds the arm within 1 deg of its target.
    ok, reason = ctl.set("law", EXAMPLE)
    assert ok, reason
    target = np.radians(load_experiment("buap_45_45_90").controller["target_deg"])
    graph.wait(lambda: np.abs(np.array(probe.truth[-1].position) - target).max() < np.radians(1.0), 20.0,
               what="the arm within 1 deg of the target")  # fmt: skip
