"""Rigid-body dynamics of the two rigs: M(q), C(q, q̇), g(q) in closed form.

M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f(q̇) = τ   (friction lives in :mod:`friction`).

Pure numpy, no ROS. The closed forms are those of ``MODEL.md`` §1 (3-DOF arm, derived
in Christoffel form) and §3 (2-DOF robot of paper 000, re-derived: the printed
eqs. (14)–(16) are wrong). ``test/test_dynamics.py`` checks them against Pinocchio
built from the URDF, and checks M ≻ 0 and Ṁ − 2C skew-symmetric.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class _GravityCoefficients:
    """``gravity_nm`` (true gravity coefficients, ndarray) kept in step with a float tuple."""

    @property
    def gravity_nm(self):
        return np.array(self._g)

    @gravity_nm.setter
    def gravity_nm(self, value):
        g = tuple(float(v) for v in value)
        if len(g) != len(self._implied_shape):
            raise ValueError(f"expected {len(self._implied_shape)} gravity coefficients, got {len(g)}")
        self._g = g
        self._kc = None

    def kernel_constants(self):
        """The constants vector ``c`` of :mod:`rig.base.kernel` (float64, cached)."""
        if self._kc is None:
            self._kc = np.array(self._constants() + self._g, dtype=np.float64)
        return self._kc

    @property
    def kind(self) -> int:
        """The model's id in :mod:`rig.base.kernel`."""
        from rig.base.kernel import MODEL_KINDS
        return MODEL_KINDS[self.model_name]

    def mass_and_bias(self, q, qd):
        """M(q) [kg·m²] and C(q, q̇) q̇ + g(q) [N·m] from the kernel's closed forms.

        Returns
        -------
        M : ndarray, shape (n, n)
        bias : ndarray, shape (n,)
        """
        from rig.base import kernel
        M, bias = np.empty((self.n, self.n)), np.empty(self.n)
        kernel.mass_and_bias(self.kind, self.kernel_constants(), _f64(q), _f64(qd), M, bias)
        return M, bias

    def forward_dynamics(self, q, qd, u):
        """q̈ = M(q)⁻¹ (u − C(q, q̇) q̇ − g(q)), shape (n,) [rad/s²], from the kernel's closed forms.

        Equal to solving with :meth:`mass_matrix`, :meth:`coriolis_matrix` and :meth:`gravity`
        (``test_dynamics.py``). ``u``: generalised force other than C q̇ + g [N·m], shape (n,).
        """
        from rig.base import kernel
        out = np.empty(self.n)
        kernel.forward_dynamics(self.kind, self.kernel_constants(), _f64(q), _f64(qd), _f64(u), out)
        return out

    def constrained_dynamics(self, q, qd, u, stuck):
        """q̈ with q̈_i = 0 for the ``stuck`` joints (bool, shape (n,)), the free ones solving their block of M."""
        from rig.base import kernel
        out = np.empty(self.n)
        kernel.constrained_dynamics(self.kind, self.kernel_constants(), _f64(q), _f64(qd), _f64(u),
                                    np.asarray(stuck, dtype=np.bool_), out)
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
    def from_gravity(cls, gravity_nm, physical: dict) -> "Buap3DofParams":
        """Build the set from ``physical`` (a robot file's section) and g's coefficients.

        (m2·lc2 + m3·l2)·g0 = gravity_nm[0] and m3·lc3·g0 = gravity_nm[1].
        """
        g0 = float(physical["g0_m_per_s2"])
        m2, m3, l2 = float(physical["m2_kg"]), float(physical["m3_kg"]), float(physical["l2_m"])
        lc2 = (float(gravity_nm[0]) / g0 - m3 * l2) / m2
        lc3 = float(gravity_nm[1]) / (g0 * m3)
        return cls(
            l2_m=l2, l3_m=float(physical["l3_m"]), m2_kg=m2, m3_kg=m3, lc2_m=lc2, lc3_m=lc3,
            I1_kgm2=float(physical["I1_kgm2"]),
            I2_kgm2=tuple(float(v) for v in physical["I2_kgm2"]),
            I3_kgm2=tuple(float(v) for v in physical["I3_kgm2"]),
            g0_m_per_s2=g0,
        )


