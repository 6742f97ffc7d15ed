"""The emulated plant: actuator saturation, zero-order hold, friction with stiction, RK4.

The caller owns the time base: :meth:`Plant.step` advances the state by exactly one
sample period ``dt_s`` with the torque held constant (zero-order hold), integrating
M(q) q̈ = τ − C(q, q̇) q̇ − g(q) − τ_f with fixed-step RK4 over ``substeps`` substeps.

Stick–slip (Karnopp-style, energy-safe):

* A joint whose velocity is exactly 0 is *stuck* while the torque friction must supply
  to hold it, τ_hold = (τ − C q̇ − g)_i − (M a)_i with a_i = 0, has |τ_hold| ≤ Fs_i.
  Otherwise it breaks away in the direction of τ_hold.
* Within a substep, the sliding joints' direction of motion is frozen (no Coulomb
  chatter inside RK4). When a sliding joint's velocity reaches zero inside a substep,
  the substep is split at the (linearly interpolated) crossing and the joint's
  velocity is set to zero by the M-orthogonal projection onto {q̇_i = 0}: a perfectly
  plastic impulse, which never adds kinetic energy.

Pure numpy, no ROS.
"""

from __future__ import annotations

import math

import numpy as np

from .friction import Friction

#: Splits of one substep at velocity zero-crossings before the remainder is taken whole.
MAX_SPLITS = 8
#: Extra RK4 steps that locate a velocity zero crossing, and the residual |q̇_j| they aim at
#: (relative to |q̇_j| at the start of the step).
CROSSING_ITERATIONS = 4
CROSSING_TOLERANCE = 1e-10


