"""Dynamics and plant: closed forms, invariants, Pinocchio cross-check, friction, clamp.

docs/model.md §1 (3-DOF arm) and §3 (2-DOF robot). The matrix forms are the oracles of
``test/oracles/dynamics.py``; the product runs the kernels of ``robot_sim_node/rigid_body.py``.
Every random state comes from a seeded
numpy Generator.
"""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

from rig.base.robots import load_robot
from rig.engines.calibration import stored_calibration, uncalibrated_overrides
from rig.engines.experiment import load_experiment
from robot_sim_node.dynamics import Buap3Dof, Sanchez2Dof, build_model
from robot_sim_node.friction import Friction
from robot_sim_node.plant import Plant
from robot_sim_node.urdf import urdf_from_robot

from helpers import BUAP, EXPERIMENT, REPO, TERNEUS
from oracles import dynamics as oracle
from oracles.dynamics import energy, kinetic_energy

T_S = BUAP["sample_period_s"]
SUBSTEPS = load_experiment(EXPERIMENT).plant["substeps"]  # RK4 steps per sample
#: The paper's g(q) coefficients [N·m], as printed: g2 = a sin q2 + b sin(q2+q3), g3 = b sin(q2+q3).
PAPER_GRAVITY_NM = [float(x) for x in dict.fromkeys(re.findall(r"\d+\.\d+", TERNEUS["gravity_nm"]))]


@pytest.fixture(scope="module")
def buap_robot():
    return load_robot("buap_3dof")


@pytest.fixture(scope="module")
def buap(buap_robot):
    return build_model(buap_robot)


@pytest.fixture(scope="module")
def sanchez_robot():
    return load_robot("sanchez_2dof")


@pytest.fixture(scope="module")
def sanchez(sanchez_robot):
    return build_model(sanchez_robot)


def random_states(n, count, seed, q_span=math.pi, v_span=3.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-q_span, q_span, (count, n)), rng.uniform(-v_span, v_span, (count, n))


def models():
    return [pytest.param("buap_3dof", id="buap_3dof"), pytest.param("sanchez_2dof", id="sanchez_2dof")]


# -- structure: M ≻ 0, Ṁ − 2C skew ---------------------------------------------------------


def test_build_model_kinds(buap, sanchez):
    assert isinstance(buap, Buap3Dof) and buap.n == 3
    assert isinstance(sanchez, Sanchez2Dof) and sanchez.n == 2
    with pytest.raises(ValueError, match="unknown model"):
        build_model({"model": "nope"})


@pytest.mark.parametrize("name", models())
def test_mass_matrix_symmetric_positive_definite(name):
    model = build_model(load_robot(name))
    qs, _ = random_states(model.n, 300, seed=1)
    lo = np.inf
    for q in qs:
        M = oracle.mass_matrix(model, q)
        np.testing.assert_array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        lo = min(lo, eig.min())
        assert eig.min() > 0.0, (q, eig)
    if name == "buap_3dof":
        # docs/model.md §1: eigenvalues 0.093–1.94 kg·m² for the nominal set.
        assert 0.09 < lo < 0.1


@pytest.mark.parametrize("name", models())
def test_mdot_minus_2c_is_skew_symmetric(name):
    """Ṁ(q, q̇) − 2C(q, q̇) is skew (Ṁ by central differences of M along q̇)."""
    model = build_model(load_robot(name))
    qs, vs = random_states(model.n, 300, seed=2)
    eps = 1e-6
    for q, v in zip(qs, vs):
        Mdot = (oracle.mass_matrix(model, q + eps * v) - oracle.mass_matrix(model, q - eps * v)) / (2.0 * eps)
        S = Mdot - 2.0 * oracle.coriolis_matrix(model, q, v)
        assert np.abs(S + S.T).max() < 1e-7 * (1.0 + np.abs(Mdot).max()), (q, v, S)
        # and C itself is not trivially skew-compatible: Ṁ = C + Cᵀ
        np.testing.assert_allclose(
            Mdot, oracle.coriolis_matrix(model, q, v) + oracle.coriolis_matrix(model, q, v).T, atol=1e-7
        )


