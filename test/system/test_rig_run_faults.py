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
from rig.base.robots import config_dir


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


# -- the run's settings, resolved before anything starts -----------------------------------------

def test_settings_are_checked_before_anything_starts(tmp_path):
    from rig.base.errors import ConfigError
    from rig.engines.launcher import RunSettings, resolve_run

    with pytest.raises(ConfigError, match="--duration"):
        RunSettings(duration_s=float("nan"))
    with pytest.raises(ConfigError, match="--mode"):
        RunSettings(mode="fast")
    full = tmp_path / "bag"
    full.mkdir()
    (full / "x").write_text("")
    with pytest.raises(ConfigError, match="not empty"):
        resolve_run(RunSettings(mode="batch", bag=full))
    other = tmp_path / "other.yaml"  # a calibration of the 3-DOF robot given to the 2-DOF one
    other.write_text((config_dir() / "calibration" / "buap_3dof.yaml").read_text())
    with pytest.raises(ConfigError, match="not a calibration of sanchez_2dof"):
        resolve_run(RunSettings(config="sanchez_2dof", mode="batch", record=False, calibration=str(other)))


def test_cli_options_become_the_settings():
    from rig.cli import build_parser
    from rig.cli.run import settings_of
    from rig.engines.launcher import resolve_run

    args = build_parser().parse_args(["run", "--mode", "lockstep", "--target", "10", "20", "30", "--no-record",
                                      "--duration", "1.5", "--calibration", "auto", "--domain-id", "7"])
    s = settings_of(args)
    assert (s.mode, s.target_deg, s.record, s.duration_s, s.calibration, s.domain_id) == (
        "lockstep", (10.0, 20.0, 30.0), False, 1.5, "auto", 7)
    run = resolve_run(s)
    assert run.experiment.controller["target_deg"] == [10.0, 20.0, 30.0] and run.plant_overrides is not None
    assert run.n_samples == round(1.5 / run.experiment.robot["sample_period_s"]) and not run.domain_id_picked


def test_calibrated_lockstep_run_removes_its_robot_file(domain_id, tmp_path):
    """The calibrated copy of the robot file lives only as long as the run (ROS processes: under the flock)."""
    import tempfile

    before = set(Path(tempfile.gettempdir()).glob("rig_calibration_*"))
    out = subprocess.run([sys.executable, "-m", "rig.cli", "run", "--json", "--duration", "0.25", "--no-record",
                          "--mode", "lockstep", "--calibration", "auto", "--domain-id", str(domain_id),
                          "--log-dir", str(tmp_path / "logs")], capture_output=True, text=True, timeout=100, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    overrides = json.loads((tmp_path / "logs" / "overrides.yaml").read_text())
    robot_file = Path(overrides[contract.PLANT_NODE]["ros__parameters"]["robot"])
    assert robot_file.name == "buap_3dof_override.yaml" and not robot_file.exists()
    assert set(Path(tempfile.gettempdir()).glob("rig_calibration_*")) <= before