class Plant:
    """State and integrator of one arm.

    Parameters
    ----------
    model : object
        A dynamics model (:mod:`dynamics`) with ``n``, ``mass_matrix``, ``coriolis_matrix``
        and ``gravity``.
    friction : Friction
    torque_limit_nm : array_like, shape (n,)
        The amplifiers' own limits; every command is clamped to ±limit before it acts.
    dt_s : float
        Sample period T [s] (one :meth:`step`).
    substeps : int
        RK4 steps per sample (h = T / substeps).
    q0_rad, qd0_rad_per_s : array_like, shape (n,), optional
        Initial state (default: at rest at home).
    """

    def __init__(self, model, friction: Friction, torque_limit_nm, dt_s: float, substeps: int = 5,
                 q0_rad=None, qd0_rad_per_s=None):
        n = model.n
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.model = model
        self.friction = friction
        self.torque_limit_nm = np.asarray(torque_limit_nm, dtype=float)
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        self.q = np.zeros(n) if q0_rad is None else np.array(q0_rad, dtype=float)
        self.qd = np.zeros(n) if qd0_rad_per_s is None else np.array(qd0_rad_per_s, dtype=float)
        self.tau_applied = np.zeros(n)
        self.k = 0  # samples taken
        f = friction
        self._fr = tuple(zip(*(np.asarray(a, dtype=float).tolist() for a in (
            f.viscous_nms_per_rad, f.coulomb_nm, f.static_nm, f.stribeck_velocity_rad_per_s))))

    @property
    def t_s(self) -> float:
        """Simulated time of the current state [s] (k · T)."""
        return self.k * self.dt_s

    def clamp(self, tau_nm):
        """Actuator saturation: τ clipped to ±limit elementwise, shape (n,) [N·m]."""
        return np.clip(np.asarray(tau_nm, dtype=float), -self.torque_limit_nm, self.torque_limit_nm)

    def step(self, tau_cmd_nm) -> None:
        """Advance one sample period under the (clamped) command held constant."""
        tau = self.clamp(tau_cmd_nm)
        self.tau_applied = tau
        h = self.dt_s / self.substeps
        # The hot path works on tuples of floats (numpy's per-call overhead dominates at n = 3).
        q, qd = tuple(self.q.tolist()), tuple(self.qd.tolist())
        t = tuple(tau.tolist())
        for _ in range(self.substeps):
            q, qd = self._substep(q, qd, t, h)
        self.q, self.qd = np.array(q), np.array(qd)
        self.k += 1

    # -- internals (q, qd, tau, directions: tuples of floats; stuck: tuple of bools) -------

    def _substep(self, q, qd, tau, h):
        remaining = h
        splits = 0
        while remaining > 0.0:
            stuck, direction = self._mode(q, qd, tau)
            q1, qd1 = self._rk4(q, qd, tau, remaining, stuck, direction)
            crossed = [d != 0.0 and v * d <= 0.0 for v, d in zip(qd1, direction)]
            taken = remaining
            if True in crossed:
                if splits < MAX_SPLITS:
                    idx = [i for i, c in enumerate(crossed) if c]
                    theta = [qd[i] / (qd[i] - qd1[i]) for i in idx]
                    tmin = math.nan if any(x != x for x in theta) else min(theta)
                    frac = min(max(tmin, 0.0), 1.0)
                    if 1e-6 < frac < 1.0 - 1e-9:
                        j = idx[theta.index(tmin)]
                        taken, q1, qd1 = self._locate_crossing(q, qd, tau, remaining, stuck, direction, j,
                                                               qd1[j], frac * remaining)
                        crossed = [d != 0.0 and v * d <= 0.0 for v, d in zip(qd1, direction)]
                        crossed[j] = True
                    splits += 1
                qd1 = self._project(q1, qd1, [s or c for s, c in zip(stuck, crossed)])
            q, qd = q1, qd1
            remaining -= taken
            if remaining < 1e-15:
                break
        return q, qd

    def _locate_crossing(self, q, qd, tau, h, stuck, direction, j, qd_j_end, t_guess):
        """Step length to where joint j's velocity reaches 0, and the state there.

        Regula falsi on s ↦ q̇_j(s) of the RK4 step of length s, started from the linear
        guess and bracketed by [0, h]; at most :data:`CROSSING_ITERATIONS` more RK4 steps.
        Returns (s, q, q̇) of the last step taken.
        """
        d = direction[j]
        lo, f_lo = 0.0, qd[j] * d            # > 0: still moving in the frozen direction
        hi, f_hi = h, qd_j_end * d            # <= 0: crossed
        t = t_guess
        q1, qd1 = self._rk4(q, qd, tau, t, stuck, direction)
        tol = CROSSING_TOLERANCE * f_lo
        for _ in range(CROSSING_ITERATIONS):
            f = qd1[j] * d
            if abs(f) <= tol:
                break
            if f > 0.0:
                lo, f_lo = t, f
            else:
                hi, f_hi = t, f
            t_new = lo + f_lo * (hi - lo) / (f_lo - f_hi)
            if not lo < t_new < hi:
                break
            t = t_new
            q1, qd1 = self._rk4(q, qd, tau, t, stuck, direction)
        return t, q1, qd1

    def _mode(self, q, qd, tau):
        """Stuck set and frozen directions of motion at the start of a (sub)step."""
        direction = [1.0 if v > 0.0 else (-1.0 if v < 0.0 else (v if v != v else 0.0)) for v in qd]
        stuck = [d == 0.0 for d in direction]
        if True not in stuck:
            return tuple(stuck), tuple(direction)
        fr = self._fr
        M, bias = self.model.mass_and_bias(q, qd)
        base = [t - b for t, b in zip(tau, bias)]
        n = len(q)
        while True in stuck:
            rhs = [r - (fv * v + d * (fc + (fs - fc) * math.exp(-(v / vs) ** 2)) if d else 0.0)
                   for r, v, d, (fv, fc, fs, vs) in zip(base, qd, direction, fr)]
            a = _solve_free(M, rhs, stuck)
            best, i_best = -math.inf, -1
            for i in range(n):
                if stuck[i]:
                    hold_i = rhs[i] - sum(M[i][j] * a[j] for j in range(n))
                    excess = abs(hold_i) - fr[i][2]
                    if excess > best:
                        best, i_best, hold = excess, i, hold_i
            if not best > 0.0:
                break
            stuck[i_best] = False
            direction[i_best] = 1.0 if hold > 0 else -1.0
        return tuple(stuck), tuple(direction)

    def _accel(self, q, qd, tau, stuck, direction):
        """q̈ as a tuple of floats for a frozen mode (stuck set, directions of motion)."""
        fr = self._fr
        u = [t - (fv * v + d * (fc + (fs - fc) * math.exp(-(v / vs) ** 2))) if d else t
             for t, v, d, (fv, fc, fs, vs) in zip(tau, qd, direction, fr)]
        if True not in stuck:
            return self.model.forward_dynamics(q, qd, u)
        return self.model.constrained_dynamics(q, qd, u, stuck)

    def _rk4(self, q0, v0, t, h, stuck, d):
        """One RK4 step of size h [s] in a frozen mode; sequences of floats in, lists out."""
        hh = 0.5 * h
        accel = self._accel
        a1 = accel(q0, v0, t, stuck, d)
        v2 = [v + hh * a for v, a in zip(v0, a1)]
        a2 = accel([x + hh * v for x, v in zip(q0, v0)], v2, t, stuck, d)
        v3 = [v + hh * a for v, a in zip(v0, a2)]
        a3 = accel([x + hh * v for x, v in zip(q0, v2)], v3, t, stuck, d)
        v4 = [v + h * a for v, a in zip(v0, a3)]
        a4 = accel([x + h * v for x, v in zip(q0, v3)], v4, t, stuck, d)
        h6 = h / 6.0
        q1 = [x + h6 * (w1 + 2.0 * w2 + 2.0 * w3 + w4) for x, w1, w2, w3, w4 in zip(q0, v0, v2, v3, v4)]
        qd1 = [0.0 if s else v + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
               for s, v, b1, b2, b3, b4 in zip(stuck, v0, a1, a2, a3, a4)]
        return q1, qd1

    def _project(self, q, qd, constrained):
        """M-orthogonal projection of q̇ onto {q̇_i = 0 for i in constrained} (plastic impulse).

        Δq̇ = −M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J q̇ with J the rows of the identity in ``constrained``;
        the kinetic energy never increases. q, qd: tuples of floats; returns a tuple.
        """
        idx = np.flatnonzero(np.asarray(constrained, dtype=bool))
        if idx.size == 0:
            return qd
        qd = np.array(qd)
        Minv = np.linalg.inv(self.model.mass_matrix(q))
        G = Minv[:, idx]
        impulse = np.linalg.solve(G[idx, :], qd[idx])
        out = qd - G @ impulse
        out[idx] = 0.0
        return tuple(out.tolist())