@pytest.mark.parametrize("name", models())
def test_potential_gradient_is_gravity(name):
    """∂V/∂q = g(q) (the energy tests rely on V), and V(home) = 0."""
    model = build_model(load_robot(name))
    qs, _ = random_states(model.n, 100, seed=3)
    assert oracle.potential_energy(model, np.zeros(model.n)) == 0.0
    eps = 1e-6
    for q in qs:
        V = oracle.potential_energy
        grad = np.array([(V(model, q + eps * e) - V(model, q - eps * e)) / (2 * eps) for e in np.eye(model.n)])
        np.testing.assert_allclose(grad, oracle.gravity(model, q), atol=1e-8)


@pytest.mark.parametrize("name", models())
def test_forward_dynamics_equals_solving_with_m_c_g(name):
    """The integrator's float fast path q̈ = M⁻¹ (u − C q̇ − g) equals the matrix forms."""
    model = build_model(load_robot(name))
    qs, vs = random_states(model.n, 300, seed=8)
    us = np.random.default_rng(9).uniform(-20.0, 20.0, (300, model.n))
    for q, v, u in zip(qs, vs, us):
        bias = oracle.coriolis_matrix(model, q, v) @ v + oracle.gravity(model, q)
        expected = np.linalg.solve(oracle.mass_matrix(model, q), u - bias)
        got = model.forward_dynamics(tuple(q), tuple(v), tuple(u))
        assert len(got) == model.n
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)


# -- gravity: the paper's g(q) ---------------------------------------------------------------


def test_gravity_equals_paper(buap):
    """g(q) = [0, 1.02 sin q2 + 0.20 sin(q2+q3), 0.20 sin(q2+q3)] (paper 003), from the
    physical parameters with lc2, lc3 derived (not the nominal coefficients copied)."""
    a, b = PAPER_GRAVITY_NM
    np.testing.assert_allclose(buap.gravity_nm, [a, b], rtol=0, atol=1e-14)
    qs, _ = random_states(3, 200, seed=4)
    for q in qs:
        paper = [0.0, a * math.sin(q[1]) + b * math.sin(q[1] + q[2]), b * math.sin(q[1] + q[2])]
        np.testing.assert_allclose(oracle.gravity(buap, q), paper, rtol=0, atol=1e-13)
    # the derived lever arms: docs/model.md §1
    assert buap.params.lc2_m == pytest.approx(-0.046378, abs=5e-7)
    assert buap.params.lc3_m == pytest.approx(0.021460, abs=5e-7)


def test_buap_constant_entries_match_model_md(buap):
    """docs/model.md §1: M22 = 1.8273 + 0.02039 c3, M23 = 0.09935 + 0.01019 c3, M33 = 0.09935."""
    M0 = oracle.mass_matrix(buap, np.array([0.3, -1.1, 0.0]))  # c3 = 1
    M90 = oracle.mass_matrix(buap, np.array([0.3, -1.1, math.pi / 2]))  # c3 = 0
    # the printed digits, to half a unit of the last one
    assert M90[1, 1] == pytest.approx(1.8273, abs=5e-5)
    assert (M0[1, 1] - M90[1, 1]) == pytest.approx(0.02039, abs=5e-6)
    assert M90[1, 2] == pytest.approx(0.09935, abs=5e-6)
    assert (M0[1, 2] - M90[1, 2]) == pytest.approx(0.01019, abs=5e-6)
    assert M90[2, 2] == pytest.approx(0.09935, abs=5e-6)
    for q3 in (0.0, 0.7, math.pi / 2, 2.5, -2.0):
        M = oracle.mass_matrix(buap, np.array([0.3, -1.1, q3]))
        c3 = math.cos(q3)
        assert M[1, 1] == pytest.approx(M90[1, 1] + (M0[1, 1] - M90[1, 1]) * c3, abs=1e-14)
        assert M[1, 2] == pytest.approx(M90[1, 2] + (M0[1, 2] - M90[1, 2]) * c3, abs=1e-14)
        assert M[2, 2] == M90[2, 2]
        assert M[0, 1] == M[0, 2] == M[1, 0] == M[2, 0] == 0.0


