"""Control laws: the HE function f, ψ, saturation of every law, PD at the target, settings.

The product's kernels (controller_node/laws.py, rig/base/saturation.py, rig/base/gravity.py)
against the properties of docs/model.md §2–3 and the numpy oracles of test/oracles/laws.py.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import yaml

from controller_node import laws
from controller_node.gravity import nominal_gravity
from controller_node.laws import GAIN_KEYS, LAWS, Regulator
from controller_node.settings import GAIN_PARAMETERS, check, regulator
from rig.base import saturation
from rig.base.robots import load_robot
from rig.engines.experiment import load_experiment

from helpers import EXPERIMENT, REPO
from oracles import laws as oracle

#: The scalar kernels, elementwise over arrays (each element one kernel call).
he_f = np.vectorize(laws.he_f, otypes=[float])
psi = np.vectorize(laws.psi, otypes=[float])

SQRT2 = math.sqrt(2.0)


@pytest.fixture
def no_fp_warnings():
    """Any floating-point overflow, invalid operation or division by zero is an error
    (underflow of e^{-cosh x} to 0 is expected and harmless)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            yield


# -- f of the HE family --------------------------------------------------------------------


def test_he_f_at_zero_and_slope():
    assert he_f(0.0) == 0.0
    h = 1e-5
    slope = (he_f(h) - he_f(-h)) / (2 * h)
    assert slope == pytest.approx(math.tanh(0.5), abs=1e-9)
    assert slope == pytest.approx(0.46212, abs=5e-6)  # docs/model.md §2


def test_he_f_odd_and_strictly_increasing():
    x = np.linspace(-12.0, 12.0, 24001)
    f = he_f(x)
    np.testing.assert_allclose(he_f(-x), -f, rtol=0, atol=1e-16)
    assert np.all(np.diff(f) > 0.0)
    # beyond, it is non-decreasing up to its limit (no bump above 1)
    xl = np.concatenate([np.linspace(-1e6, -12, 5001), np.linspace(12, 1e6, 5001)])
    assert np.all(np.diff(he_f(xl)) >= 0.0)


def test_he_f_bounds_and_saturation(no_fp_warnings):
    x = np.linspace(-15.0, 15.0, 3001)
    assert np.all(np.abs(he_f(x)) < 1.0)
    assert he_f(25.0) == 1.0 and he_f(-25.0) == -1.0
    big = he_f(np.array([1e6, -1e6, 1e300, -1e300, np.inf, -np.inf]))
    np.testing.assert_array_equal(big, [1, -1, 1, -1, 1, -1])
    # continuity at the overflow guard |x| = 20: the formula is already ±1 there
    assert he_f(19.999999) == pytest.approx(1.0, abs=1e-15)
    assert he_f(np.array([20.000001]))[0] == 1.0


def test_he_f_is_the_derivative_of_its_potential():
    """f = d/dx ln(cosh x + e^{−cosh x}) (central differences of the potential)."""
    x = np.linspace(-8.0, 8.0, 1601)
    h = 1e-5

    def pot(y):
        return np.log(np.cosh(y) + np.exp(-np.cosh(y)))

    np.testing.assert_allclose(he_f(x), (pot(x + h) - pot(x - h)) / (2 * h), rtol=0, atol=1e-8)


def test_he_f_equals_the_printed_formula():
    x = np.linspace(-6.0, 6.0, 241)
    ch = np.cosh(x)
    printed = np.sinh(x) * (1 - np.exp(-ch)) / (ch + np.exp(-ch))
    np.testing.assert_allclose(he_f(x), printed, rtol=1e-14, atol=1e-16)
    assert he_f(np.zeros((2, 3))).shape == (2, 3)


# -- ψ of paper 000 ---------------------------------------------------------------------------