def _solve_free(M, rhs, stuck):
    """a with a_i = 0 where stuck and M_ff a_f = rhs_f on the free joints (floats, n ≤ a few).

    Gaussian elimination with partial pivoting on the free block; returns a list of n floats.
    """
    n = len(rhs)
    free = [i for i in range(n) if not stuck[i]]
    a = [0.0] * n
    k = len(free)
    if k == 0:
        return a
    A = [[M[i][j] for j in free] + [rhs[i]] for i in free]
    for c in range(k):
        p = max(range(c, k), key=lambda r: abs(A[r][c]))
        if p != c:
            A[c], A[p] = A[p], A[c]
        piv = A[c][c]
        for r in range(c + 1, k):
            f = A[r][c] / piv
            if f != 0.0:
                Ar, Ac = A[r], A[c]
                for j in range(c, k + 1):
                    Ar[j] -= f * Ac[j]
    x = [0.0] * k
    for c in range(k - 1, -1, -1):
        s = A[c][k]
        for j in range(c + 1, k):
            s -= A[c][j] * x[j]
        x[c] = s / A[c][c]
    for i, v in zip(free, x):
        a[i] = v
    return a


def energy(model, q, qd) -> float:
    """Total mechanical energy ½ q̇ᵀ M q̇ + V(q) [J]."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ model.mass_matrix(q) @ qd) + float(model.potential_energy(q))