# -- Pinocchio from the URDF -------------------------------------------------------------------


def pinocchio_terms(robot, states):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(urdf_from_robot(robot))
    model.gravity.linear = np.array([0.0, 0.0, -float(robot["physical"]["g0_m_per_s2"])])
    data = model.createData()
    out = []
    for q, v in zip(*states):
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        cqd = pin.nonLinearEffects(model, data, q, v).copy() - g
        out.append((M, cqd, g))
    return model, out


def assert_matches_pinocchio(robot, seed, count=200):
    states = random_states(3, count, seed=seed)
    model = build_model(robot)
    pmodel, terms = pinocchio_terms(robot, states)
    assert pmodel.nq == pmodel.nv == 3
    for (q, v), (M, cqd, g) in zip(zip(*states), terms):
        np.testing.assert_allclose(oracle.mass_matrix(model, q), M, rtol=0, atol=1e-9)
        np.testing.assert_allclose(oracle.coriolis_matrix(model, q, v) @ v, cqd, rtol=0, atol=1e-9)
        np.testing.assert_allclose(oracle.gravity(model, q), g, rtol=0, atol=1e-9)
        M_kernel, bias_kernel = model.mass_and_bias(q, v)  # and the product's kernel itself
        np.testing.assert_allclose(M_kernel, M, rtol=0, atol=1e-9)
        np.testing.assert_allclose(bias_kernel, cqd + g, rtol=0, atol=1e-9)


def test_dynamics_match_pinocchio_from_urdf(buap_robot):
    """M (CRBA), C q̇ (RNEA non-linear effects − gravity) and g agree at 200 random states."""
    assert_matches_pinocchio(buap_robot, seed=5)


def test_urdf_follows_the_robot_file(buap_robot):
    """A changed robot file changes the URDF and the model alike (nothing is retyped)."""
    robot = copy.deepcopy(buap_robot)
    robot["nominal_gravity_nm"] = [2.5, 0.7]
    ph = robot["physical"]
    ph.update(
        m2_kg=5.0, m3_kg=1.7, l2_m=0.4, l3_m=0.35, I1_kgm2=0.21, I2_kgm2=[0.9, 1.1, 0.05], I3_kgm2=[0.07, 0.08, 0.004]
    )
    assert_matches_pinocchio(robot, seed=6, count=50)
    assert urdf_from_robot(robot) != urdf_from_robot(buap_robot)


def test_urdf_joints_and_limits(buap_robot):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(urdf_from_robot(buap_robot))
    assert list(model.names)[1:] == buap_robot["joint_names"]
    np.testing.assert_array_equal(model.effortLimit, buap_robot["torque_limit_nm"])
    assert np.all(model.velocityLimit > 0)
    np.testing.assert_allclose(model.lowerPositionLimit, np.radians(buap_robot["position_min_deg"]))
    np.testing.assert_allclose(model.upperPositionLimit, np.radians(buap_robot["position_max_deg"]))
    # home: the arm hangs straight down, the tip 1 m below the shoulder
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(3))
    tip = data.oMf[model.getFrameId("tool0")].translation
    ph = buap_robot["physical"]
    np.testing.assert_allclose(tip, [0.0, 0.0, -(ph["l2_m"] + ph["l3_m"])], atol=1e-15)


def test_urdf_rejects_other_models(sanchez_robot):
    with pytest.raises(ValueError, match="buap_3dof"):
        urdf_from_robot(sanchez_robot)


def test_committed_urdf_is_generated_from_config(buap_robot):
    """description/buap_3dof.urdf == urdf_from_robot(load_robot('buap_3dof')).

    Regenerate with ``python -m robot_sim_node.urdf > description/buap_3dof.urdf``.
    """
    committed = (REPO / "description" / "buap_3dof.urdf").read_text()
    assert committed == urdf_from_robot(buap_robot), (
        "description/buap_3dof.urdf is stale: run `python -m robot_sim_node.urdf > description/buap_3dof.urdf`"
    )


