"""--rt-priority / --no-rt: from the options through RunSettings and GraphPlan into every node's parameters."""

import json

import pytest

from rig.base.errors import ConfigError
from rig.cli import build_parser
from rig.cli.run import rt_priority_of, settings_of
from rig.engines.experiment import load_experiment, resolve
from rig.engines.graph import NODES, GraphPlan, write_overrides
from rig.engines.launcher import RunSettings

from helpers import EXPERIMENT


def _parse(*argv):
    return build_parser().parse_args(list(argv))


def test_the_options_give_the_priority_and_exclude_each_other(capsys):
    assert settings_of(_parse("run")).rt_priority is None  # the nodes' default
    assert settings_of(_parse("run", "--no-rt")).rt_priority == 0
    assert settings_of(_parse("run", "--rt-priority", "30")).rt_priority == 30
    assert rt_priority_of(_parse("bench", "--no-rt")) == 0
    with pytest.raises(SystemExit):
        _parse("run", "--no-rt", "--rt-priority", "30")
    with pytest.raises(ConfigError, match="--rt-priority"):
        RunSettings(rt_priority=120)


def _overrides(tmp_path, rt_priority):
    exp = load_experiment(EXPERIMENT)
    plan = GraphPlan(
        resolve(EXPERIMENT), exp.robot, exp.controller, 10, "realtime", 1, tmp_path, rt_priority=rt_priority
    )
    return json.loads(write_overrides(plan).read_text())


def test_every_node_gets_the_priority_and_none_when_not_asked(tmp_path):
    sections = _overrides(tmp_path, 0)
    assert all(sections[node]["ros__parameters"]["rt_priority"] == 0 for node in NODES)
    sections = _overrides(tmp_path, None)
    assert not any("rt_priority" in sections[node]["ros__parameters"] for node in NODES)
