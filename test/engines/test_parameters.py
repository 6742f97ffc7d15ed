"""One parameter table per node: the reference, the experiment loader and the nodes read it.

The tests check the tables against the experiment files and the loader against the
tables; test/runtime/test_declared_parameters.py checks that each node declares exactly
its table.
"""

import pytest
import yaml
from test_pure_imports import import_blocked

from controller_node.laws import LAWS
from controller_node.parameters import GAIN_PARAMETERS, gain_parameters, gains_of
from rig.base.errors import ConfigError
from rig.base.params import Param
from rig.base.robots import ROBOTS, config_dir, load_robot
from rig.engines.experiment import CONTROLLER, PLANT, TABLES, load_experiment, swept_value_reason
from rig.engines.parameter_reference import REFERENCE, reference

from helpers import REPO

EXPERIMENTS = sorted(config_dir().glob("*.yaml"))
ROWS = [(node, p) for node, table in TABLES.items() for p in table]


def _id(row):
    return f"{row[0]}:{row[1].name}"


def test_the_tables_the_loader_and_the_generator_need_no_ros():
    modules = ["rig.base.params", "rig.engines.experiment", "rig.engines.parameter_reference"]
    report = import_blocked(modules)
    assert report["results"] == dict.fromkeys(modules) and report["leaked"] == []


def test_the_committed_reference_is_the_generated_one():
    assert REFERENCE == REPO / "docs" / "parameters.md"
    assert REFERENCE.read_text() == reference(), "run: python -m rig.engines.parameter_reference"


def test_the_reference_lists_every_row():
    text = REFERENCE.read_text()
    for node, table in TABLES.items():
        section = text.split(f"## {node}\n", 1)[1].split("\n## ", 1)[0]
        assert [line.split("`")[1] for line in section.splitlines() if line.startswith("| `")] == list(table.names)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("node", list(TABLES))
def test_every_default_passes_its_own_row(node, robot_name):
    robot = load_robot(robot_name)
    for p in TABLES[node]:
        assert p.reason(p.default_for(robot), robot) is None, p.name


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.name)
def test_the_gain_lookup_names_the_gains_of_every_experiment_file(path):
    nested = yaml.safe_load(path.read_text())[CONTROLLER]["ros__parameters"]
    groups = {k: v for k, v in nested.items() if isinstance(v, dict)}
    assert sorted(f"{g}.{k}" for g, keys in groups.items() for k in keys) == list(GAIN_PARAMETERS)
    exp = load_experiment(path)
    for law in LAWS:
        for gain, name in gain_parameters(law).items():
            group, key = name.split(".")
            assert key == gain and gains_of(exp.controller, law)[gain] == groups[group][key]
    assert set(gains_of(exp.controller)) == set(gain_parameters(nested["law"]))


def test_the_law_row_offers_every_law_and_every_gain_row_is_per_joint():
    table = TABLES[CONTROLLER]
    assert table["law"].choices == LAWS
    for name in GAIN_PARAMETERS:
        assert table[name].size == "joints" and table[name].runtime and table[name].min == 0.0


def _write(tmp_path, node, name, value):
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": {name: value}}}))
    return path


def _refused(path, key, words):
    with pytest.raises(ConfigError) as info:
        load_experiment(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path}: {key}: ") and words in text, text


@pytest.mark.parametrize("row", [r for r in ROWS if r[1].scope == "experiment"], ids=_id)
def test_an_experiment_file_may_set_every_experiment_row_to_its_default(tmp_path, row):
    node, p = row
    value = p.default_for(load_robot(p.default if p.name == "robot" else "buap_3dof"))
    load_experiment(_write(tmp_path, node, p.name, value))


@pytest.mark.parametrize("row", [r for r in ROWS if r[1].scope == "run"], ids=_id)
def test_an_experiment_file_may_not_set_what_rig_run_sets(tmp_path, row):
    node, p = row
    path = _write(tmp_path, node, p.name, p.default_for(load_robot("buap_3dof")))
    _refused(path, f"{node}.{p.name}", "set by rig run")


@pytest.mark.parametrize("node", list(TABLES))
def test_an_unknown_parameter_names_the_file_and_the_key(tmp_path, node):
    _refused(_write(tmp_path, node, "no_such_parameter", 1.0), f"{node}.no_such_parameter", "unknown parameter")


def _out_of_range(p: Param):
    """Values just outside a scalar row's bounds, of the row's type."""
    step = 1 if p.type == "int" else 1.0
    return [
        v
        for v in (
            (p.min - step) if p.min is not None else None,
            (p.max + step) if p.max is not None and p.max < 2**62 else None,
        )
        if v is not None
    ]


@pytest.mark.parametrize(
    "row",
    [r for r in ROWS if r[1].scope == "experiment" and r[1].type in ("int", "double") and _out_of_range(r[1])],
    ids=_id,
)
def test_an_experiment_value_out_of_range_or_of_another_type_is_refused(tmp_path, row):
    node, p = row
    for value in _out_of_range(p):
        _refused(_write(tmp_path, node, p.name, value), f"{node}.{p.name}", "expected")
    other = float(p.default) if p.type == "int" else int(p.default)
    _refused(_write(tmp_path, node, p.name, other), f"{node}.{p.name}", "an integer" if p.type == "int" else "a double")


@pytest.mark.parametrize("node", list(TABLES))
def test_a_choice_outside_the_rows_choices_is_refused(tmp_path, node):
    _refused(_write(tmp_path, node, "mode", "bogus"), f"{node}.mode", "known: realtime, lockstep")


def test_the_sweep_check_reads_the_rows_range():
    table = TABLES[PLANT]
    assert swept_value_reason(PLANT, "friction_scale", table["friction_scale"].max) is None
    assert "in [" in swept_value_reason(PLANT, "friction_scale", table["friction_scale"].max * 2)
    assert ">= 0.0" in swept_value_reason(CONTROLLER, "he1.kv_nm", -1.0)
    with pytest.raises(KeyError):
        swept_value_reason(CONTROLLER, "substeps", 1)