def test_psi_zero_slope_and_odd():
    assert psi(0.0) == 0.0
    h = 1e-6
    assert (psi(h) - psi(-h)) / (2 * h) == pytest.approx(1.0, abs=1e-9)
    x = np.linspace(-30.0, 30.0, 6001)
    np.testing.assert_allclose(psi(-x), -psi(x), rtol=0, atol=1e-16)
    assert np.all(np.diff(psi(np.linspace(-15.0, 15.0, 3001))) > 0.0)


def test_psi_bounds_no_overflow(no_fp_warnings):
    x = np.linspace(-50.0, 50.0, 10001)
    assert np.all(np.abs(psi(x)) <= SQRT2)
    assert psi(25.0) == pytest.approx(SQRT2, abs=1e-15)
    assert psi(-25.0) == pytest.approx(-SQRT2, abs=1e-15)
    big = psi(np.array([1e6, -1e6, 1e300, np.inf, -np.inf]))
    np.testing.assert_allclose(big, [SQRT2, -SQRT2, SQRT2, SQRT2, -SQRT2], rtol=1e-15)


def test_psi_equals_the_printed_formula():
    x = np.linspace(-5.0, 5.0, 201)
    printed = np.tanh(x) * np.sqrt(2 * np.cosh(x) ** 2 - 1) / np.cosh(x)
    np.testing.assert_allclose(psi(x), printed, rtol=1e-14, atol=1e-16)


# -- every law saturates ----------------------------------------------------------------------

ROBOT = load_robot("buap_3dof")
LIMIT = np.asarray(ROBOT["torque_limit_nm"])
GHAT = nominal_gravity(ROBOT)


def ghat(q):
    """The oracle's ĝ(q) of the robot file's nominal coefficients."""
    return oracle.gravity(ROBOT["model"], ROBOT["nominal_gravity_nm"], q)


def gains_for(law, scale):
    """Gains of ``law`` with every entry ``scale`` × the joint's torque limit (units aside)."""
    _, keys = GAIN_KEYS[law]
    return {k: scale * LIMIT if k != "alpha_s_per_deg" else np.full(3, 0.01) for k in keys}


@pytest.mark.parametrize("law", LAWS)
def test_every_law_saturates_at_the_torque_limit(law):
    rng = np.random.default_rng(21)
    reg = Regulator(law, gains_for(law, 3.0), np.radians([45.0, 45.0, 90.0]), LIMIT, GHAT)
    exceeded = False
    for _ in range(200):
        q = rng.uniform(-1e3, 1e3, 3)
        qd = rng.uniform(-1e3, 1e3, 3)
        tau, raw = reg.command(q, qd)
        assert np.all(np.abs(tau) <= LIMIT)
        np.testing.assert_array_equal(tau, np.clip(raw, -LIMIT, LIMIT))
        exceeded |= bool(np.any(np.abs(raw) > LIMIT))
    assert exceeded  # the raw torque really went beyond the limits


@pytest.mark.parametrize("law", LAWS)
def test_every_law_passes_small_torques_unchanged(law):
    rng = np.random.default_rng(22)
    target = np.radians([10.0, 20.0, -15.0])
    reg = Regulator(law, gains_for(law, 0.05), target, LIMIT, GHAT)
    for _ in range(100):
        q = target + np.radians(rng.uniform(-0.5, 0.5, 3))
        qd = np.radians(rng.uniform(-2.0, 2.0, 3))
        tau, raw = reg.command(q, qd)
        assert np.all(np.abs(raw) < LIMIT)
        np.testing.assert_array_equal(tau, raw)
        assert np.any(raw != ghat(q))  # the law did act


@pytest.mark.parametrize("law", LAWS)
def test_config_gains_stay_within_limits(law):
    """The paper's gains (config/buap_45_45_90.yaml) through settings.regulator, any state."""
    values = dict(experiment_values(), law=law)
    assert check(values, ROBOT) is None
    reg = regulator(values, ROBOT)
    rng = np.random.default_rng(23)
    for _ in range(100):
        tau, _ = reg.command(rng.uniform(-3, 3, 3), rng.uniform(-50, 50, 3))
        assert np.all(np.abs(tau) <= LIMIT)