# -- the 2-DOF robot of paper 000 --------------------------------------------------------------


def test_sanchez_matches_model_md_numbers(sanchez):
    """m11 = 0.9366 + 0.6422 sin² q2, m12 = 0.0786 cos q2, m22 = 1.4512, g2 = 14.14 sin q2,
    to the printed digits (half a unit of the last digit)."""
    M0 = oracle.mass_matrix(sanchez, np.array([0.0, 0.0]))
    M90 = oracle.mass_matrix(sanchez, np.array([0.0, math.pi / 2]))
    assert M0[0, 0] == pytest.approx(0.9366, abs=5e-5)
    assert M90[0, 0] - M0[0, 0] == pytest.approx(0.6422, abs=5e-5)
    assert M0[0, 1] == pytest.approx(0.0786, abs=5e-5)
    assert M0[1, 1] == pytest.approx(1.4512, abs=5e-5)
    assert sanchez.gravity_nm[0] == pytest.approx(14.14, abs=5e-3)
    # and the functional forms in q2 (q1 does not enter)
    a, b, c = M0[0, 0], M90[0, 0] - M0[0, 0], M0[0, 1]
    qs, _ = random_states(2, 100, seed=7)
    for q in qs:
        M = oracle.mass_matrix(sanchez, q)
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        np.testing.assert_allclose(M, [[a + b * s2 * s2, c * c2], [c * c2, M0[1, 1]]], atol=1e-14)
        np.testing.assert_allclose(oracle.gravity(sanchez, q), [0.0, sanchez.gravity_nm[0] * s2], atol=1e-14)


# -- the plant: energy conservation -------------------------------------------------------------


def test_energy_conserved_without_friction_or_torque(buap_robot, buap):
    """τ = 0, no friction: |E(t) − E(0)| < 1e-9 J over 10 s at 5 × 0.5 ms RK4 (measured
    ~2e-12 J for this 4.3 J motion, with several velocity sign changes)."""
    plant = Plant(
        buap,
        Friction.none(3),
        buap_robot["torque_limit_nm"],
        T_S,
        SUBSTEPS,
        q0_rad=[0.3, 0.8, -0.5],
        qd0_rad_per_s=[1.0, -2.0, 3.0],
    )
    e0 = energy(buap, plant.q, plant.qd)
    assert e0 > 4.0
    drift = 0.0
    zero = np.zeros(3)
    moved = 0.0
    for _ in range(round(10.0 / T_S)):
        plant.step(zero)
        drift = max(drift, abs(energy(buap, plant.q, plant.qd) - e0))
        moved = max(moved, abs(plant.q[1] - 0.8))
    assert plant.t_s == pytest.approx(10.0)
    assert moved > 0.5  # it really swung
    assert drift < 1e-9, drift


def test_energy_is_kinetic_plus_potential(buap):
    q, v = np.array([0.1, 0.9, -0.4]), np.array([0.5, -1.0, 2.0])
    assert energy(buap, q, v) == pytest.approx(kinetic_energy(buap, q, v) + oracle.potential_energy(buap, q), rel=1e-15)
    assert kinetic_energy(buap, q, v) == pytest.approx(0.5 * v @ oracle.mass_matrix(buap, q) @ v, rel=1e-15)


# -- friction never adds energy; stiction ---------------------------------------------------------


def stribeck(robot):
    """The robot file's friction with Fs > Fc (a breakaway peak) and a 0.05 rad/s Stribeck speed."""
    f = robot["friction"]
    fc = np.asarray(f["coulomb_nm"]) * 0.5
    return Friction(
        viscous_nms_per_rad=np.asarray(f["viscous_nms_per_rad"]) * 0.1,
        coulomb_nm=fc,
        static_nm=fc * 2.0 + 0.05,
        stribeck_velocity_rad_per_s=np.full(3, 0.05),
    )


