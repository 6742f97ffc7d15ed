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
  the substep is split at the crossing (located by regula falsi on the RK4 step,
  started from the linear guess) and the joint's velocity is set to zero by the
  M-orthogonal projection onto {q̇_i = 0}: a perfectly plastic impulse, which never
  adds kinetic energy.

The integrator itself is :func:`rig.base.kernel.plant_step` (compiled with numba
when available), which the batch engine's loop calls too. Pure numpy, no ROS.
"""

from __future__ import annotations

import numpy as np

from rig.base import kernel
from .friction import Friction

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
        self.friction_rows = friction_rows(friction)

    @property
    def t_s(self) -> float:
        """Simulated time of the current state [s] (k · T)."""
        return self.k * self.dt_s

    def clamp(self, tau_nm):
        """Actuator saturation: τ clipped to ±limit elementwise, shape (n,) [N·m]."""
        return np.clip(np.asarray(tau_nm, dtype=float), -self.torque_limit_nm, self.torque_limit_nm)

    def warm(self) -> None:
        """Load the compiled kernel now (one step of a copy), not at the first sample of a run."""
        self._advance(np.zeros(self.model.n))

    def step(self, tau_cmd_nm) -> None:
        """Advance one sample period under the (clamped) command held constant."""
        self.q, self.qd, self.tau_applied = self._advance(tau_cmd_nm)
        self.k += 1

    def _advance(self, tau_cmd_nm):
        """(q, q̇, τ applied) one period after the current state; the state is left as it is."""
        q, qd, tau = self.q.copy(), self.qd.copy(), np.empty(self.model.n)
        kernel.plant_step(self.model.kind, self.model.kernel_constants(), self.friction_rows,
                          self.torque_limit_nm, self.dt_s, self.substeps, q, qd,
                          np.ascontiguousarray(tau_cmd_nm, dtype=np.float64), tau)
        return q, qd, tau


def friction_rows(friction: Friction):
    """The kernel's friction array, shape (4, n): rows Fv, Fc, Fs, vs."""
    f = friction
    return np.ascontiguousarray(np.vstack([np.asarray(a, dtype=np.float64) for a in (
        f.viscous_nms_per_rad, f.coulomb_nm, f.static_nm, f.stribeck_velocity_rad_per_s)]))


def energy(model, q, qd) -> float:
    """Total mechanical energy ½ q̇ᵀ M q̇ + V(q) [J]."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ model.mass_matrix(q) @ qd) + float(model.potential_energy(q))
