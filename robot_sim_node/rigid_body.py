"""The arms' rigid-body dynamics as compiled closed forms: M(q), C(q, q̇) q̇ + g(q), q̈.

M(q) q̈ + C(q, q̇) q̇ + g(q) = u                       (docs/model.md §1 and §3)

The one implementation the plant runs (:mod:`robot_sim_node.stick_slip` calls it inside
RK4; :mod:`robot_sim_node.dynamics` wraps it for numpy callers). The readable matrix forms
M, C, g are test oracles (``test/oracles/dynamics.py``), checked against these and against
Pinocchio built from the URDF (``test/robot_sim_node/test_dynamics.py``, ``test/robot_sim_node/test_fast_paths.py``).

Constants
---------
A model is its kind (:data:`rig.base.gravity.MODEL_KINDS`) and a constants vector ``c``
laid out by :class:`BuapConstant` or :class:`SanchezConstant`: the one ordered table of
names that :meth:`robot_sim_node.dynamics.Buap3Dof.kernel_constants` writes by name and the
kernels below read by name.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from rig.base.gravity import BUAP_3DOF, buap_gravity, sanchez_gravity
from rig.base.jit import jit, jit_noalloc


class BuapConstant(IntEnum):
    """Layout of the 3-DOF arm's constants vector (docs/model.md §1; SI units)."""

    I1 = 0  # I1 [kg·m²]
    A2 = 1  # I2x + m2 lc2², the factor of s2² in M11
    I2Z = 2  # I2z
    I3X = 3  # I3x
    I3Z = 4  # I3z
    M3 = 5  # m3 [kg]
    L2 = 6  # l2 [m]
    LC3 = 7  # lc3 [m]
    M22 = 8  # constant part of M22: I2y + m2 lc2² + I3y + m3 (l2² + lc3²)
    M33 = 9  # M33 = I3y + m3 lc3², also the constant part of M23
    BETA = 10  # β = m3 l2 lc3
    H2A = 11  # I2x − I2z + m2 lc2² + m3 l2², the factor of s2 c2 in h2
    H3A = 12  # I3x − I3z + m3 lc3², the factor of s23 c23 in h2 and h3
    GRAVITY_A = 13  # a of g2 = a s2 + b s23 [N·m]
    GRAVITY_B = 14  # b [N·m]


class SanchezConstant(IntEnum):
    """Layout of the 2-DOF robot's constants vector (docs/model.md §3; SI units)."""

    M11 = 0  # I1 + m1 lc1² cos² α + m2 a², the constant part of m11
    B = 1  # B = m2 lc2² sin² β
    K12 = 2  # m2 lc2 a sin β: m12 = k12 c2
    M22 = 3  # m22 = I2 + B
    GRAVITY_C = 4  # c of g2 = c s2 [N·m]


@jit_noalloc
def _angles(q2, q3):
    """s2, c2, s3, c3, s23, c23 and sin(2 q2 + q3) from four libm calls (angle addition)."""
    s2 = math.sin(q2)
    c2 = math.cos(q2)
    s3 = math.sin(q3)
    c3 = math.cos(q3)
    s23 = s2 * c3 + c2 * s3
    c23 = c2 * c3 - s2 * s3
    return s2, c2, s3, c3, s23, c23, s2 * c23 + c2 * s23


