"""The compiled core of the rig: dynamics, friction with stick–slip, RK4, encoder, estimator
and regulators as scalar loops over float64 arrays — the one implementation that the
nodes and the batch engine both run.

Every function here is plain Python over numpy arrays, written in the subset that numba
compiles. With numba installed (the default, ``requirements.txt``) each one is compiled
on first use (``numba.njit(cache=True)``: the machine code is cached in ``__pycache__``,
``make`` warms it); without numba, or with ``DD_RIG_NO_JIT=1`` in the environment, the same
source runs interpreted — slowly, but to the same numbers (``test/test_kernel.py`` runs
both and compares them bit for bit). No ``fastmath``: every operation is IEEE-754 double
in the order written, the elementary functions (sin, cos, exp, cosh, …) are libm's, so a
plant node, a controller node and a batch run produce the same floating-point numbers.
Functions that allocate nothing are compiled with numba's reference counting (NRT) off
(``_jit_noalloc``); only the entry points that allocate scratch (``plant_step``,
``solve_free``, ``run_loop``) keep it.

The equations are those of :mod:`robot_sim_node.dynamics` (closed forms, MODEL.md §1 and
§3; the readable matrix forms there are checked against Pinocchio and against these),
:mod:`robot_sim_node.friction`, :mod:`robot_sim_node.plant` (the stick–slip scheme),
:mod:`robot_sim_node.encoder`, :mod:`encoder_node.estimator` and
:mod:`controller_node.laws`; each wrapper class there documents its own equation.

Conventions
-----------
Models are an integer ``kind`` (:data:`BUAP_3DOF`, :data:`SANCHEZ_2DOF`) and a constants
vector ``c`` (:func:`robot_sim_node.dynamics.Buap3Dof.kernel_constants`). Friction is an
array ``fr`` of shape (4, n): rows Fv [N·m·s/rad], Fc [N·m], Fs [N·m], vs [rad/s]. Laws are
an integer (:data:`LAW_IDS`) with a gain array ``K`` of shape (3, n) (rows as
:data:`controller_node.laws.GAIN_KEYS` lists them; unused rows zero).
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # pragma: no branch
    if os.environ.get("DD_RIG_NO_JIT", "") not in ("", "0"):
        raise ImportError("DD_RIG_NO_JIT is set")
    import numba

    def _jit(fn):
        return numba.njit(cache=True, nogil=True)(fn)

    def _jit_noalloc(fn):
        # No NRT in functions that allocate nothing: numba then emits no reference-count
        # operations (atomic inc/dec of every array argument around every call), which cost
        # more than the arithmetic in these small, deeply nested functions.
        return numba.njit(cache=True, nogil=True, _nrt=False)(fn)

    JIT = True
except ImportError:  # the same source, interpreted
    def _jit(fn):
        return fn

    _jit_noalloc = _jit

    JIT = False

BUAP_3DOF = 0
SANCHEZ_2DOF = 1
MODEL_KINDS = {"buap_3dof": BUAP_3DOF, "sanchez_2dof": SANCHEZ_2DOF}

#: law name → (law id, λ [1/deg]); ids: 0 pd, 1 pd_nocomp, 2 he (λ), 3 psi.
LAW_IDS = {"pd": (0, 0.0), "pd_nocomp": (1, 0.0), "he1": (2, 1.0), "he2": (2, 2.0), "he3": (2, 3.0),
           "psi": (3, 0.0)}

#: Splits of one substep at velocity zero-crossings before the remainder is taken whole.
MAX_SPLITS = 8
#: Extra RK4 steps that locate a velocity zero crossing, and the residual |q̇_j| they aim at
#: (relative to |q̇_j| at the start of the step).
CROSSING_ITERATIONS = 4
CROSSING_TOLERANCE = 1e-10
#: Beyond this |x|, f(x) = ±1 and ψ(x) = ±√2 to double precision.
F_SAT = 20.0
DEG_PER_RAD = 180.0 / math.pi
TWO_PI = 2.0 * math.pi

_INT32_SPAN = 1 << 32
_INT32_HALF = 1 << 31

# Scratch rows of plant_step's work array (shape (_ROWS, n)).
_A1, _A2, _A3, _A4, _V2, _V3, _V4, _QT, _Q1, _QD1, _U, _DIR, _RHS, _BASE, _ACC, _QS, _QDS, _M0 = range(18)
_ROWS = 18 + 4  # + rows for the n×n mass matrix (n ≤ 4) … see _M0


# -- dynamics ------------------------------------------------------------------------------

@_jit_noalloc
def _angles(q2, q3):
    """sin and cos of q2, q3, q2 + q3 and sin(2 q2 + q3) from four libm calls (angle addition)."""
    s2 = math.sin(q2)
    c2 = math.cos(q2)
    s3 = math.sin(q3)
    c3 = math.cos(q3)
    s23 = s2 * c3 + c2 * s3
    c23 = c2 * c3 - s2 * s3
    return s2, c2, s3, c3, s23, c23, s2 * c23 + c2 * s23


@_jit_noalloc
def _buap_terms(c, q2, q3):
    """The 3-DOF arm's configuration terms (MODEL.md §1) shared by the dynamics below:
    s2, s3, the inertias m11, m22, m23 (m33 = c[9]), the Coriolis factors h2, h3, β, the
    gravity torques a·s2 and b·s23."""
    s2, c2, s3, c3, s23, c23, s223 = _angles(q2, q3)
    b = c[10]
    r = c[6] * s2 + c[7] * s23
    m11 = c[0] + c[1] * s2 * s2 + c[2] * c2 * c2 + c[3] * s23 * s23 + c[4] * c23 * c23 + c[5] * r * r
    m22 = c[8] + 2.0 * b * c3
    m23 = c[9] + b * c3
    h2 = c[11] * s2 * c2 + c[12] * s23 * c23 + b * s223
    h3 = c[12] * s23 * c23 + b * s2 * c23
    return s3, m11, m22, m23, h2, h3, b, c[13] * s2, c[14] * s23


@_jit_noalloc
def _sanchez_terms(c, q2):
    """The 2-DOF robot's terms (MODEL.md §3): s2, B s2 c2, m11, m12 (m22 = c[3])."""
    s2 = math.sin(q2)
    c2 = math.cos(q2)
    return s2, c[1] * s2 * c2, c[0] + c[1] * s2 * s2, c[2] * c2


