"""The emulated plant: one arm's state advanced sample by sample (the plant node's core).

The caller owns the time base: :meth:`Plant.step` advances the state by exactly one sample
period ``dt_s`` with the command clamped by the amplifiers and held constant (zero-order
hold). The integrator — friction with stiction, fixed-step RK4 over ``substeps`` substeps —
is :func:`robot_sim_node.stick_slip.plant_step` (docs/model.md §1), which the batch engine's
loop runs too. Pure numpy, no ROS.
"""

from __future__ import annotations

import numpy as np

from .friction import Friction
from .stick_slip import plant_step


class Plant:
    """State and integrator of one arm.

    Parameters
    ----------
    model : robot_sim_node.dynamics.Buap3Dof or Sanchez2Dof
        The dynamics model (its kind and kernel constants).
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

    def __init__(
        self,
        model,
        friction: Friction,
        torque_limit_nm,
        dt_s: float,
        substeps: int = 5,
        q0_rad=None,
        qd0_rad_per_s=None,
    ):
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
        self.friction_rows = friction.rows()

    @property
    def t_s(self) -> float:
        """Simulated time of the current state [s] (k · T)."""
        return self.k * self.dt_s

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
        plant_step(
            self.model.kind,
            self.model.kernel_constants(),
            self.friction_rows,
            self.torque_limit_nm,
            self.dt_s,
            self.substeps,
            q,
            qd,
            np.ascontiguousarray(tau_cmd_nm, dtype=np.float64),
            tau,
        )
        return q, qd, tau
