"""Joint friction: viscous + Coulomb + Stribeck, with stiction (stick–slip).

τ_f(q̇) = Fv q̇ + sign(q̇) (Fc + (Fs − Fc) exp(−(q̇/vs)²))      (MODEL.md §1)

A joint at rest stays at rest while the torque needed to hold it is at most its
static friction Fs; :mod:`plant` solves for that holding torque. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Friction:
    """Per-joint friction parameters, each shape (n,).

    Attributes
    ----------
    viscous_nms_per_rad : Fv [N·m·s/rad]
    coulomb_nm : Fc [N·m]
    static_nm : Fs ≥ Fc [N·m], the breakaway torque
    stribeck_velocity_rad_per_s : vs [rad/s] (> 0)
    """

    viscous_nms_per_rad: np.ndarray
    coulomb_nm: np.ndarray
    static_nm: np.ndarray
    stribeck_velocity_rad_per_s: np.ndarray

    @classmethod
    def from_dict(cls, d: dict, scale: float = 1.0) -> "Friction":
        """From a robot file's ``friction`` section; ``scale`` multiplies every torque."""
        return cls(
            viscous_nms_per_rad=scale * np.asarray(d["viscous_nms_per_rad"], dtype=float),
            coulomb_nm=scale * np.asarray(d["coulomb_nm"], dtype=float),
            static_nm=scale * np.asarray(d["static_nm"], dtype=float),
            stribeck_velocity_rad_per_s=np.asarray(d["stribeck_velocity_rad_per_s"], dtype=float),
        )

    @classmethod
    def none(cls, n: int) -> "Friction":
        z = np.zeros(n)
        return cls(z, z, z, np.ones(n))

    def sliding(self, qd, direction):
        """Friction torque of sliding joints, shape (n,) [N·m].

        Parameters
        ----------
        qd : ndarray, shape (n,)
            Joint velocities [rad/s].
        direction : ndarray, shape (n,)
            Sign of the motion (±1) held over an integration step, so that the Coulomb
            term does not chatter inside it; 0 for a stuck joint (no sliding friction).

        Returns
        -------
        ndarray, shape (n,)
            Fv q̇ + d (Fc + (Fs − Fc) exp(−(q̇/vs)²)), and 0 where d = 0.
        """
        stribeck = (self.static_nm - self.coulomb_nm) * np.exp(-(qd / self.stribeck_velocity_rad_per_s) ** 2)
        return np.where(direction != 0, self.viscous_nms_per_rad * qd + direction * (self.coulomb_nm + stribeck), 0.0)