@_jit_noalloc
def mass_and_bias(kind, c, q, qd, M, bias):
    """M(q) [kg·m²] into ``M`` (n, n) and C(q, q̇) q̇ + g(q) [N·m] into ``bias`` (n,).

    3-DOF (MODEL.md §1): (C q̇)1 = 2 q̇1 (h2 q̇2 + h3 q̇3), (C q̇)2 = −h2 q̇1² − β s3 (2 q̇2 q̇3 + q̇3²),
    (C q̇)3 = −h3 q̇1² + β s3 q̇2²; 2-DOF (§3): (C q̇)1 = 2 B s2 c2 q̇1 q̇2 − k12 s2 q̇2²,
    (C q̇)2 = −B s2 c2 q̇1².
    """
    if kind == BUAP_3DOF:
        d1 = qd[0]
        d2 = qd[1]
        d3 = qd[2]
        s3, m11, m22, m23, h2, h3, b, g2, g3 = _buap_terms(c, q[1], q[2])
        M[0, 0] = m11
        M[0, 1] = 0.0
        M[0, 2] = 0.0
        M[1, 0] = 0.0
        M[2, 0] = 0.0
        M[1, 1] = m22
        M[1, 2] = m23
        M[2, 1] = m23
        M[2, 2] = c[9]
        bias[0] = 2.0 * d1 * (h2 * d2 + h3 * d3)
        bias[1] = -h2 * d1 * d1 - b * s3 * (2.0 * d2 * d3 + d3 * d3) + g2 + g3
        bias[2] = -h3 * d1 * d1 + b * s3 * d2 * d2 + g3
    else:
        d1 = qd[0]
        d2 = qd[1]
        s2, bsc, m11, m12 = _sanchez_terms(c, q[1])
        M[0, 0] = m11
        M[0, 1] = m12
        M[1, 0] = m12
        M[1, 1] = c[3]
        bias[0] = 2.0 * bsc * d1 * d2 - c[2] * s2 * d2 * d2
        bias[1] = -bsc * d1 * d1 + c[4] * s2


