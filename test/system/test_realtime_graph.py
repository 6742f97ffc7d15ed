"""Real-time scheduling and the controller's trigger, in the graph of real processes.

- Every node asks for SCHED_FIFO at its ``rt_priority`` and mlockall once warm: the policy
  is read back from the running processes (the OS) and from their /diagnostics.
- A node the OS refuses (no CAP_SYS_NICE / CAP_IPC_LOCK, RLIMIT_RTPRIO 0) logs one WARN line
  naming what was refused and works on.
- ``trigger: timer`` regulates the arm to its target, and no command comes from a state
  used twice (each command is matched to the states the controller received).
- ``trigger: timer`` in lockstep is refused at start with its reason (exit 2).
"""

import os
import shutil
import subprocess
from collections import Counter

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from controller_node.parameters import TABLE as CONTROLLER_TABLE
from controller_node.settings import regulator
from rig.base import contract
from rig.base.processes import executable
from rig.base.robots import config_dir
from rig.engines.experiment import load_experiment

from helpers import EXPERIMENT, unprivileged

pytestmark = pytest.mark.timeout(120)

NODE_PRIORITY = CONTROLLER_TABLE["rt_priority"].default
_EXPERIMENT = load_experiment(EXPERIMENT.removesuffix(".yaml"))
EXP, ROBOT = _EXPERIMENT.controller, _EXPERIMENT.robot
T = ROBOT["sample_period_s"]
RAW = contract.controller_topic(contract.CONTROLLER_TORQUE_RAW)
NODES = (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE)
REFUSED = "real-time request refused"


def _may_ask():
    import resource

    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= NODE_PRIORITY


def _diagnostics(graph) -> dict:
    """node name → the values of its latest /diagnostics status (the dict grows while the test spins)."""
    latest = {}

    def keep(msg):
        for status in msg.status:
            latest[status.name.split(":")[0]] = {kv.key: kv.value for kv in status.values}

    graph.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, keep, 10)
    return latest


@pytest.mark.skipif(not _may_ask(), reason="neither root nor an RLIMIT_RTPRIO that allows SCHED_FIFO")
def test_every_node_runs_sched_fifo_with_memory_locked_read_back_from_the_os_and_diagnostics(graph):
    graph.start_rig(plant_enabled=False)
    graph.rclpy_node()
    diag = _diagnostics(graph)
    graph.wait(
        lambda: all(diag.get(n, {}).get("rt_policy") == "SCHED_FIFO" for n in NODES), what="SCHED_FIFO on /diagnostics"
    )
    for child in graph.children:
        pid = child.popen.pid
        assert os.sched_getscheduler(pid) == os.SCHED_FIFO, child.name
        assert os.sched_getparam(pid).sched_priority == NODE_PRIORITY, child.name
        v = diag[child.name]
        assert v["rt_priority_in_force"] == str(NODE_PRIORITY)
        threads, of = map(int, v["rt_threads_at_policy"].split("/"))
        assert threads == of >= 1
        assert int(v["memory_locked_kB"]) > 0
        assert v["cpus_allowed"] == ",".join(map(str, sorted(os.sched_getaffinity(pid))))
        assert REFUSED not in child.log_path.read_text(errors="replace")


@pytest.mark.skipif(not (shutil.which("prlimit") and shutil.which("setpriv")), reason="needs prlimit and setpriv")
def test_a_refused_node_logs_one_warn_line_and_commands_on(graph):
    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=false")
    graph.start_node(contract.ESTIMATOR_NODE)
    argv = [executable(contract.CONTROLLER_NODE), "--ros-args", "--params-file", str(config_dir() / EXPERIMENT)]
    controller = graph.start(contract.CONTROLLER_NODE, unprivileged(argv))
    graph.rclpy_node()
    diag = _diagnostics(graph)
    raw = graph.collect(Float64MultiArray, RAW)
    graph.wait(lambda: len(raw) > 50 and contract.CONTROLLER_NODE in diag, what="commands and diagnostics")
    lines = [line for line in controller.log_path.read_text(errors="replace").splitlines() if REFUSED in line]
    assert len(lines) == 1, lines
    assert "WARN" in lines[0] and "mlockall" in lines[0] and f"SCHED_FIFO priority {NODE_PRIORITY}" in lines[0]
    assert os.sched_getscheduler(controller.popen.pid) == os.SCHED_OTHER
    assert diag[contract.CONTROLLER_NODE]["rt_policy"] == "SCHED_OTHER"
    assert diag[contract.CONTROLLER_NODE]["memory_locked_kB"] == "0"


def _states(graph):
    return graph.collect(JointState, contract.JOINT_STATES, lambda m: (tuple(m.position), tuple(m.velocity)), 5000)


def test_trigger_timer_regulates_to_the_target_and_never_uses_a_state_twice(graph):
    duration_s = 5.0
    graph.start_node(contract.PLANT_NODE, "-p", "enabled:=false", "-p", f"max_samples:={round(duration_s / T)}")
    graph.start_node(contract.ESTIMATOR_NODE)
    graph.start_node(contract.CONTROLLER_NODE, "-p", "trigger:=timer")
    graph.rclpy_node()
    diag = _diagnostics(graph)
    states = _states(graph)
    raw = graph.collect(Float64MultiArray, RAW, lambda m: tuple(m.data), 5000)
    last_ns = round(duration_s / T) * round(T * 1e9)
    stamped = lambda m: (contract.stamp_to_ns(m.header.stamp), tuple(m.position))  # noqa: E731
    truth = graph.collect(JointState, contract.TRUE_JOINT_STATES, stamped, 5000)
    # both readers matched before the drives are enabled: a command whose state the probe
    # never saw would count as a state used twice
    graph.wait(lambda: len(raw) > 20 and len(states) > 20, what="states and commands before the drives are enabled")
    braked = len(raw)  # before this the probe may have matched /joint_states later than the torques
    ok, reason = graph.param_client(contract.PLANT_NODE).set("enabled", True)
    assert ok, reason
    graph.wait(lambda: any(t >= last_ns for t, _ in truth), 60.0, what="the last sample")
    graph.wait(lambda: "trigger_commands" in diag.get(contract.CONTROLLER_NODE, {}), what="the trigger's counts")
    q_final = next(q for t, q in truth if t >= last_ns)
    error_deg = np.asarray(EXP["target_deg"]) - np.degrees(q_final)
    assert np.all(np.abs(error_deg) < 1.0), error_deg
    # Each command since the drives were enabled is the law of one state the controller received,
    # and no state gives two commands.
    reg = regulator(EXP, ROBOT)
    law_of = Counter(tuple(reg.command(np.array(q), np.array(qd))[1].tolist()) for q, qd in states)
    commands = Counter(raw[braked:])
    assert sum(commands.values()) > 0.5 * duration_s / T  # the probe may lag the graph: a floor, not the fresh fraction
    used_twice = {c: n for c, n in commands.items() if n > law_of.get(c, 0)}
    assert not used_twice, f"{len(used_twice)} commands more often than their states"


def test_trigger_timer_is_refused_in_lockstep_with_its_reason(graph):
    argv = [
        executable(contract.CONTROLLER_NODE),
        "--ros-args",
        "--params-file",
        str(config_dir() / EXPERIMENT),
        *("-p", "mode:=lockstep", "-p", "use_sim_time:=true", "-p", "trigger:=timer"),
    ]
    out = subprocess.run(argv, env=graph.env, capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2, out.stderr
    assert "trigger: timer needs mode realtime" in out.stderr
