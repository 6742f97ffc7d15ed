"""`rig run`'s command line: its options become the run's settings, and a bad config is one
line and exit status 2 (rig/cli/run.py)."""

from rig.cli import build_parser
from rig.cli.run import settings_of
from rig.engines.launcher import resolve_run

from helpers import rig


def test_cli_options_become_the_settings():
    args = build_parser().parse_args(
        [
            "run",
            "--mode",
            "lockstep",
            "--target",
            "10",
            "20",
            "30",
            "--no-record",
            "--duration",
            "1.5",
            "--calibration",
            "auto",
            "--domain-id",
            "7",
        ]
    )
    s = settings_of(args)
    assert (s.mode, s.target_deg, s.record, s.duration_s, s.calibration, s.domain_id) == (
        "lockstep",
        (10.0, 20.0, 30.0),
        False,
        1.5,
        "auto",
        7,
    )
    run = resolve_run(s)
    assert run.experiment.controller["target_deg"] == [10.0, 20.0, 30.0] and run.plant_overrides is not None
    assert run.n_samples == round(1.5 / run.experiment.robot["sample_period_s"]) and not run.domain_id_picked


def test_a_bad_config_is_one_line_and_exit_2(tmp_path):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text("robot_sim_node:\n  ros__parameters:\n    command_timeout_samples: -3\n")
    out = rig("run", "--config", str(cfg), "--no-record", timeout_s=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "command_timeout_samples" in out.stderr


def test_a_domain_id_outside_what_ros_allows_is_one_line_and_exit_2_before_anything_starts(tmp_path):
    from rig.base.processes import DOMAIN_ID_RANGE

    from helpers import processes_on_domain

    for bad in (DOMAIN_ID_RANGE[1] + 1, 999, -1):
        for mode in ("realtime", "lockstep"):
            out = rig("run", "--mode", mode, "--domain-id", str(bad), "--bag", str(tmp_path / "b"), timeout_s=60)
            assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
            assert len(out.stderr.strip().splitlines()) == 1 and "--domain-id" in out.stderr, out.stderr
            assert processes_on_domain(bad) == [] and not (tmp_path / "b").exists()
