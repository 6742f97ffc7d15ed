"""A second writer on the command topic that drives the arm is said out loud: `rig run` prints
a line when it appears and names it in the summary, the plant's /diagnostics (recorded in
the realtime bag) lists it, and the bag's analysis counts its commands and the samples that
applied one. Strict mode can be set from the start (`rig run --strict`)."""

import json

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig.base import contract

from helpers import BUAP, kill, popen, rig, rig_command

pytestmark = pytest.mark.timeout(240)
STRAY = "stray_controller"
#: What the stray publishes: plausible torques, the robot's limits [N·m].
STRAY_TORQUE_NM = [float(v) for v in BUAP["torque_limit_nm"]]
STRAY_S = 1.0


def test_a_stray_writer_is_reported_live_in_the_summary_and_in_the_analysis(graph, tmp_path):
    bag = tmp_path / "bag"
    run = popen(
        rig_command("run", "--json", "--duration", "4", "--bag", str(bag), "--domain-id", str(graph.domain_id)),
        graph.env,
    )
    try:
        node = graph.rclpy_node(STRAY)
        efforts = graph.collect(JointState, contract.TRUE_JOINT_STATES, lambda m: np.array(m.effort))
        graph.wait(lambda: run.poll() is not None or len(efforts) > 200, timeout_s=60, what="the run under way")
        assert run.poll() is None, run.communicate()
        pub = node.create_publisher(Float64MultiArray, contract.DEFAULT_COMMAND_TOPIC, contract.rig_qos())
        timer = node.create_timer(BUAP["sample_period_s"], lambda: pub.publish(Float64MultiArray(data=STRAY_TORQUE_NM)))
        seen = len(efforts)
        graph.wait(lambda: len(efforts) >= seen + round(STRAY_S / BUAP["sample_period_s"]), what="the stray's second")
        node.destroy_timer(timer)
        node.destroy_publisher(pub)
        out, err = run.communicate(timeout=120)
    finally:
        kill(run)
    assert run.returncode == 0, err
    assert f"/{STRAY} also writes on {contract.DEFAULT_COMMAND_TOPIC}" in err, err
    summary = json.loads(out)
    assert summary["extra_writers"] == [f"/{STRAY}"], summary
    a = summary["analysis"]["anomalies"]
    assert a["diagnostics"] and f"/{STRAY}" in a["extra_writers"], a
    assert a["foreign_commands"] > 0 and a["samples_applying_foreign"] > 0, a
    # the rig's own analysis of the same bag says the same
    report = rig("analyze", str(bag), timeout_s=60)
    assert report.returncode == 0 and f"extra writers:     /{STRAY}" in report.stdout, report.stdout + report.stderr


def test_strict_mode_from_the_start_runs_the_arm_to_its_target(domain_id, tmp_path):
    out = rig(
        "run", "--json", "--strict", "--duration", "3", "--domain-id", str(domain_id), "--bag", str(tmp_path / "b")
    )
    assert out.returncode == 0, out.stderr[-2000:]
    s = json.loads(out.stdout)
    a = s["analysis"]["anomalies"]
    assert a["commands_dropped"] == 0 and a["watchdog_trips"] == 0 and a["extra_writers"] == [], a
    assert all(abs(e) < 1.0 for e in s["final_error_deg"]), s
