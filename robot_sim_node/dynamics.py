"""The two rigs' dynamics models: physical parameters → the constants of the closed forms.

M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f(q̇) = τ   (friction lives in :mod:`robot_sim_node.friction`)

A model holds its physical parameters, the true gravity coefficients (by default the robot
file's ``nominal_gravity_nm``, which :func:`rig.base.robots.load_robot` implies from the
physical parameters where the file leaves it out; settable: a gravity mismatch between
plant and controller) and the constants vector of the compiled closed forms
(:mod:`robot_sim_node.rigid_body`, docs/model.md §1 for the 3-DOF arm, §3 for the 2-DOF robot:
the printed eqs. (14)–(16) of paper 000 are wrong, the document re-derives them), written by
name in the layout that module defines. The readable matrix forms M, C, g are test oracles
(``test/oracles/dynamics.py``), checked against Pinocchio built from the URDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.base.gravity import GRAVITY_COEFFICIENTS, MODEL_KINDS
from robot_sim_node import rigid_body
from robot_sim_node.rigid_body import BuapConstant, SanchezConstant


class _Model:
    """What both models share: ``gravity_nm`` (true gravity coefficients), the kernel
    constants vector built from ``_constants()`` and the kernel's dynamics as numpy calls."""

    @property
    def kind(self) -> int:
        """The model's kind in the kernels (:data:`rig.base.gravity.MODEL_KINDS`)."""
        return MODEL_KINDS[self.model_name]

    @property
    def gravity_nm(self):
        """True gravity coefficients [N·m], ndarray of shape (2,) (3-DOF [a, b]) or (1,) (2-DOF [c])."""
        return np.array(self._g)

    @gravity_nm.setter
    def gravity_nm(self, value):
        g = tuple(float(v) for v in value)
        expected = GRAVITY_COEFFICIENTS[self.kind]
        if len(g) != expected:
            raise ValueError(f"expected {expected} gravity coefficients, got {len(g)}")
        self._g = g
        self._kc = None

    def kernel_constants(self):
        """The constants vector ``c`` of :mod:`robot_sim_node.rigid_body` (float64, cached),
        written by name in its layout (:class:`~robot_sim_node.rigid_body.BuapConstant`, …)."""
        if self._kc is None:
            values = self._constants()
            layout = type(next(iter(values)))
            if set(values) != set(layout):
                raise AssertionError(f"constants {sorted(set(layout) - set(values))} not written")
            c = np.empty(len(layout), dtype=np.float64)
            for name, value in values.items():
                c[name] = value
            self._kc = c
        return self._kc

    def mass_and_bias(self, q, qd):
        """M(q) [kg·m²], shape (n, n), and C(q, q̇) q̇ + g(q) [N·m], shape (n,), from the kernel."""
        M, bias = np.empty((self.n, self.n)), np.empty(self.n)
        rigid_body.mass_and_bias(self.kind, self.kernel_constants(), _f64(q), _f64(qd), M, bias)
        return M, bias

    def forward_dynamics(self, q, qd, u):
        """q̈ = M(q)⁻¹ (u − C(q, q̇) q̇ − g(q)), shape (n,) [rad/s²], from the kernel.

        ``u``: generalised force other than C q̇ + g [N·m], shape (n,).
        """
        out = np.empty(self.n)
        rigid_body.forward_dynamics(self.kind, self.kernel_constants(), _f64(q), _f64(qd), _f64(u), out)
        return out

    def constrained_dynamics(self, q, qd, u, stuck):
        """q̈ with q̈_i = 0 for the ``stuck`` joints (bool, shape (n,)), the free ones solving their block of M."""
        out = np.empty(self.n)
        rigid_body.constrained_dynamics(
            self.kind, self.kernel_constants(), _f64(q), _f64(qd), _f64(u), np.asarray(stuck, dtype=np.bool_), out
        )
        return out


def _f64(x):
    return np.ascontiguousarray(x, dtype=np.float64)


@dataclass(frozen=True)
class Buap3DofParams:
    """Physical parameters of the 3-DOF arm (SI units; inertias about the link CoM).

    ``lc2_m`` and ``lc3_m`` are derived from the gravity coefficients by
    :meth:`from_gravity` so that the model's g(q) equals the printed one exactly.
    """

    l2_m: float
    l3_m: float
    m2_kg: float
    m3_kg: float
    lc2_m: float
    lc3_m: float
    I1_kgm2: float
    I2_kgm2: tuple  # (x, y = pitch axis, z = along the link)
    I3_kgm2: tuple
    g0_m_per_s2: float = 9.81

    @classmethod
    def from_gravity(cls, gravity_nm, physical: dict) -> Buap3DofParams:
        """Build the set from ``physical`` (a robot file's section) and g's coefficients.

        (m2·lc2 + m3·l2)·g0 = gravity_nm[0] and m3·lc3·g0 = gravity_nm[1].
        """
        g0 = float(physical["g0_m_per_s2"])
        m2, m3, l2 = float(physical["m2_kg"]), float(physical["m3_kg"]), float(physical["l2_m"])
        lc2 = (float(gravity_nm[0]) / g0 - m3 * l2) / m2
        lc3 = float(gravity_nm[1]) / (g0 * m3)
        return cls(
            l2_m=l2,
            l3_m=float(physical["l3_m"]),
            m2_kg=m2,
            m3_kg=m3,
            lc2_m=lc2,
            lc3_m=lc3,
            I1_kgm2=float(physical["I1_kgm2"]),
            I2_kgm2=tuple(float(v) for v in physical["I2_kgm2"]),
            I3_kgm2=tuple(float(v) for v in physical["I3_kgm2"]),
            g0_m_per_s2=g0,
        )