@jit_noalloc
def _buap(c, q, qd):
    """The 3-DOF arm at (q, q̇): M's entries m11, m22, m23 (m12 = m13 = 0, m33 = c[M33]) and
    bias = C(q, q̇) q̇ + g(q) [N·m], docs/model.md §1::

        M11 = I1 + A2 s2² + I2z c2² + I3x s23² + I3z c23² + m3 (l2 s2 + lc3 s23)²
        M22 = M22₀ + 2 β c3,   M23 = M33 + β c3
        h2 = H2A s2 c2 + H3A s23 c23 + β sin(2 q2 + q3),   h3 = H3A s23 c23 + β s2 c23
        (C q̇)1 = 2 q̇1 (h2 q̇2 + h3 q̇3)
        (C q̇)2 = −h2 q̇1² − β s3 (2 q̇2 q̇3 + q̇3²)
        (C q̇)3 = −h3 q̇1² + β s3 q̇2²

    q, qd: shape (3,) [rad, rad/s]. Returns (m11, m22, m23, bias1, bias2, bias3).
    """
    s2, c2, s3, c3, s23, c23, s223 = _angles(q[1], q[2])
    d1 = qd[0]
    d2 = qd[1]
    d3 = qd[2]
    b = c[BuapConstant.BETA]
    r = c[BuapConstant.L2] * s2 + c[BuapConstant.LC3] * s23
    m11 = (
        c[BuapConstant.I1]
        + c[BuapConstant.A2] * s2 * s2
        + c[BuapConstant.I2Z] * c2 * c2
        + c[BuapConstant.I3X] * s23 * s23
        + c[BuapConstant.I3Z] * c23 * c23
        + c[BuapConstant.M3] * r * r
    )
    m22 = c[BuapConstant.M22] + 2.0 * b * c3
    m23 = c[BuapConstant.M33] + b * c3
    h2 = c[BuapConstant.H2A] * s2 * c2 + c[BuapConstant.H3A] * s23 * c23 + b * s223
    h3 = c[BuapConstant.H3A] * s23 * c23 + b * s2 * c23
    g2, g3 = buap_gravity(c[BuapConstant.GRAVITY_A], c[BuapConstant.GRAVITY_B], s2, s23)
    bias1 = 2.0 * d1 * (h2 * d2 + h3 * d3)
    bias2 = -h2 * d1 * d1 - b * s3 * (2.0 * d2 * d3 + d3 * d3) + g2
    bias3 = -h3 * d1 * d1 + b * s3 * d2 * d2 + g3
    return m11, m22, m23, bias1, bias2, bias3


@jit_noalloc
def _sanchez(c, q, qd):
    """The 2-DOF robot at (q, q̇): m11, m12 (m22 = c[M22]) and bias = C q̇ + g [N·m], docs/model.md §3::

        m11 = M11₀ + B s2²,   m12 = k12 c2
        (C q̇)1 = 2 B s2 c2 q̇1 q̇2 − k12 s2 q̇2²,   (C q̇)2 = −B s2 c2 q̇1²

    Returns (m11, m12, bias1, bias2).
    """
    s2 = math.sin(q[1])
    c2 = math.cos(q[1])
    d1 = qd[0]
    d2 = qd[1]
    bsc = c[SanchezConstant.B] * s2 * c2
    m11 = c[SanchezConstant.M11] + c[SanchezConstant.B] * s2 * s2
    m12 = c[SanchezConstant.K12] * c2
    bias1 = 2.0 * bsc * d1 * d2 - c[SanchezConstant.K12] * s2 * d2 * d2
    bias2 = -bsc * d1 * d1 + sanchez_gravity(c[SanchezConstant.GRAVITY_C], s2)
    return m11, m12, bias1, bias2


@jit_noalloc
def mass_and_bias(kind, c, q, qd, M, bias):
    """M(q) [kg·m²] into ``M`` (n, n) and C(q, q̇) q̇ + g(q) [N·m] into ``bias`` (n,).

    Parameters
    ----------
    kind : int
        :data:`rig.base.gravity.BUAP_3DOF` or ``SANCHEZ_2DOF``.
    c : ndarray, shape (15,) or (5,)
        Constants (:class:`BuapConstant`, :class:`SanchezConstant`).
    q, qd : ndarray, shape (n,)
        Joint angles [rad] and velocities [rad/s].
    """
    if kind == BUAP_3DOF:
        m11, m22, m23, bias1, bias2, bias3 = _buap(c, q, qd)
        bias[0] = bias1
        bias[1] = bias2
        bias[2] = bias3
        M[0, 0] = m11
        M[0, 1] = 0.0
        M[0, 2] = 0.0
        M[1, 0] = 0.0
        M[2, 0] = 0.0
        M[1, 1] = m22
        M[1, 2] = m23
        M[2, 1] = m23
        M[2, 2] = c[BuapConstant.M33]
    else:
        m11, m12, bias1, bias2 = _sanchez(c, q, qd)
        bias[0] = bias1
        bias[1] = bias2
        M[0, 0] = m11
        M[0, 1] = m12
        M[1, 0] = m12
        M[1, 1] = c[SanchezConstant.M22]