@_jit_noalloc
def forward_dynamics(kind, c, q, qd, u, out):
    """q̈ = M(q)⁻¹ (u − C(q, q̇) q̇ − g(q)) [rad/s²] into ``out`` (n,).

    Uses M's structure: block diagonal (joint 1 | joints 2–3) for the 3-DOF arm, a 2×2
    solve by Cramer's rule for both robots. ``u``: generalised force other than C q̇ + g [N·m].
    """
    if kind == BUAP_3DOF:
        d1 = qd[0]
        d2 = qd[1]
        d3 = qd[2]
        s3, m11, m22, m23, h2, h3, b, g2, g3 = _buap_terms(c, q[1], q[2])
        m33 = c[9]
        r1 = u[0] - 2.0 * d1 * (h2 * d2 + h3 * d3)
        r2 = u[1] + h2 * d1 * d1 + b * s3 * (2.0 * d2 * d3 + d3 * d3) - g2 - g3
        r3 = u[2] + h3 * d1 * d1 - b * s3 * d2 * d2 - g3
        det = m22 * m33 - m23 * m23
        out[0] = r1 / m11
        out[1] = (m33 * r2 - m23 * r3) / det
        out[2] = (m22 * r3 - m23 * r2) / det
    else:
        d1 = qd[0]
        d2 = qd[1]
        s2, bsc, m11, m12 = _sanchez_terms(c, q[1])
        m22 = c[3]
        r1 = u[0] - (2.0 * bsc * d1 * d2 - c[2] * s2 * d2 * d2)
        r2 = u[1] + bsc * d1 * d1 - c[4] * s2
        det = m11 * m22 - m12 * m12
        out[0] = (m22 * r1 - m12 * r2) / det
        out[1] = (m11 * r2 - m12 * r1) / det


@_jit_noalloc
def constrained_dynamics(kind, c, q, qd, u, stuck, out):
    """q̈ with q̈_i = 0 for the ``stuck`` joints, the free ones solving their block of M.

    Every stuck set has a closed form: M is block diagonal (3-DOF: joint 1 | joints 2–3),
    and a single free joint i of a coupled block gives r_i / m_ii.
    """
    if kind == BUAP_3DOF:
        if not (stuck[1] or stuck[2]):
            forward_dynamics(kind, c, q, qd, u, out)
            if stuck[0]:
                out[0] = 0.0
            return
        d1 = qd[0]
        d2 = qd[1]
        d3 = qd[2]
        s3, m11, m22, m23, h2, h3, b, g2, g3 = _buap_terms(c, q[1], q[2])
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        if not stuck[0]:
            out[0] = (u[0] - 2.0 * d1 * (h2 * d2 + h3 * d3)) / m11
        if not stuck[1]:
            out[1] = (u[1] + h2 * d1 * d1 + b * s3 * (2.0 * d2 * d3 + d3 * d3) - g2 - g3) / m22
        if not stuck[2]:
            out[2] = (u[2] + h3 * d1 * d1 - b * s3 * d2 * d2 - g3) / c[9]
    else:
        if not (stuck[0] or stuck[1]):
            forward_dynamics(kind, c, q, qd, u, out)
            return
        d1 = qd[0]
        d2 = qd[1]
        s2, bsc, m11, m12 = _sanchez_terms(c, q[1])
        out[0] = 0.0
        out[1] = 0.0
        if not stuck[0]:
            out[0] = (u[0] - (2.0 * bsc * d1 * d2 - c[2] * s2 * d2 * d2)) / m11
        if not stuck[1]:
            out[1] = (u[1] + bsc * d1 * d1 - c[4] * s2) / c[3]


@_jit
def solve_free(M, rhs, stuck, out):
    """``out`` = a with a_i = 0 where stuck and M_ff a_f = rhs_f on the free joints (see _solve_free)."""
    n = rhs.shape[0]
    _solve_free(M, rhs, stuck, out, np.empty((n, n + 1)), np.empty(n, dtype=np.int64))