class Buap3Dof(_Model):
    """The BUAP direct-drive arm: base yaw, shoulder and elbow pitch (docs/model.md §1).

    Parameters
    ----------
    params : Buap3DofParams
        Physical parameters (they fix M and C).
    gravity_nm : array_like, shape (2,)
        True gravity coefficients [a, b] of g = [0, a s2 + b s23, b s23] N·m: the ones
        ``params`` was built from (:meth:`Buap3DofParams.from_gravity`), or others to emulate
        a gravity mismatch between the plant and the controller's nominal model.
    """

    n = 3
    model_name = "buap_3dof"

    def __init__(self, params: Buap3DofParams, gravity_nm):
        p = params
        self.params = p
        self.gravity_nm = gravity_nm
        I2x, I2y, I2z = p.I2_kgm2
        I3x, I3y, I3z = p.I3_kgm2
        m2, m3, l2, lc2, lc3 = p.m2_kg, p.m3_kg, p.l2_m, p.lc2_m, p.lc3_m
        C = BuapConstant
        # The constant groups of the closed forms (docs/model.md §1), by name.
        self._inertial = {
            C.I1: p.I1_kgm2,
            C.A2: I2x + m2 * lc2 * lc2,
            C.I2Z: I2z,
            C.I3X: I3x,
            C.I3Z: I3z,
            C.M3: m3,
            C.L2: l2,
            C.LC3: lc3,
            C.M22: I2y + m2 * lc2 * lc2 + I3y + m3 * (l2 * l2 + lc3 * lc3),
            C.M33: I3y + m3 * lc3 * lc3,
            C.BETA: m3 * l2 * lc3,
            C.H2A: I2x - I2z + m2 * lc2 * lc2 + m3 * l2 * l2,
            C.H3A: I3x - I3z + m3 * lc3 * lc3,
        }

    def _constants(self) -> dict:
        a, b = self._g
        return {**self._inertial, BuapConstant.GRAVITY_A: a, BuapConstant.GRAVITY_B: b}


@dataclass(frozen=True)
class Sanchez2DofParams:
    """Parameters of the 2-DOF robot, eq. (28) of paper 000 (SI units, angles in rad)."""

    m1_kg: float
    m2_kg: float
    I1_kgm2: float
    I2_kgm2: float
    l1_m: float
    l2_m: float
    lc1_m: float
    lc2_m: float
    alpha_rad: float
    beta_rad: float
    g0_m_per_s2: float = 9.81

    @classmethod
    def from_physical(cls, physical: dict) -> Sanchez2DofParams:
        f = {k: float(v) for k, v in physical.items()}
        return cls(
            m1_kg=f["m1_kg"],
            m2_kg=f["m2_kg"],
            I1_kgm2=f["I1_kgm2"],
            I2_kgm2=f["I2_kgm2"],
            l1_m=f["l1_m"],
            l2_m=f["l2_m"],
            lc1_m=f["lc1_m"],
            lc2_m=f["lc2_m"],
            alpha_rad=math.radians(f["alpha_deg"]),
            beta_rad=math.radians(f["beta_deg"]),
            g0_m_per_s2=f["g0_m_per_s2"],
        )


class Sanchez2Dof(_Model):
    """The 2-DOF robot of paper 000 (docs/model.md §3), with point masses and link inertias.

    With a = l1 cos α − lc2 cos β and B = m2 lc2² sin² β:
    m11 = I1 + m1 lc1² cos² α + m2 a² + B s2², m12 = m2 lc2 a sin β c2,
    m22 = I2 + m2 lc2² sin² β; g = [0, c s2] with c = g0 m2 lc2 sin β (the robot file's
    ``nominal_gravity_nm``, :func:`rig.base.robots.load_robot` computes it).

    Parameters
    ----------
    params : Sanchez2DofParams
    gravity_nm : array_like, shape (1,)
        True gravity coefficient c of g2 = c sin q2 [N·m].
    """

    n = 2
    model_name = "sanchez_2dof"

    def __init__(self, params: Sanchez2DofParams, gravity_nm):
        p = params
        self.params = p
        sb = math.sin(p.beta_rad)
        a = p.l1_m * math.cos(p.alpha_rad) - p.lc2_m * math.cos(p.beta_rad)
        B = p.m2_kg * p.lc2_m**2 * sb * sb
        C = SanchezConstant
        # The constant groups of the closed forms (docs/model.md §3), by name.
        self._inertial = {
            C.M11: p.I1_kgm2 + p.m1_kg * (p.lc1_m * math.cos(p.alpha_rad)) ** 2 + p.m2_kg * a**2,
            C.B: B,
            C.K12: p.m2_kg * p.lc2_m * a * sb,
            C.M22: p.I2_kgm2 + B,
        }
        self.gravity_nm = gravity_nm

    def _constants(self) -> dict:
        return {**self._inertial, SanchezConstant.GRAVITY_C: self._g[0]}


def build_model(robot: dict, gravity_nm=None):
    """Model object for a robot file (``config/robots/*.yaml``) already loaded as a dict.

    ``gravity_nm``: the true gravity coefficients [N·m]; None: the robot's ``nominal_gravity_nm``.
    """
    kind = robot["model"]
    if kind not in MODEL_KINDS:
        raise ValueError(f"unknown model {kind!r} (known: {', '.join(MODEL_KINDS)})")
    nominal = robot["nominal_gravity_nm"]
    true_gravity = nominal if gravity_nm is None else gravity_nm
    if kind == "buap_3dof":
        return Buap3Dof(Buap3DofParams.from_gravity(nominal, robot["physical"]), true_gravity)
    return Sanchez2Dof(Sanchez2DofParams.from_physical(robot["physical"]), true_gravity)