class Buap3Dof(_GravityCoefficients):
    """The BUAP direct-drive arm: base yaw, shoulder and elbow pitch (MODEL.md §1).

    Parameters
    ----------
    params : Buap3DofParams
        Physical parameters (they fix M and C).
    gravity_nm : array_like, shape (2,), optional
        True gravity coefficients [a, b] of g = [0, a s2 + b s23, b s23] N·m. Defaults to
        the ones the physical parameters imply; a different value emulates a gravity
        mismatch between the plant and the controller's nominal model.
    """

    n = 3
    model_name = "buap_3dof"
    _implied_shape = (0, 0)

    def __init__(self, params: Buap3DofParams, gravity_nm=None):
        p = params
        self.params = p
        g0 = p.g0_m_per_s2
        implied = ((p.m2_kg * p.lc2_m + p.m3_kg * p.l2_m) * g0, p.m3_kg * p.lc3_m * g0)
        self.gravity_nm = implied if gravity_nm is None else gravity_nm
        I2x, I2y, I2z = p.I2_kgm2
        I3x, I3y, I3z = p.I3_kgm2
        m2, m3, l2, lc2, lc3 = p.m2_kg, p.m3_kg, p.l2_m, p.lc2_m, p.lc3_m
        # Constant groups of the closed forms.
        self._I1 = p.I1_kgm2
        self._a2 = I2x + m2 * lc2 * lc2  # multiplies s2²
        self._I2z, self._I3x, self._I3z = I2z, I3x, I3z
        self._m3, self._l2, self._lc3 = m3, l2, lc3
        self._m22 = I2y + m2 * lc2 * lc2 + I3y + m3 * (l2 * l2 + lc3 * lc3)
        self._m23 = I3y + m3 * lc3 * lc3
        self._beta = m3 * l2 * lc3
        self._h2a = I2x - I2z + m2 * lc2 * lc2 + m3 * l2 * l2
        self._h3a = I3x - I3z + m3 * lc3 * lc3

    def mass_matrix(self, q):
        """Inertia matrix M(q), shape (3, 3) [kg·m²]; q shape (3,) [rad]."""
        _, q2, q3 = q[0], q[1], q[2]
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        c3 = math.cos(q3)
        r = self._l2 * s2 + self._lc3 * s23
        m11 = (self._I1 + self._a2 * s2 * s2 + self._I2z * c2 * c2 + self._I3x * s23 * s23
               + self._I3z * c23 * c23 + self._m3 * r * r)
        m22 = self._m22 + 2.0 * self._beta * c3
        m23 = self._m23 + self._beta * c3
        return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, self._m23]])

    def coriolis_matrix(self, q, qd):
        """Coriolis/centrifugal matrix C(q, q̇), shape (3, 3) [kg·m²/s], Christoffel form."""
        q2, q3 = q[1], q[2]
        d1, d2, d3 = qd[0], qd[1], qd[2]
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        s3 = math.sin(q3)
        b = self._beta
        h2 = self._h2a * s2 * c2 + self._h3a * s23 * c23 + b * math.sin(2.0 * q2 + q3)
        h3 = self._h3a * s23 * c23 + b * s2 * c23
        return np.array([
            [h2 * d2 + h3 * d3, h2 * d1, h3 * d1],
            [-h2 * d1, -b * s3 * d3, -b * s3 * (d2 + d3)],
            [-h3 * d1, b * s3 * d2, 0.0],
        ])

    def gravity(self, q):
        """Gravity torque g(q) = [0, a s2 + b s23, b s23], shape (3,) [N·m]."""
        a, b = self._g
        gb = b * math.sin(q[1] + q[2])
        return np.array([0.0, a * math.sin(q[1]) + gb, gb])

    def potential_energy(self, q) -> float:
        """V(q) [J] with ∂V/∂q = g(q); zero at home (q = 0)."""
        a, b = self._g
        return a * (1.0 - math.cos(q[1])) + b * (1.0 - math.cos(q[1] + q[2]))

    def _constants(self):
        return (self._I1, self._a2, self._I2z, self._I3x, self._I3z, self._m3, self._l2, self._lc3,
                self._m22, self._m23, self._beta, self._h2a, self._h3a)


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
    def from_physical(cls, physical: dict) -> "Sanchez2DofParams":
        f = {k: float(v) for k, v in physical.items()}
        return cls(
            m1_kg=f["m1_kg"], m2_kg=f["m2_kg"], I1_kgm2=f["I1_kgm2"], I2_kgm2=f["I2_kgm2"],
            l1_m=f["l1_m"], l2_m=f["l2_m"], lc1_m=f["lc1_m"], lc2_m=f["lc2_m"],
            alpha_rad=math.radians(f["alpha_deg"]), beta_rad=math.radians(f["beta_deg"]),
            g0_m_per_s2=f["g0_m_per_s2"],
        )


