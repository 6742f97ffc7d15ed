"""A user law in the batch engine (rig/engines/python_loop.py): the tutorial's law holds the arm
within 1 deg of the target, two runs are bitwise equal, a misbehaving law stops the run with
its reason, and a sweep varies the law's own parameters."""

import numpy as np
import pytest

from controller_node import user_law
from rig.base.errors import LawError
from rig.engines.batch import run_experiment
from rig.engines.experiment import load_experiment, prepare
from rig.studies.sweep.expand import expand
from rig.studies.sweep.spec import load_spec

from helpers import own_law_registry

EXAMPLE = "examples/my_law.py:FilteredPd"
FLAKY = "test/controller_node/faulty_laws.py:Flaky"


@pytest.fixture(autouse=True)
def _registry():
    with own_law_registry():
        yield


def test_the_tutorial_law_holds_the_arm_within_1_deg_of_the_target():
    r = run_experiment("buap_45_45_90", law=EXAMPLE, duration_s=5.0)
    target = load_experiment("buap_45_45_90").controller["target_deg"]
    assert np.abs(np.asarray(target) - np.degrees(r.q_final)).max() < 1.0
    assert r.law == EXAMPLE and set(r.gains) == {"kp_nm_per_rad", "kv_nms_per_rad", "filter_s"}
    limit = np.array(load_experiment("buap_45_45_90").robot["torque_limit_nm"])
    assert np.all(np.abs(r.tau_cmd) <= limit) and np.any(np.abs(r.tau_raw) > limit), "saturated by the rig"


def test_two_batch_runs_of_a_python_law_are_bitwise_equal_and_follow_its_parameters():
    a = run_experiment("buap_45_45_90", law=EXAMPLE, duration_s=0.5, influences={"torque_noise_frac": 0.002})
    b = run_experiment("buap_45_45_90", law=EXAMPLE, duration_s=0.5, influences={"torque_noise_frac": 0.002})
    for name in ("q", "qd", "counts", "q_est", "qd_est", "tau_cmd", "tau_raw", "tau_applied", "q_final"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    exp = prepare("buap_45_45_90", law=EXAMPLE).with_controller(**{"fpd.filter_s": 0.05})
    c = run_experiment(exp, duration_s=0.5)
    assert c.gains["filter_s"] == 0.05 and not np.array_equal(a.tau_raw, c.tau_raw)


@pytest.mark.parametrize("fault", [1, 2, 3, 4])
def test_a_misbehaving_law_stops_the_batch_run_with_its_reason(fault):
    exp = prepare("buap_45_45_90", law=FLAKY).with_controller(**{"flaky.fault": fault})
    with pytest.raises(LawError, match=r"law test/controller_node/faulty_laws.py:Flaky: .* at sample 0"):
        run_experiment(exp, duration_s=0.1)


def test_a_sweep_varies_a_user_law_parameters(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"name: t\nexperiments: [buap_45_45_90]\nlaws: [{EXAMPLE}]\nduration_s: 0.1\n"
        "parameters:\n  kp_nm_per_rad[1]: {values: [1000.0, 2000.0]}\n"
    )
    runs = expand(load_spec(spec))
    kp = [run["controller"]["fpd.kp_nm_per_rad"][1] for run in runs]
    default = user_law.REGISTRY[EXAMPLE].cls.parameters[0].default[1]
    assert sorted(kp) == sorted([1000.0, 2000.0, default]), kp  # the two points and the law's default (baseline)