@jit_noalloc
def forward_dynamics(kind, c, q, qd, u, out):
    """q̈ = M(q)⁻¹ (u − C(q, q̇) q̇ − g(q)) [rad/s²] into ``out`` (n,), docs/model.md §1, §3.

    Uses M's structure: block diagonal (joint 1 | joints 2–3) for the 3-DOF arm, a 2×2 solve
    by Cramer's rule for both robots. ``u`` (n,): generalised force other than C q̇ + g [N·m].
    """
    if kind == BUAP_3DOF:
        m11, m22, m23, bias1, bias2, bias3 = _buap(c, q, qd)
        m33 = c[BuapConstant.M33]
        r2 = u[1] - bias2
        r3 = u[2] - bias3
        det = m22 * m33 - m23 * m23
        out[0] = (u[0] - bias1) / m11
        out[1] = (m33 * r2 - m23 * r3) / det
        out[2] = (m22 * r3 - m23 * r2) / det
    else:
        m11, m12, bias1, bias2 = _sanchez(c, q, qd)
        m22 = c[SanchezConstant.M22]
        r1 = u[0] - bias1
        r2 = u[1] - bias2
        det = m11 * m22 - m12 * m12
        out[0] = (m22 * r1 - m12 * r2) / det
        out[1] = (m11 * r2 - m12 * r1) / det


@jit_noalloc
def constrained_dynamics(kind, c, q, qd, u, stuck, out):
    """q̈ [rad/s²] with q̈_i = 0 for the ``stuck`` joints (bool, (n,)), the free ones solving their block of M.

    Every stuck set has a closed form: M is block diagonal (3-DOF: joint 1 | joints 2–3), and
    a single free joint i of a coupled block gives (u − C q̇ − g)_i / m_ii.
    """
    if kind == BUAP_3DOF:
        if not (stuck[1] or stuck[2]):
            forward_dynamics(kind, c, q, qd, u, out)
            if stuck[0]:
                out[0] = 0.0
            return
        m11, m22, _, bias1, bias2, bias3 = _buap(c, q, qd)
        out[0] = 0.0 if stuck[0] else (u[0] - bias1) / m11
        out[1] = 0.0 if stuck[1] else (u[1] - bias2) / m22
        out[2] = 0.0 if stuck[2] else (u[2] - bias3) / c[BuapConstant.M33]
    else:
        if not (stuck[0] or stuck[1]):
            forward_dynamics(kind, c, q, qd, u, out)
            return
        m11, _, bias1, bias2 = _sanchez(c, q, qd)
        out[0] = 0.0 if stuck[0] else (u[0] - bias1) / m11
        out[1] = 0.0 if stuck[1] else (u[1] - bias2) / c[SanchezConstant.M22]


@jit
def solve_free(M, rhs, stuck, out):
    """``out`` = a with a_i = 0 where stuck and M_ff a_f = rhs_f on the free joints (:func:`_solve_free`)."""
    n = rhs.shape[0]
    _solve_free(M, rhs, stuck, out, np.empty((n, n + 1)), np.empty(n, dtype=np.int64))


@jit_noalloc
def _solve_free(M, rhs, stuck, out, A, free):
    """``out`` = a with a_i = 0 where stuck and M_ff a_f = rhs_f on the free joints.

    Gaussian elimination with partial pivoting on the free block (n ≤ 4), in place of a
    LAPACK call so that the rounding is the same everywhere. M (n, n), rhs (n,), stuck (n,)
    bool; scratch ``A`` (n, n + 1) float and ``free`` (n,) int64.
    """
    n = rhs.shape[0]
    k = 0
    for i in range(n):
        out[i] = 0.0
        if not stuck[i]:
            free[k] = i
            k += 1
    if k == 0:
        return
    for r in range(k):
        for j in range(k):
            A[r, j] = M[free[r], free[j]]
        A[r, k] = rhs[free[r]]
    for col in range(k):
        p = col
        best = abs(A[col, col])
        for r in range(col + 1, k):
            if abs(A[r, col]) > best:
                best = abs(A[r, col])
                p = r
        if p != col:
            for j in range(k + 1):
                tmp = A[col, j]
                A[col, j] = A[p, j]
                A[p, j] = tmp
        piv = A[col, col]
        for r in range(col + 1, k):
            f = A[r, col] / piv
            if f != 0.0:
                for j in range(col, k + 1):
                    A[r, j] -= f * A[col, j]
    for col in range(k - 1, -1, -1):
        s = A[col, k]
        for j in range(col + 1, k):
            s -= A[col, j] * out[free[j]]
        out[free[col]] = s / A[col, col]