class Sanchez2Dof(_GravityCoefficients):
    """The 2-DOF robot of paper 000 (MODEL.md §3), with point masses and link inertias.

    With a = l1 cos α − lc2 cos β and B = m2 lc2² sin² β:
    m11 = I1 + m1 lc1² cos² α + m2 a² + B s2², m12 = m2 lc2 a sin β c2,
    m22 = I2 + m2 lc2² sin² β; g = [0, g0 m2 lc2 sin β s2].

    Parameters
    ----------
    params : Sanchez2DofParams
    gravity_nm : array_like, shape (1,), optional
        True gravity coefficient of g2 = c sin q2 [N·m]; defaults to the implied one.
    """

    n = 2
    model_name = "sanchez_2dof"
    _implied_shape = (0,)

    def __init__(self, params: Sanchez2DofParams, gravity_nm=None):
        p = params
        self.params = p
        sb = math.sin(p.beta_rad)
        self._a = p.l1_m * math.cos(p.alpha_rad) - p.lc2_m * math.cos(p.beta_rad)
        self._B = p.m2_kg * p.lc2_m ** 2 * sb * sb
        self._m11 = p.I1_kgm2 + p.m1_kg * (p.lc1_m * math.cos(p.alpha_rad)) ** 2 + p.m2_kg * self._a ** 2
        self._k12 = p.m2_kg * p.lc2_m * self._a * sb
        self._m22 = p.I2_kgm2 + self._B
        implied = (p.g0_m_per_s2 * p.m2_kg * p.lc2_m * sb,)
        self.gravity_nm = implied if gravity_nm is None else gravity_nm

    def mass_matrix(self, q):
        """Inertia matrix M(q), shape (2, 2) [kg·m²]."""
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        m12 = self._k12 * c2
        return np.array([[self._m11 + self._B * s2 * s2, m12], [m12, self._m22]])

    def coriolis_matrix(self, q, qd):
        """C(q, q̇), shape (2, 2): c11 = B s2 c2 q̇2, c12 = B s2 c2 q̇1 − k12 s2 q̇2, c21 = −B s2 c2 q̇1."""
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        bsc = self._B * s2 * c2
        return np.array([
            [bsc * qd[1], bsc * qd[0] - self._k12 * s2 * qd[1]],
            [-bsc * qd[0], 0.0],
        ])

    def gravity(self, q):
        """g(q) = [0, c sin q2], shape (2,) [N·m]."""
        return np.array([0.0, self._g[0] * math.sin(q[1])])

    def potential_energy(self, q) -> float:
        """V(q) [J], zero at home."""
        return self._g[0] * (1.0 - math.cos(q[1]))

    def _constants(self):
        return (self._m11, self._B, self._k12, self._m22)


def build_model(robot: dict, gravity_nm=None):
    """Model object for a robot file (``config/robots/*.yaml``) already loaded as a dict."""
    kind = robot["model"]
    if kind == "buap_3dof":
        params = Buap3DofParams.from_gravity(robot["nominal_gravity_nm"], robot["physical"])
        return Buap3Dof(params, gravity_nm)
    if kind == "sanchez_2dof":
        return Sanchez2Dof(Sanchez2DofParams.from_physical(robot["physical"]), gravity_nm)
    raise ValueError(f"unknown model {kind!r} (known: buap_3dof, sanchez_2dof)")


def kinetic_energy(model, q, qd) -> float:
    """T = ½ q̇ᵀ M(q) q̇ [J]."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ model.mass_matrix(q) @ qd)