def test_saturate_clips_elementwise():
    x = np.concatenate([LIMIT + 5.0, -LIMIT - 10.0, 0.5 * LIMIT, -LIMIT, LIMIT])
    limit = np.tile(LIMIT, 5)
    out = np.empty_like(x)
    saturation.saturate(x, limit, out)
    np.testing.assert_array_equal(out, oracle.saturate(x, limit))
    np.testing.assert_array_equal(out[:3], LIMIT)
    np.testing.assert_array_equal(out[3:6], -LIMIT)


def test_kernels_equal_the_oracles():
    x = np.concatenate([np.linspace(-30.0, 30.0, 6001), [1e6, -1e6, np.inf, -np.inf]])
    np.testing.assert_allclose(he_f(x), oracle.he_f(x), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(psi(x), oracle.psi(x), rtol=1e-14, atol=1e-16)
    rng = np.random.default_rng(25)
    for _ in range(100):
        q = rng.uniform(-4, 4, 3)
        np.testing.assert_allclose(GHAT.torque_nm(q), ghat(q), rtol=1e-15, atol=1e-15)


# -- at the target, at rest ---------------------------------------------------------------------


@pytest.mark.parametrize("law", LAWS)
def test_at_target_at_rest_only_gravity_compensation(law):
    """PD (and every compensated law) at q = q_d, q̇ = 0 gives exactly ĝ(q); pd_nocomp 0."""
    rng = np.random.default_rng(24)
    for _ in range(50):
        q = rng.uniform(-2.5, 2.5, 3)
        reg = Regulator(law, gains_for(law, 1.0), q, LIMIT, GHAT)
        tau, raw = reg.command(q.copy(), np.zeros(3))
        expected = np.zeros(3) if law == "pd_nocomp" else ghat(q)
        np.testing.assert_array_equal(raw, expected)
        np.testing.assert_array_equal(tau, expected)


def test_pd_value_in_degrees():
    """τ = Kp q̃ − Kv q̇ + ĝ with q̃ in deg, q̇ in deg/s (paper 003 eq. 17)."""
    gains = {"kp_nm_per_deg": np.array([0.3, 0.9, 0.045]), "kv_nms_per_deg": np.array([0.0006, 0.01, 0.001])}
    q, qd = np.radians([10.0, 20.0, 30.0]), np.radians([1.0, -2.0, 3.0])
    g = ghat(q)
    reg = Regulator("pd", gains, np.radians([45.0, 45.0, 90.0]), LIMIT, GHAT)
    _, tau = reg.command(q, qd)
    expected = gains["kp_nm_per_deg"] * [35.0, 25.0, 60.0] - gains["kv_nms_per_deg"] * [1.0, -2.0, 3.0] + g
    np.testing.assert_allclose(tau, expected, rtol=1e-13)
    oracle_tau = oracle.control_torque("pd", gains, np.radians([45.0, 45.0, 90.0]), q, qd, g)
    np.testing.assert_allclose(tau, oracle_tau, rtol=1e-13)


def test_regulator_rejects_unknown_law():
    with pytest.raises(ValueError, match="known"):
        Regulator("pid", {}, np.zeros(3), LIMIT, GHAT)


def test_regulator_takes_gravity_as_data():
    """ĝ is a Gravity (kind and coefficients), not a function object."""
    assert GHAT.coefficients_nm == tuple(ROBOT["nominal_gravity_nm"])
    with pytest.raises(TypeError, match="Gravity"):
        Regulator("pd", gains_for("pd", 1.0), np.zeros(3), LIMIT, ghat)


def test_gain_rows_follow_the_names():
    """K's rows are named (GainRow); every law's gains land in the row its name says."""
    for law in LAWS:
        gains = {k: np.full(3, float(i + 1)) for i, k in enumerate(GAIN_KEYS[law][1])}
        K = Regulator(law, gains, np.zeros(3), LIMIT, GHAT).kernel_args[2]
        for key, value in gains.items():
            np.testing.assert_array_equal(K[laws.GAIN_ROWS[key]], value)
        assert np.count_nonzero(K.any(axis=1)) == len(gains)


# -- settings.check --------------------------------------------------------------------------------


def experiment_values():
    """The controller parameters of config/buap_45_45_90.yaml, flattened to <group>.<name>."""
    params = yaml.safe_load((REPO / "config" / "buap_45_45_90.yaml").read_text())["controller_node"]["ros__parameters"]
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def test_check_accepts_the_experiment():
    values = experiment_values()
    assert set(GAIN_PARAMETERS) <= set(values)
    assert check(values, ROBOT) is None


def test_check_rejects_unknown_law():
    reason = check(dict(experiment_values(), law="pid"), ROBOT)
    assert reason and "pid" in reason
    for law in LAWS:
        assert law in reason


def test_check_rejects_negative_gain():
    for name in GAIN_PARAMETERS:
        values = experiment_values()
        values[name] = [1.0, -0.1, 1.0]
        reason = check(values, ROBOT)
        assert reason and name in reason and ">= 0" in reason


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_check_rejects_target_outside_range(joint):
    for bound, step in (("position_max_deg", 1.0), ("position_min_deg", -1.0)):
        values = experiment_values()
        target = list(values["target_deg"])
        target[joint] = ROBOT[bound][joint] + step
        values["target_deg"] = target
        reason = check(values, ROBOT)
        assert reason and "target_deg" in reason and ROBOT["joint_names"][joint] in reason
        target[joint] = ROBOT[bound][joint]  # the bound itself is inside
        assert check(dict(values, target_deg=target), ROBOT) is None


@pytest.mark.parametrize("name", ["target_deg", "he1.kp_nm", "pd.kv_nms_per_deg"])
def test_check_rejects_wrong_length(name):
    for value in ([1.0, 2.0], [1.0, 2.0, 3.0, 4.0], []):
        reason = check(dict(experiment_values(), **{name: value}), ROBOT)
        assert reason and name in reason and "3" in reason


@pytest.mark.parametrize("name", ["target_deg", "he2.alpha_s_per_deg", "psi.kv_nm"])
@pytest.mark.parametrize(
    "value", [["a", 1.0, 2.0], "abc", 5.0, None, [1.0, float("nan"), 2.0], [1.0, float("inf"), 0.0], [[1.0], 2.0, 3.0]]
)
def test_check_rejects_non_numbers(name, value):
    reason = check(dict(experiment_values(), **{name: value}), ROBOT)
    assert reason and name in reason


def test_check_rejects_missing_gain():
    values = experiment_values()
    del values["he3.kv_nm"]
    reason = check(values, ROBOT)
    assert reason and "he3.kv_nm" in reason


# -- the regulator's scalar fast path -------------------------------------------------------------


@pytest.mark.parametrize("law", LAWS)
def test_regulator_scalar_path_matches_control_torque(law):
    exp = load_experiment(EXPERIMENT)
    values = dict(exp.controller, law=law)
    reg = regulator(values, exp.robot)
    rng = np.random.default_rng(11)
    for scale in (0.01, 1.0, 100.0):
        for _ in range(100):
            q, qd = rng.normal(scale=scale, size=3), rng.normal(scale=10 * scale, size=3)
            ghat = oracle.gravity(exp.robot["model"], reg.gravity.coefficients_nm, q)
            raw = oracle.control_torque(law, reg.gains, reg.target_rad, q, qd, ghat)
            tau_f, raw_f = reg.command(q, qd)
            np.testing.assert_allclose(raw_f, raw, rtol=1e-13, atol=1e-13)
            np.testing.assert_array_equal(tau_f, np.clip(raw_f, -reg.torque_limit_nm, reg.torque_limit_nm))
            np.testing.assert_allclose(tau_f, oracle.saturate(raw, reg.torque_limit_nm), rtol=1e-13, atol=1e-13)
