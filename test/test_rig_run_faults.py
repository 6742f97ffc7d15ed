"""`rig run` under faults: a child killed mid-run, and two runs at once on one machine."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from rig.base import contract

@pytest.fixture(autouse=True)
def _no_stale_shm():
    """The tests here SIGKILL nodes: remove the shared-memory files they leave."""
    from shm import stale_cleanup

    with stale_cleanup():
        yield


pytestmark = pytest.mark.timeout(180)


def rig_env():
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)  # so that only rig's own choice isolates the runs
    return env


def pids_of(name: str, domain_id: int) -> list[int]:
    """Processes of this user running ``name`` with ROS_DOMAIN_ID=domain_id (from /proc)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(Path(a.decode(errors="replace")).name == name for a in cmd[:2]) \
                and f"ROS_DOMAIN_ID={domain_id}".encode() in env:
            found.append(int(d.name))
    return found


def test_killed_controller_ends_rig_run_non_zero_naming_it_and_keeps_the_bag(graph, tmp_path):
    bag = tmp_path / "bag"
    run = subprocess.Popen([sys.executable, "-m", "rig.cli", "run", "--duration", "60", "--bag", str(bag),
                            "--domain-id", str(graph.domain_id), "--log-dir", str(tmp_path / "logs")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=rig_env())
    try:
        graph.rclpy_node()
        efforts = []
        graph.node.create_subscription(JointState, contract.TRUE_JOINT_STATES,
                                       lambda m: efforts.append(np.array(m.effort)), contract.rig_qos())
        graph.wait(lambda: run.poll() is not None or sum(np.any(e != 0) for e in efforts[-400:]) > 200,
                   timeout_s=60, what="the run under way")
        assert run.poll() is None, run.communicate()
        pids = pids_of(contract.CONTROLLER_NODE, graph.domain_id)
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 1, err
    assert "controller_node was killed by signal 9" in err, err
    assert (bag / "metadata.yaml").exists(), err
    assert "bag of the run so far is kept" in err
    from rig.analysis import analyze

    assert analyze(bag)["topics"][contract.TRUE_JOINT_STATES] > 200
    for name in (contract.PLANT_NODE, contract.ESTIMATOR_NODE, "rig"):
        assert pids_of(name, graph.domain_id) == [], f"{name} left running"


def test_two_concurrent_rig_runs_pick_their_own_domains_and_do_not_cross_talk(tmp_path):
    targets = ([45.0, 45.0, 90.0], [-30.0, 20.0, 45.0])
    runs = [subprocess.Popen([sys.executable, "-m", "rig.cli", "run", "--json", "--no-record", "--duration", "5",
                              "--target", *map(str, t), "--log-dir", str(tmp_path / f"logs{i}")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=rig_env())
            for i, t in enumerate(targets)]
    results = []
    try:
        for r in runs:
            out, err = r.communicate(timeout=150)
            assert r.returncode == 0, err
            results.append(json.loads(out))
    finally:
        for r in runs:
            if r.poll() is None:
                r.kill()
                r.wait()
    a, b = results
    assert a["domain_id"] != b["domain_id"] and all(100 <= s["domain_id"] <= 199 for s in results)
    for s, t in zip(results, targets):
        assert s["target_deg"] == t
        assert all(abs(e) < 1.5 for e in s["final_error_deg"]), s
