"""The plant's integrator: friction with stiction (stick–slip), fixed-step RK4, zero-order hold.

One sample period of the emulated arm (docs/model.md §1): the command is clamped by the
amplifiers (:func:`rig.base.saturation.saturate`), held constant over T (zero-order hold),
and M(q) q̈ = τ − C(q, q̇) q̇ − g(q) − τ_f(q̇) is integrated with ``substeps`` RK4 steps
(:mod:`robot_sim_node.rigid_body`, :func:`robot_sim_node.friction.sliding_friction`).

Stick–slip (Karnopp-style, energy-safe):

* A joint whose velocity is exactly 0 is *stuck* while the torque friction must supply to
  hold it, τ_hold = (τ − C q̇ − g)_i − (M a)_i with a_i = 0, has |τ_hold| ≤ Fs_i. Otherwise it
  breaks away in the direction of τ_hold (:func:`_mode`).
* Within a substep the sliding joints' direction of motion is frozen (no Coulomb chatter
  inside RK4). When a sliding joint's velocity reaches zero inside a substep, the substep is
  split at the crossing (regula falsi on the RK4 step, started from the linear guess:
  :func:`_locate_crossing`) and the joint's velocity is set to zero by the M-orthogonal
  projection onto {q̇_i = 0} (:func:`_project`): a perfectly plastic impulse, which never adds
  kinetic energy.

:func:`plant_step` is the entry point of the plant node (through
:class:`robot_sim_node.plant.Plant`); :func:`_plant_step` runs on caller-owned scratch inside
the batch engine's loop (:mod:`rig.engines.closed_loop`).
"""

from __future__ import annotations

import math

import numpy as np

from rig.base.jit import jit, jit_noalloc
from rig.base.saturation import saturate
from robot_sim_node.friction import FrictionRow, sliding_friction
from robot_sim_node.rigid_body import _solve_free, constrained_dynamics, forward_dynamics, mass_and_bias

#: Splits of one substep at velocity zero-crossings before the remainder is taken whole.
MAX_SPLITS = 8
#: Extra RK4 steps that locate a velocity zero crossing, and the residual |q̇_j| they aim at
#: (relative to |q̇_j| at the start of the step).
CROSSING_ITERATIONS = 4
CROSSING_TOLERANCE = 1e-10

# Scratch rows of the work array (shape (ROWS, n)); the last n ≤ 4 rows hold the mass matrix.
_A1, _A2, _A3, _A4, _V2, _V3, _V4, _QT, _Q1, _QD1, _U, _DIR, _RHS, _BASE, _ACC, _QS, _QDS, _M0 = range(18)
ROWS = 18 + 4
#: Rows of the boolean flags array (shape (FLAG_ROWS, n)): stuck, crossed, constrained.
FLAG_ROWS = 3


@jit_noalloc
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
    M = work[_M0 : _M0 + n, :]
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
            rhs[i] = base[i] - sliding_friction(fr, i, qd[i], d) if d != 0.0 else base[i]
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
                excess = abs(hold_i) - fr[FrictionRow.FS, i]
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


@jit_noalloc
def _accel(kind, c, fr, q, qd, tau, stuck, direction, u, out):
    """q̈ [rad/s²] into ``out`` for a frozen mode (stuck set, directions of motion)."""
    n = q.shape[0]
    any_stuck = False
    for i in range(n):
        d = direction[i]
        u[i] = tau[i] - sliding_friction(fr, i, qd[i], d) if d != 0.0 else tau[i]
        if stuck[i]:
            any_stuck = True
    if any_stuck:
        constrained_dynamics(kind, c, q, qd, u, stuck, out)
    else:
        forward_dynamics(kind, c, q, qd, u, out)


@jit_noalloc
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


@jit_noalloc
def _locate_crossing(kind, c, fr, q, qd, tau, h, stuck, direction, j, qd_j_end, t_guess, q1, qd1, work):
    """Step length s ∈ (0, h) to where joint j's velocity reaches 0 (state there in q1, qd1).

    Regula falsi on s ↦ q̇_j(s) of the RK4 step of length s, started from the linear
    guess and bracketed by [0, h]; at most :data:`CROSSING_ITERATIONS` more RK4 steps.
    """
    d = direction[j]
    lo = 0.0
    f_lo = qd[j] * d  # > 0: still moving in the frozen direction
    hi = h
    f_hi = qd_j_end * d  # <= 0: crossed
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


@jit_noalloc
def _project(kind, c, q, qd, constrained, work, A, free):
    """M-orthogonal projection of q̇ onto {q̇_i = 0 for i in constrained}, in place.

    The plastic impulse that stops the constrained joints: the free joints take
    q̇_f + M_ff⁻¹ M_fc q̇_c and the constrained ones 0 (the q̇⁺ nearest to q̇ in the kinetic
    energy metric; equal to Δq̇ = −M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J q̇). Kinetic energy never rises.
    """
    n = q.shape[0]
    M = work[_M0 : _M0 + n, :]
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


@jit_noalloc
def _substep(kind, c, fr, q, qd, tau, h, work, stuck, direction, crossed, constrained, A, free):
    """Advance (q, qd) in place by h [s], splitting at velocity zero crossings (module docstring)."""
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
                        taken = _locate_crossing(
                            kind,
                            c,
                            fr,
                            q,
                            qd,
                            tau,
                            remaining,
                            stuck,
                            direction,
                            j,
                            qd1[j],
                            frac * remaining,
                            q1,
                            qd1,
                            work,
                        )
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


@jit
def plant_step(kind, c, fr, limit, dt, substeps, q, qd, tau_cmd, tau_applied):
    """One sample period of the plant, in place: clamp, zero-order hold, ``substeps`` RK4 steps.

    Parameters
    ----------
    kind, c : int, ndarray
        The model (:mod:`robot_sim_node.rigid_body`: kind and constants vector).
    fr : ndarray, shape (4, n)
        Friction rows (:class:`robot_sim_node.friction.FrictionRow`).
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
    plant_step_into(
        kind,
        c,
        fr,
        limit,
        dt,
        substeps,
        q,
        qd,
        tau_cmd,
        tau_applied,
        np.empty((ROWS, n)),
        np.zeros((FLAG_ROWS, n), dtype=np.bool_),
        np.empty((n, n + 1)),
        np.empty(n, dtype=np.int64),
    )


@jit_noalloc
def plant_step_into(kind, c, fr, limit, dt, substeps, q, qd, tau_cmd, tau_applied, work, flags, A, free):
    """:func:`plant_step` on caller-owned scratch (the batch engine's loop preallocates it once):
    ``work`` (ROWS, n), ``flags`` (FLAG_ROWS, n) bool, ``A`` (n, n + 1), ``free`` (n,) int64."""
    saturate(tau_cmd, limit, tau_applied)
    _plant_step(kind, c, fr, dt, substeps, q, qd, tau_applied, work, flags, A, free)


@jit_noalloc
def _plant_step(kind, c, fr, dt, substeps, q, qd, tau, work, flags, A, free):
    """:func:`plant_step` after the clamp, on caller-owned scratch: ``work`` (ROWS, n),
    ``flags`` (FLAG_ROWS, n) bool, ``A`` (n, n + 1), ``free`` (n,) int64; ``tau`` (n,) the applied torque [N·m]."""
    h = dt / substeps
    for _ in range(substeps):
        _substep(kind, c, fr, q, qd, tau, h, work, flags[0], work[_DIR], flags[1], flags[2], A, free)