def elbow_only(robot):
    """Coulomb + stiction on the elbow alone, the rest frictionless: the elbow sticks and
    slips while the base and shoulder swing on (the hardest case for the impulses)."""
    return Friction(
        viscous_nms_per_rad=np.zeros(3),
        coulomb_nm=np.array([0.0, 0.0, 0.3]),
        static_nm=np.array([0.0, 0.0, 0.45]),
        stribeck_velocity_rad_per_s=np.full(3, 0.05),
    )


def model_friction(robot) -> Friction:
    """The uncalibrated MODEL friction (docs/model.md §1.8; the calibration file's ``uncalibrated``
    section), Coulomb and static friction on every joint. The robot file's own friction is the
    calibrated one, with Coulomb friction on the base only."""
    return Friction.from_dict(uncalibrated_overrides(stored_calibration(robot["name"]))["friction"])


FRICTIONS = {
    "model": model_friction,
    "robot_file": lambda robot: Friction.from_dict(robot["friction"]),
    "stribeck": stribeck,
    "elbow_only": elbow_only,
}
INITIAL = [
    ([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]),
    ([0.2, 0.6, -0.4], [-1.5, 3.0, -4.0]),
    ([0.0, 1.2, 0.9], [0.5, -2.0, 6.0]),
    ([-1.0, -0.5, 1.5], [0.0, 1.0, -3.0]),
]


@pytest.mark.parametrize("fname", sorted(FRICTIONS))
@pytest.mark.parametrize("q0,v0", INITIAL)
def test_friction_never_adds_energy(buap_robot, buap, fname, q0, v0):
    """τ = 0: E is non-increasing sample to sample (to 1e-9 J), and a stopped arm stays put."""
    friction = FRICTIONS[fname](buap_robot)
    plant = Plant(buap, friction, buap_robot["torque_limit_nm"], T_S, SUBSTEPS, q0_rad=q0, qd0_rad_per_s=v0)
    e_prev = energy(buap, plant.q, plant.qd)
    e0 = e_prev
    rest = None
    for k in range(600):  # 1.5 s
        plant.step(np.zeros(3))
        e = energy(buap, plant.q, plant.qd)
        assert e <= e_prev + 1e-9, (k, e - e_prev)
        e_prev = e
        if rest is None:
            if np.all(plant.qd == 0.0):
                rest, k_rest = plant.q.copy(), k
        else:
            # once every joint has stopped (g is far below Fs here) nothing moves again
            np.testing.assert_array_equal(plant.qd, 0.0)
            np.testing.assert_array_equal(plant.q, rest)
            if k - k_rest >= 40:
                break
    if fname != "elbow_only":  # (there, a base spinning alone at home never touches friction)
        assert e_prev < e0  # friction did dissipate
    if fname == "model":
        assert rest is not None, "the MODEL friction stops a free arm within 1.5 s"


def test_joint_at_rest_holds_below_static_friction(buap_robot, buap):
    """At rest, a holding torque |τ − g| < Fs on every joint moves nothing, exactly."""
    for friction in (model_friction(buap_robot), stribeck(buap_robot)):
        q0 = np.array([0.4, 0.5, -0.3])
        tau = oracle.gravity(buap, q0) + 0.95 * friction.static_nm * np.array([1.0, -1.0, 1.0])
        plant = Plant(buap, friction, buap_robot["torque_limit_nm"], T_S, SUBSTEPS, q0_rad=q0)
        for _ in range(200):
            plant.step(tau)
        np.testing.assert_array_equal(plant.q, q0)
        np.testing.assert_array_equal(plant.qd, 0.0)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_joint_at_rest_breaks_away_above_static_friction(buap_robot, buap, joint):
    """Just above Fs (the rest held below it) the pushed joint moves, in the push's direction."""
    for friction in (model_friction(buap_robot), stribeck(buap_robot)):
        q0 = np.array([0.4, 0.5, -0.3])
        hold = 0.5 * friction.static_nm
        hold[joint] = 1.05 * friction.static_nm[joint]
        sign = np.array([1.0, -1.0, 1.0])
        tau = oracle.gravity(buap, q0) + sign * hold
        plant = Plant(buap, friction, buap_robot["torque_limit_nm"], T_S, SUBSTEPS, q0_rad=q0)
        for _ in range(40):
            plant.step(tau)
        moved = plant.q - q0
        assert moved[joint] * sign[joint] > 0.0, (joint, moved)