@_jit_noalloc
def _solve_free(M, rhs, stuck, out, A, free):
    """``out`` = a with a_i = 0 where stuck and M_ff a_f = rhs_f on the free joints.

    Gaussian elimination with partial pivoting on the free block (n ≤ 4), in place of a
    LAPACK call so that the rounding is the same everywhere. M (n, n), rhs (n,), stuck (n,) bool;
    scratch ``A`` (n, n + 1) float and ``free`` (n,) int64.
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


# -- friction and the stick–slip integrator -----------------------------------------------

#: exp(−x) is exactly 0.0 in double precision for x ≥ this (below the smallest subnormal).
EXP_UNDERFLOW = 746.0


@_jit_noalloc
def _sliding_friction(fr, i, v, d):
    """Fv v + d (Fc + (Fs − Fc) exp(−(v/vs)²)) of joint i moving in direction d ≠ 0 [N·m].

    The Stribeck term is skipped where it is exactly 0.0 anyway (Fs = Fc, or (v/vs)² past
    :data:`EXP_UNDERFLOW`): the same bits, without libm's slow underflow path.
    """
    w = v / fr[3, i]
    ww = w * w
    stribeck = 0.0
    if fr[2, i] != fr[1, i] and ww < EXP_UNDERFLOW:
        stribeck = (fr[2, i] - fr[1, i]) * math.exp(-ww)
    return fr[0, i] * v + d * (fr[1, i] + stribeck)


@_jit_noalloc
def _mode(kind, c, fr, q, qd, tau, stuck, direction, work, A, free):
    """Stuck set and frozen directions of motion at the start of a (sub)step.

    A joint with q̇_i = 0 is stuck while the torque friction must supply to hold it,
    τ_hold = (τ − C q̇ − g)_i − (M a)_i (a: the free joints' acceleration with the stuck
    ones held), has |τ_hold| ≤ Fs_i; the joint of the largest excess breaks away first,
    in the direction of its τ_hold, and the rest are re-examined.
    """
    n = q.shape[0]
    any_stuck = False
    for i in range(n):
        v = qd[i]
        if v > 0.0:
            d = 1.0
        elif v < 0.0:
            d = -1.0
        elif v != v:
            d = v
        else:
            d = 0.0
        direction[i] = d
        stuck[i] = d == 0.0
        if stuck[i]:
            any_stuck = True
    if not any_stuck:
        return
    M = work[_M0:_M0 + n, :]
    bias = work[_BASE]
    mass_and_bias(kind, c, q, qd, M, bias)
    base = bias  # base = τ − bias, in place
    for i in range(n):
        base[i] = tau[i] - bias[i]
    rhs = work[_RHS]
    a = work[_ACC]
    while any_stuck:
        for i in range(n):
            d = direction[i]
            rhs[i] = base[i] - _sliding_friction(fr, i, qd[i], d) if d != 0.0 else base[i]
        _solve_free(M, rhs, stuck, a, A, free)
        best = -math.inf
        i_best = -1
        hold = 0.0
        for i in range(n):
            if stuck[i]:
                s = 0.0
                for j in range(n):
                    s += M[i, j] * a[j]
                hold_i = rhs[i] - s
                excess = abs(hold_i) - fr[2, i]
                if excess > best:
                    best = excess
                    i_best = i
                    hold = hold_i
        if not best > 0.0:
            break
        stuck[i_best] = False
        direction[i_best] = 1.0 if hold > 0.0 else -1.0
        any_stuck = False
        for i in range(n):
            if stuck[i]:
                any_stuck = True


@_jit_noalloc
def _accel(kind, c, fr, q, qd, tau, stuck, direction, u, out):
    """q̈ [rad/s²] into ``out`` for a frozen mode (stuck set, directions of motion)."""
    n = q.shape[0]
    any_stuck = False
    for i in range(n):
        d = direction[i]
        u[i] = tau[i] - _sliding_friction(fr, i, qd[i], d) if d != 0.0 else tau[i]
        if stuck[i]:
            any_stuck = True
    if any_stuck:
        constrained_dynamics(kind, c, q, qd, u, stuck, out)
    else:
        forward_dynamics(kind, c, q, qd, u, out)


@_jit_noalloc
def _rk4(kind, c, fr, q0, v0, tau, h, stuck, direction, q1, qd1, work):
    """One RK4 step of size h [s] in a frozen mode: (q0, v0) → (q1, qd1); stuck joints keep q̇ = 0."""
    n = q0.shape[0]
    hh = 0.5 * h
    a1 = work[_A1]
    a2 = work[_A2]
    a3 = work[_A3]
    a4 = work[_A4]
    v2 = work[_V2]
    v3 = work[_V3]
    v4 = work[_V4]
    qt = work[_QT]
    u = work[_U]
    _accel(kind, c, fr, q0, v0, tau, stuck, direction, u, a1)
    for i in range(n):
        v2[i] = v0[i] + hh * a1[i]
        qt[i] = q0[i] + hh * v0[i]
    _accel(kind, c, fr, qt, v2, tau, stuck, direction, u, a2)
    for i in range(n):
        v3[i] = v0[i] + hh * a2[i]
        qt[i] = q0[i] + hh * v2[i]
    _accel(kind, c, fr, qt, v3, tau, stuck, direction, u, a3)
    for i in range(n):
        v4[i] = v0[i] + h * a3[i]
        qt[i] = q0[i] + h * v3[i]
    _accel(kind, c, fr, qt, v4, tau, stuck, direction, u, a4)
    h6 = h / 6.0
    for i in range(n):
        q1[i] = q0[i] + h6 * (v0[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        qd1[i] = 0.0 if stuck[i] else v0[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


@_jit_noalloc
def _locate_crossing(kind, c, fr, q, qd, tau, h, stuck, direction, j, qd_j_end, t_guess, q1, qd1, work):
    """Step length s ∈ (0, h) to where joint j's velocity reaches 0 (state there in q1, qd1).

    Regula falsi on s ↦ q̇_j(s) of the RK4 step of length s, started from the linear
    guess and bracketed by [0, h]; at most :data:`CROSSING_ITERATIONS` more RK4 steps.
    """
    d = direction[j]
    lo = 0.0
    f_lo = qd[j] * d          # > 0: still moving in the frozen direction
    hi = h
    f_hi = qd_j_end * d       # <= 0: crossed
    t = t_guess
    _rk4(kind, c, fr, q, qd, tau, t, stuck, direction, q1, qd1, work)
    tol = CROSSING_TOLERANCE * f_lo
    for _ in range(CROSSING_ITERATIONS):
        f = qd1[j] * d
        if abs(f) <= tol:
            break
        if f > 0.0:
            lo = t
            f_lo = f
        else:
            hi = t
            f_hi = f
        t_new = lo + f_lo * (hi - lo) / (f_lo - f_hi)
        if not lo < t_new < hi:
            break
        t = t_new
        _rk4(kind, c, fr, q, qd, tau, t, stuck, direction, q1, qd1, work)
    return t


@_jit_noalloc
def _project(kind, c, q, qd, constrained, work, A, free):
    """M-orthogonal projection of q̇ onto {q̇_i = 0 for i in constrained}, in place.

    The plastic impulse that stops the constrained joints: the free joints take
    q̇_f + M_ff⁻¹ M_fc q̇_c and the constrained ones 0 (the q̇⁺ nearest to q̇ in the kinetic
    energy metric; equal to Δq̇ = −M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J q̇). Kinetic energy never rises.
    """
    n = q.shape[0]
    M = work[_M0:_M0 + n, :]
    bias = work[_BASE]
    mass_and_bias(kind, c, q, qd, M, bias)
    rhs = work[_RHS]
    for i in range(n):
        s = 0.0
        for j in range(n):
            if constrained[j]:
                s += M[i, j] * qd[j]
        rhs[i] = s
    dv = work[_ACC]
    _solve_free(M, rhs, constrained, dv, A, free)
    for i in range(n):
        qd[i] = 0.0 if constrained[i] else qd[i] + dv[i]


@_jit_noalloc
def _substep(kind, c, fr, q, qd, tau, h, work, stuck, direction, crossed, constrained, A, free):
    """Advance (q, qd) in place by h [s], splitting at velocity zero crossings (plant.py)."""
    n = q.shape[0]
    q1 = work[_Q1]
    qd1 = work[_QD1]
    remaining = h
    splits = 0
    while remaining > 0.0:
        _mode(kind, c, fr, q, qd, tau, stuck, direction, work, A, free)
        _rk4(kind, c, fr, q, qd, tau, remaining, stuck, direction, q1, qd1, work)
        any_crossed = False
        for i in range(n):
            crossed[i] = direction[i] != 0.0 and qd1[i] * direction[i] <= 0.0
            if crossed[i]:
                any_crossed = True
        taken = remaining
        if any_crossed:
            if splits < MAX_SPLITS:
                tmin = math.inf
                j = -1
                has_nan = False
                for i in range(n):
                    if crossed[i]:
                        theta = qd[i] / (qd[i] - qd1[i])
                        if theta != theta:
                            has_nan = True
                        elif theta < tmin:
                            tmin = theta
                            j = i
                if not has_nan:
                    frac = min(max(tmin, 0.0), 1.0)
                    if 1e-6 < frac < 1.0 - 1e-9:
                        taken = _locate_crossing(kind, c, fr, q, qd, tau, remaining, stuck, direction, j,
                                                 qd1[j], frac * remaining, q1, qd1, work)
                        for i in range(n):
                            crossed[i] = direction[i] != 0.0 and qd1[i] * direction[i] <= 0.0
                        crossed[j] = True
                splits += 1
            for i in range(n):
                constrained[i] = stuck[i] or crossed[i]
            _project(kind, c, q1, qd1, constrained, work, A, free)
        for i in range(n):
            q[i] = q1[i]
            qd[i] = qd1[i]
        remaining -= taken
        if remaining < 1e-15:
            break


@_jit
def plant_step(kind, c, fr, limit, dt, substeps, q, qd, tau_cmd, tau_applied):
    """One sample period of the plant, in place: clamp, zero-order hold, ``substeps`` RK4 steps.

    Parameters
    ----------
    kind, c : int, ndarray
        The model (module docstring).
    fr : ndarray, shape (4, n)
        Friction rows Fv, Fc, Fs, vs.
    limit : ndarray, shape (n,)
        Amplifier limits [N·m]: τ = clip(τ_cmd, −limit, limit).
    dt : float
        Sample period T [s]; substep h = T / substeps.
    q, qd : ndarray, shape (n,)
        State [rad, rad/s], advanced in place to t + T.
    tau_cmd : ndarray, shape (n,)
        Command [N·m], held over the period.
    tau_applied : ndarray, shape (n,)
        Receives the clamped torque [N·m].
    """
    n = q.shape[0]
    _clamp(tau_cmd, limit, tau_applied)
    _plant_step(kind, c, fr, dt, substeps, q, qd, tau_applied, np.empty((_ROWS, n)), np.zeros((3, n), dtype=np.bool_),
                np.empty((n, n + 1)), np.empty(n, dtype=np.int64))


@_jit_noalloc
def _clamp(tau_cmd, limit, tau_applied):
    """The amplifiers: τ = clip(τ_cmd, −limit, limit) into ``tau_applied`` (NaN stays NaN)."""
    for i in range(tau_cmd.shape[0]):
        t = tau_cmd[i]
        if t > limit[i]:
            t = limit[i]
        elif t < -limit[i]:
            t = -limit[i]
        tau_applied[i] = t


@_jit_noalloc
def _plant_step(kind, c, fr, dt, substeps, q, qd, tau, work, flags, A, free):
    """plant_step after the clamp, on caller-owned scratch: ``work`` (_ROWS, n), ``flags`` (3, n)
    bool, ``A`` (n, n + 1), ``free`` (n,) int64."""
    h = dt / substeps
    for _ in range(substeps):
        _substep(kind, c, fr, q, qd, tau, h, work, flags[0], work[_DIR], flags[1], flags[2], A, free)


# -- encoder board and estimator ------------------------------------------------------------

@_jit_noalloc
def quantize(q, cpr, counts):
    """counts_i = wrap_int32(floor(q_i · cpr_i / 2π)) into ``counts`` (int64, n).

    q [rad] (n,), cpr float64 (n,): the counter board's reading of the true angles.
    """
    for i in range(q.shape[0]):
        x = q[i] * cpr[i] / TWO_PI
        if not abs(x) < 9.2e18:  # NaN, ±inf or beyond int64: reads 0 (the state itself is non-finite/diverged)
            counts[i] = 0
            continue
        raw = np.int64(math.floor(x))
        counts[i] = (raw + _INT32_HALF) % _INT32_SPAN - _INT32_HALF


@_jit_noalloc
def estimate(counts, last, unwrapped, first, rad_per_count, period_s, q_out, v_out):
    """One backward-difference sample: counts (int64, n) → q [rad], v [rad/s] (MODEL.md §1).

    Δc = (c − c_last) mod 2³² (wrap-safe, in [−2³¹, 2³¹)), unwrapped += Δc,
    q = unwrapped · 2π/cpr, v = Δc · (2π/cpr) / T; v = 0 on the ``first`` sample.
    ``last`` and ``unwrapped`` (int64, n) are the estimator's state, updated in place.
    """
    for i in range(counts.shape[0]):
        if first:
            delta = 0
            unwrapped[i] = counts[i]
        else:
            delta = (counts[i] - last[i] + _INT32_HALF) % _INT32_SPAN - _INT32_HALF
            unwrapped[i] = unwrapped[i] + delta
        last[i] = counts[i]
        q_out[i] = unwrapped[i] * rad_per_count[i]
        v_out[i] = delta * rad_per_count[i] / period_s


# -- regulators -----------------------------------------------------------------------------

@_jit_noalloc
def he_f(x):
    """f(x) = sinh x (1 − e^{−cosh x}) / (cosh x + e^{−cosh x}) of one float; ±1 beyond |x| > 20."""
    if abs(x) > F_SAT:
        return 1.0 if x > 0 else -1.0
    ch = math.cosh(x)
    e = math.exp(-ch)
    return math.sinh(x) * (1.0 - e) / (ch + e)


@_jit_noalloc
def psi(x):
    """ψ(x) = tanh(x) √(2 − sech² x) of one float."""
    sech = 1.0 / math.cosh(min(max(x, -F_SAT), F_SAT))
    return math.tanh(x) * math.sqrt(2.0 - sech * sech)


@_jit_noalloc
def regulate(law, lam, K, target, limit, gkind, gcoef, q, qd, tau_out, raw_out):
    """τ_raw and τ = clip(τ_raw, −limit, limit) [N·m] of one law (controller_node.laws).

    pd: Kp q̃ − Kv q̇ + ĝ (deg, deg/s); pd_nocomp: without ĝ; he: Kp f(λ q̃) − Kv f(α q̇) + ĝ
    (q̃ in deg, q̇ in deg/s); psi: Kp ψ(q̃) − Kv ψ(q̇) + ĝ (rad, rad/s). ĝ: the nominal model
    ``gkind`` with coefficients ``gcoef`` (3-DOF [a, b]: [0, a s2 + b s23, b s23]; 2-DOF [c]:
    [0, c s2]). q̃ = target − q.
    """
    n = q.shape[0]
    for i in range(n):
        e = target[i] - q[i]
        v = qd[i]
        if law == 0 or law == 1:
            raw_out[i] = K[0, i] * (e * DEG_PER_RAD) - K[1, i] * (v * DEG_PER_RAD)
        elif law == 2:
            raw_out[i] = K[0, i] * he_f(lam * e * DEG_PER_RAD) - K[1, i] * he_f(K[2, i] * v * DEG_PER_RAD)
        else:
            raw_out[i] = K[0, i] * psi(e) - K[1, i] * psi(v)
    if law != 1:
        if gkind == BUAP_3DOF:
            gb = gcoef[1] * math.sin(q[1] + q[2])
            raw_out[1] = raw_out[1] + (gcoef[0] * math.sin(q[1]) + gb)
            raw_out[2] = raw_out[2] + gb
        else:
            raw_out[1] = raw_out[1] + gcoef[0] * math.sin(q[1])
    for i in range(n):
        tau_out[i] = min(max(raw_out[i], -limit[i]), limit[i])


# -- the closed loop of the batch engine ------------------------------------------------------

@_jit
def run_loop(kind, c, fr, drive_limit, dt, substeps, q0, cpr, rad_per_count,
             law, lam, K, target, ctl_limit, gkind, gcoef, noise, n_samples,
             q_log, qd_log, counts_log, q_est_log, qd_est_log, tau_log, raw_log, applied_log, q, qd):
    """The graph's order at every sample k, ``n_samples`` times (rig/engines/batch.py):

    counts_k = quantize(q_k); (q̂_k, v̂_k) = estimate(counts_k); τ_k = regulate(q̂_k, v̂_k);
    plant_step(τ_k + noise_k). Logs are (N, n) arrays filled in place; ``q``, ``qd`` start at
    q0, 0 and end at t = N·T. ``noise`` is (N, n) [N·m] or (0, n) for none.
    """
    n = q0.shape[0]
    for i in range(n):
        q[i] = q0[i]
        qd[i] = 0.0
    last = np.zeros(n, dtype=np.int64)
    unwrapped = np.zeros(n, dtype=np.int64)
    counts = np.zeros(n, dtype=np.int64)
    q_est = np.zeros(n)
    v_est = np.zeros(n)
    tau = np.zeros(n)
    raw = np.zeros(n)
    cmd = np.zeros(n)
    applied = np.zeros(n)
    work = np.empty((_ROWS, n))
    flags = np.zeros((3, n), dtype=np.bool_)
    A = np.empty((n, n + 1))
    free = np.empty(n, dtype=np.int64)
    _samples(kind, c, fr, drive_limit, dt, substeps, cpr, rad_per_count, law, lam, K, target, ctl_limit,
             gkind, gcoef, noise, n_samples, q_log, qd_log, counts_log, q_est_log, qd_est_log, tau_log,
             raw_log, applied_log, q, qd, last, unwrapped, counts, q_est, v_est, tau, raw, cmd, applied,
             work, flags, A, free)


@_jit_noalloc
def _samples(kind, c, fr, drive_limit, dt, substeps, cpr, rad_per_count, law, lam, K, target, ctl_limit,
             gkind, gcoef, noise, n_samples, q_log, qd_log, counts_log, q_est_log, qd_est_log, tau_log,
             raw_log, applied_log, q, qd, last, unwrapped, counts, q_est, v_est, tau, raw, cmd, applied,
             work, flags, A, free):
    """run_loop's samples on its preallocated state and scratch (no NRT inside the loop)."""
    n = q.shape[0]
    noisy = noise.shape[0] > 0
    for k in range(n_samples):
        for i in range(n):
            q_log[k, i] = q[i]
            qd_log[k, i] = qd[i]
        quantize(q, cpr, counts)
        estimate(counts, last, unwrapped, k == 0, rad_per_count, dt, q_est, v_est)
        regulate(law, lam, K, target, ctl_limit, gkind, gcoef, q_est, v_est, tau, raw)
        for i in range(n):
            counts_log[k, i] = counts[i]
            q_est_log[k, i] = q_est[i]
            qd_est_log[k, i] = v_est[i]
            tau_log[k, i] = tau[i]
            raw_log[k, i] = raw[i]
            cmd[i] = tau[i] + noise[k, i] if noisy else tau[i]
        _clamp(cmd, drive_limit, applied)
        _plant_step(kind, c, fr, dt, substeps, q, qd, applied, work, flags, A, free)
        for i in range(n):
            applied_log[k, i] = applied[i]


