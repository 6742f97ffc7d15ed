"""The reliability parameters (command and state watchdogs, limits) of an experiment file
are checked by the loader, rig/engines/experiment.py."""

import pytest

from rig.base.errors import ConfigError
from rig.engines.experiment import load_experiment


@pytest.mark.parametrize(
    "node,name,value,ok",
    [
        ("robot_sim_node", "command_timeout_samples", "12", True),
        ("robot_sim_node", "command_timeout_samples", "-3", False),
        ("robot_sim_node", "command_timeout_samples", "8.0", False),
        ("robot_sim_node", "command_limit_factor", "0.5", False),
        ("robot_sim_node", "strict_command_source", "true", True),
        ("robot_sim_node", "strict_command_source", "1", False),
        ("encoder_node", "max_speed_rad_s", "50.0", True),
        ("encoder_node", "max_speed_rad_s", "-1.0", False),
        ("controller_node", "state_timeout_samples", "0", True),
        ("controller_node", "max_speed_rad_s", "fast", False),
    ],
)
def test_reliability_parameters_in_a_config_are_checked(tmp_path, node, name, value, ok):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(f"{node}:\n  ros__parameters:\n    {name}: {value}\n")
    if ok:
        load_experiment(cfg)
    else:
        with pytest.raises(ConfigError) as err:
            load_experiment(cfg)
        assert str(cfg) in str(err.value) and f"{node}.{name}" in str(err.value)