def test_stopping_joint_stays_stopped(buap_robot, buap):
    """A sliding base joint with a constant push below Fs stops and then stays stopped."""
    friction = stribeck(buap_robot)
    tau_push = 0.8 * friction.static_nm[0]
    assert tau_push > friction.coulomb_nm[0]  # it would keep sliding under Coulomb alone
    plant = Plant(buap, friction, buap_robot["torque_limit_nm"], T_S, SUBSTEPS, qd0_rad_per_s=[-1.0, 0.0, 0.0])
    tau = np.array([tau_push, 0.0, 0.0])
    stopped_at = None
    for k in range(800):
        plant.step(tau)
        if stopped_at is None:
            if plant.qd[0] == 0.0:
                stopped_at, q_stop = k, plant.q.copy()
        else:
            assert plant.qd[0] == 0.0 and plant.q[0] == q_stop[0], k
            if k - stopped_at >= 80:
                break
    assert stopped_at is not None


# -- actuator saturation -------------------------------------------------------------------------


def test_torque_clamp_at_the_limits(buap_robot, buap):
    limit = np.asarray(buap_robot["torque_limit_nm"])
    plant = Plant(buap, Friction.none(3), limit, T_S, SUBSTEPS, q0_rad=[0.1, 0.2, 0.3])
    inside = Plant(buap, Friction.none(3), limit, T_S, SUBSTEPS)
    inside.step([1.0, -2.0, 3.0])
    np.testing.assert_array_equal(inside.tau_applied, [1.0, -2.0, 3.0])
    plant.step([100.0, -100.0, -100.0])
    np.testing.assert_array_equal(plant.tau_applied, [limit[0], -limit[1], -limit[2]])
    # a huge command and the limit itself give the same motion
    twin = Plant(buap, Friction.none(3), limit, T_S, SUBSTEPS, q0_rad=[0.1, 0.2, 0.3])
    twin.step([limit[0], -limit[1], -limit[2]])
    np.testing.assert_array_equal(plant.q, twin.q)
    np.testing.assert_array_equal(plant.qd, twin.qd)
    assert plant.qd[0] > 0 and plant.qd[1] < 0


# -- friction: the kernel against the oracle ---------------------------------------------------


def test_sliding_friction_kernel_equals_the_oracle(buap_robot):
    from robot_sim_node.friction import FrictionRow, sliding_friction

    from oracles.friction import sliding

    friction = stribeck(buap_robot)
    fr = friction.rows()
    assert fr.shape == (len(FrictionRow), 3)
    np.testing.assert_array_equal(fr[FrictionRow.FS], friction.static_nm)
    np.testing.assert_array_equal(fr[FrictionRow.VS], friction.stribeck_velocity_rad_per_s)
    rng = np.random.default_rng(12)
    for _ in range(300):
        v = rng.normal(scale=0.1, size=3)
        d = np.sign(v)
        expected = sliding(friction, v, d)
        got = [sliding_friction(fr, i, v[i], d[i]) for i in range(3)]
        np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(sliding(friction, np.zeros(3), np.zeros(3)), 0.0)


def test_the_gravity_kernel_and_the_robot_files_agree_on_each_model():
    """rig.base.gravity (a kernel module: it may import only kernel modules) states each model's
    number of gravity coefficients for the kernels; rig.base.robots.MODELS states it for the robot
    files. The two must say the same."""
    from rig.base.gravity import GRAVITY_COEFFICIENTS, MODEL_KINDS
    from rig.base.robots import MODELS

    assert set(MODEL_KINDS) == set(MODELS)
    kernel = {m: GRAVITY_COEFFICIENTS[k] for m, k in MODEL_KINDS.items()}
    assert kernel == {m: f.gravity_terms for m, f in MODELS.items()}
