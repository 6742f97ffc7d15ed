"""The run's settings (rig/engines/launcher.py) are checked and resolved before anything starts."""

import pytest

from rig.base.errors import ConfigError
from rig.base.robots import config_dir
from rig.engines.launcher import RunSettings, resolve_run


def test_settings_are_checked_before_anything_starts(tmp_path):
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
