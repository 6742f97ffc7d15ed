"""User control laws: loading (module:Class, file.py:Class, entry points) at start-up only, their
parameters as rows of the controller table, and the guard that withholds every torque that is
not n finite numbers (controller_node/user_law.py, controller_node/guarded.py)."""

import numpy as np
import pytest
from faulty_laws import FAULTS

from controller_node import user_law
from controller_node.guarded import Guard, UserRegulator
from controller_node.parameters import TABLE
from controller_node.settings import check, regulator, with_law_defaults
from rig.base.errors import ConfigError
from rig.base.robots import load_robot
from rig.engines.experiment import load_experiment

from helpers import REPO, own_law_registry

FLAKY = "test/controller_node/faulty_laws.py:Flaky"
EXAMPLE = "examples/my_law.py:FilteredPd"


@pytest.fixture(autouse=True)
def _registry():
    with own_law_registry():
        yield


@pytest.fixture
def robot():
    return load_robot("buap_3dof")


def _values(law, robot, **changes):
    values = dict(load_experiment("buap_45_45_90").controller, law=law)
    return {**with_law_defaults(values, robot), **changes}


def test_a_file_law_loads_with_its_parameters_as_controller_rows(robot):
    spec = user_law.load(EXAMPLE, "test")
    assert spec.group == "fpd" and user_law.known(EXAMPLE)
    names = [row.name for row in spec.rows]
    assert names == ["fpd.kp_nm_per_rad", "fpd.kv_nms_per_rad", "fpd.filter_s"]
    assert all(TABLE[name].runtime for name in names) and EXAMPLE in TABLE["law"].choices
    kp = TABLE["fpd.kp_nm_per_rad"]
    assert kp.default_for(robot) == list(spec.cls.parameters[0].default)
    assert "fpd.kp_nm_per_rad: every value must be >= 0.0" in check(
        _values(EXAMPLE, robot, **{"fpd.kp_nm_per_rad": [1.0, -1.0, 1.0]}), robot
    )
    assert check(_values(EXAMPLE, robot), robot) is None


def test_a_module_law_loads_by_its_dotted_name(robot, monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "examples"))
    spec = user_law.load("my_law:FilteredPd", "test")
    assert spec.cls.__name__ == "FilteredPd"
    assert isinstance(regulator(_values("my_law:FilteredPd", robot), robot), UserRegulator)


@pytest.mark.parametrize(
    "name,words",
    [
        ("nosuch_package.mod:Law", "ModuleNotFoundError: No module named 'nosuch_package'"),
        ("examples/nosuch.py:Law", "FileNotFoundError"),
        ("examples/my_law.py:NoSuchClass", "AttributeError"),
        ("examples/my_law.py:np", "is not a class with a torque"),
    ],
)
def test_a_law_that_cannot_be_loaded_is_one_line_naming_it(name, words):
    with pytest.raises(ConfigError) as info:
        user_law.load(name, "where")
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"where: law: cannot load law {name!r}") and words in text, text
    assert not user_law.known(name)


def test_a_law_may_not_take_a_built_in_group():
    class Pd:
        group = "he1"

        def torque(self, q, qd, q_d, k, t):
            return q

    with pytest.raises(ValueError, match="parameter group 'he1'"):
        user_law._spec("x:Pd", Pd)


def test_a_law_not_loaded_at_start_up_is_refused_without_import(robot, tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    monkeypatch.setenv("DD_RIG_MARKER", str(marker))
    reason = check(_values("test/controller_node/marker_law.py:Marker", robot), robot)
    assert reason.startswith("law: unknown law") and "never imports code" in reason
    assert not marker.exists(), "a check imported the law"


def test_an_entry_point_is_loaded_by_its_name(tmp_path, monkeypatch, robot):
    """A distribution on sys.path registering examples/my_law.py's class in dd_rig.laws."""
    dist = tmp_path / "my_rig_laws-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-rig-laws\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{user_law.ENTRY_POINT_GROUP}]\nfiltered_pd = my_law:FilteredPd\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(REPO / "examples"))
    assert "filtered_pd" in user_law.entry_point_names()
    user_law.load_entry_points("test")
    assert user_law.known("filtered_pd") and check(_values("filtered_pd", robot), robot) is None


def test_the_rig_saturates_what_a_law_returns(robot):
    user_law.load("test/controller_node/faulty_laws.py:Huge", "test")
    reg = regulator(_values("test/controller_node/faulty_laws.py:Huge", robot), robot)
    tau, raw = Guard().command(reg, np.zeros(3), np.zeros(3))
    limit = np.array(robot["torque_limit_nm"])
    assert np.array_equal(tau, limit * [1, -1, 1]) and np.array_equal(raw, [1e6, -1e6, 1e6])


def test_a_law_gets_the_sample_index_and_its_time(robot):
    user_law.load("test/controller_node/faulty_laws.py:Clock", "test")
    reg = regulator(_values("test/controller_node/faulty_laws.py:Clock", robot), robot)
    guard = Guard()
    outs = [guard.command(reg, np.zeros(3), np.zeros(3))[1] for _ in range(3)]
    assert [o[0] for o in outs] == [0, 1, 2] and outs[2][1] == 2 * robot["sample_period_s"]


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_misbehaving_law_is_withheld_said_once_and_recovers(robot, fault):
    user_law.load(FLAKY, "test")
    said = []
    guard = Guard(lambda level, text: said.append((level, text)))
    bad = regulator(_values(FLAKY, robot, **{"flaky.fault": fault}), robot)
    good = regulator(_values(FLAKY, robot), robot)
    q = np.radians([10.0, 20.0, 30.0])
    assert guard.command(good, q, np.zeros(3)) is not None
    assert all(guard.command(bad, q, np.zeros(3)) is None for _ in range(50))
    level, message = guard.report()
    assert level == 2 and FAULTS[fault] in message and "withheld" in message, message
    assert guard.values() == {"law_faults": 1, "law_commands_withheld": 50}
    assert guard.command(good, q, np.zeros(3)) is not None and guard.report() is None
    assert [lvl for lvl, _ in said] == ["error", "info"], said  # one line as it fails, one as it recovers
    assert FAULTS[fault] in said[0][1] and FLAKY in said[0][1]


@pytest.mark.parametrize("out", [None, {"a": 1}, ["1", "2", "3"], [True, False, True], np.array(["a", "b", "c"])])
def test_wrong_types_are_withheld(robot, out):
    class Returns:
        def __init__(self, robot, params):
            pass

        def torque(self, q, qd, q_d, k, t):
            return out

    spec = user_law._spec("x:Returns", Returns)
    guard = Guard()
    assert guard.command(UserRegulator(spec, _values("pd", robot), robot), np.zeros(3), np.zeros(3)) is None
    assert "returned" in guard.reason


def test_a_constructor_that_raises_is_a_reason(robot):
    user_law.load("test/controller_node/faulty_laws.py:Broken", "test")
    reason = check(_values("test/controller_node/faulty_laws.py:Broken", robot), robot)
    assert (
        reason
        == "law: law test/controller_node/faulty_laws.py:Broken: constructor raised RuntimeError: no calibration table"
    )
