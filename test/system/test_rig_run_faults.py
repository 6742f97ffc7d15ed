"""`rig run` under faults: a child killed mid-run, and two runs at once on one machine."""

import json
import os
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from rig.analysis import analyze
from rig.base import contract
from rig.base.processes import AUTO_DOMAIN_RANGE

from helpers import kill, popen, processes_on_domain, rig, rig_command

pytestmark = pytest.mark.timeout(180)


def rig_env():
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)  # so that only rig's own choice isolates the runs
    return env


def test_killed_controller_ends_rig_run_non_zero_naming_it_and_keeps_the_bag(graph, tmp_path):
    bag = tmp_path / "bag"
    run = popen(
        rig_command(
            "run",
            "--duration",
            "60",
            "--bag",
            str(bag),
            "--domain-id",
            str(graph.domain_id),
            "--log-dir",
            str(tmp_path / "logs"),
        ),
        rig_env(),
    )
    try:
        graph.rclpy_node()
        efforts = graph.collect(JointState, contract.TRUE_JOINT_STATES, lambda m: np.array(m.effort))
        graph.wait(
            lambda: run.poll() is not None or sum(np.any(e != 0) for e in efforts[-400:]) > 200,
            timeout_s=60,
            what="the run under way",
        )
        assert run.poll() is None, run.communicate()
        pids = processes_on_domain(graph.domain_id, contract.CONTROLLER_NODE)
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
        _, err = run.communicate(timeout=60)
    finally:
        kill(run)
    assert run.returncode == 1, err
    assert "controller_node was killed by signal 9" in err, err
    assert (bag / "metadata.yaml").exists(), err
    assert "bag of the run so far is kept" in err
    assert analyze(bag)["topics"][contract.TRUE_JOINT_STATES] > 200
    for name in (contract.PLANT_NODE, contract.ESTIMATOR_NODE, "rig"):
        assert processes_on_domain(graph.domain_id, name) == [], f"{name} left running"
    # the survivors' shutdown after their peer's death: no traceback, no FATAL in their logs
    for name in (contract.PLANT_NODE, contract.ESTIMATOR_NODE):
        log = (tmp_path / "logs" / f"{name}.log").read_text()
        assert "Traceback" not in log and "FATAL" not in log and "context is invalid" not in log, log[-2000:]


def test_killed_recorder_ends_rig_run_saying_the_bag_is_kept_and_how_to_rebuild_it(graph, tmp_path):
    bag = tmp_path / "bag"
    run = popen(
        rig_command("run", "--duration", "60", "--bag", str(bag), "--domain-id", str(graph.domain_id)), rig_env()
    )
    try:
        graph.rclpy_node()
        efforts = graph.collect(JointState, contract.TRUE_JOINT_STATES, lambda m: np.array(m.effort))
        graph.wait(lambda: run.poll() is not None or len(efforts) > 400, timeout_s=60, what="the run under way")
        assert run.poll() is None, run.communicate()
        pids = [
            p
            for p in processes_on_domain(graph.domain_id)
            if "rig.bags.recorder" in Path(f"/proc/{p}/cmdline").read_text()
        ]
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
        _, err = run.communicate(timeout=60)
    finally:
        kill(run)
    assert run.returncode == 1, err
    assert "recorder was killed by signal 9" in err, err
    assert f"rig recover {bag}" in err and str(bag) in err, err
    assert not (bag / "metadata.yaml").exists()
    subprocess.run(rig_command("recover", str(bag)), check=True, capture_output=True, timeout=60)
    assert analyze(bag)["topics"][contract.TRUE_JOINT_STATES] > 200
    for name in (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE, "rig"):
        assert processes_on_domain(graph.domain_id, name) == [], f"{name} left running"


def test_two_concurrent_rig_runs_pick_their_own_domains_and_do_not_cross_talk(tmp_path):
    targets = ([45.0, 45.0, 90.0], [-30.0, 20.0, 45.0])
    runs = [
        popen(
            rig_command(
                "run",
                "--json",
                "--no-record",
                "--duration",
                "5",
                "--target",
                *map(str, t),
                "--log-dir",
                str(tmp_path / f"logs{i}"),
            ),
            rig_env(),
        )
        for i, t in enumerate(targets)
    ]
    results = []
    try:
        for r in runs:
            out, err = r.communicate(timeout=150)
            assert r.returncode == 0, err
            results.append(json.loads(out))
    finally:
        for r in runs:
            kill(r)
    a, b = results
    lo, hi = AUTO_DOMAIN_RANGE
    assert a["domain_id"] != b["domain_id"] and all(lo <= s["domain_id"] <= hi for s in results)
    for s, t in zip(results, targets):
        assert s["target_deg"] == t
        assert all(abs(e) < 1.5 for e in s["final_error_deg"]), s


def test_calibrated_lockstep_run_removes_its_robot_file(domain_id, tmp_path):
    """The calibrated copy of the robot file lives only as long as the run (ROS processes: under the flock)."""
    before = set(Path(tempfile.gettempdir()).glob("rig_calibration_*"))
    out = rig(
        "run",
        "--json",
        "--duration",
        "0.25",
        "--no-record",
        "--mode",
        "lockstep",
        "--calibration",
        "auto",
        "--domain-id",
        str(domain_id),
        "--log-dir",
        str(tmp_path / "logs"),
    )
    assert out.returncode == 0, out.stderr[-2000:]
    overrides = json.loads((tmp_path / "logs" / "overrides.yaml").read_text())
    robot_file = Path(overrides[contract.PLANT_NODE]["ros__parameters"]["robot"])
    assert robot_file.name == "buap_3dof_override.yaml" and not robot_file.exists()
    assert set(Path(tempfile.gettempdir()).glob("rig_calibration_*")) <= before