def warm() -> float:
    """Compile (or load from the cache) every entry point with the argument types the
    wrappers pass; returns the seconds it took. ``make`` calls it once after installing,
    so that no node compiles while a run waits for it."""
    import time

    t0 = time.perf_counter()
    for kind, n, nc in ((BUAP_3DOF, 3, 15), (SANCHEZ_2DOF, 2, 5)):
        c = np.linspace(0.5, 1.5, nc)
        fr = np.ones((4, n))
        ones, z = np.ones(n), np.zeros(n)
        q, qd, out = np.full(n, 0.1), np.zeros(n), np.empty(n)
        M, stuck = np.empty((n, n)), np.zeros(n, dtype=np.bool_)
        mass_and_bias(kind, c, q, qd, M, out)
        forward_dynamics(kind, c, q, qd, z, out)
        constrained_dynamics(kind, c, q, qd, z, stuck, out)
        solve_free(np.eye(n), ones, stuck, out)
        plant_step(kind, c, fr, ones, 0.0025, 5, q, qd, z, out)
        counts, last, unwrapped = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        quantize(q, ones * 4096.0, counts)
        estimate(counts, last, unwrapped, True, ones, 0.0025, out, np.empty(n))
        K, gcoef = np.ones((3, n)), np.ones(2 if kind == BUAP_3DOF else 1)
        for law in (0, 2, 3):
            regulate(law, 1.0, K, z, ones, kind, gcoef, q, qd, out, np.empty(n))
        N = 4
        logs = [np.empty((N, n)) for _ in range(2)]
        clog = np.empty((N, n), dtype=np.int64)
        more = [np.empty((N, n)) for _ in range(5)]
        for noise in (np.zeros((0, n)), np.zeros((N, n))):
            run_loop(kind, c, fr, ones, 0.0025, 5, z, ones * 4096.0, ones, 2, 1.0, K, z, ones, kind,
                     gcoef, noise, N, logs[0], logs[1], clog, *more,
                     np.empty(n), np.empty(n))
    return time.perf_counter() - t0


if __name__ == "__main__":  # python -m rig.base.kernel: compile and cache (make does)
    print(f"rig.base.kernel: {'compiled' if JIT else 'interpreted (no numba)'} entry points ready "
          f"in {warm():.1f} s")
