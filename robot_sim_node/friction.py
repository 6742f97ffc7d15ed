"""Joint friction: viscous + Coulomb + Stribeck, with stiction (stick–slip).

τ_f(q̇) = Fv q̇ + sign(q̇) (Fc + (Fs − Fc) exp(−(q̇/vs)²))      (docs/model.md §1)

A joint at rest stays at rest while the torque needed to hold it is at most its static
friction Fs; :mod:`robot_sim_node.stick_slip` solves for that holding torque. Here: the
parameters (:class:`Friction`), their kernel layout (:class:`FrictionRow`) and the one
implementation of the sliding torque (:func:`sliding_friction`). The readable numpy form
is a test oracle (``test/oracles/friction.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from rig.base.jit import jit_noalloc


class FrictionRow(IntEnum):
    """Rows of the kernels' friction array ``fr``, shape (4, n)."""

    FV = 0  # viscous Fv [N·m·s/rad]
    FC = 1  # Coulomb Fc [N·m]
    FS = 2  # static (breakaway) Fs [N·m]
    VS = 3  # Stribeck velocity vs [rad/s]


#: exp(−x) is exactly 0.0 in double precision for x ≥ this (below the smallest subnormal).
EXP_UNDERFLOW = 746.0


@jit_noalloc
def sliding_friction(fr, i, v, d):
    """Fv v + d (Fc + (Fs − Fc) exp(−(v/vs)²)) [N·m] of joint i moving in direction d ≠ 0.

    Parameters
    ----------
    fr : ndarray, shape (4, n)
        Friction rows (:class:`FrictionRow`).
    i : int
        Joint index.
    v : float
        Joint velocity [rad/s].
    d : float
        Direction of motion held over the step (±1), so that the Coulomb term does not
        chatter inside it.

    The Stribeck term is skipped where it is exactly 0.0 anyway (Fs = Fc, or (v/vs)² past
    :data:`EXP_UNDERFLOW`): the same bits, without libm's slow underflow path.
    """
    w = v / fr[FrictionRow.VS, i]
    ww = w * w
    stribeck = 0.0
    fs = fr[FrictionRow.FS, i]
    fc = fr[FrictionRow.FC, i]
    if fs != fc and ww < EXP_UNDERFLOW:
        stribeck = (fs - fc) * math.exp(-ww)
    return fr[FrictionRow.FV, i] * v + d * (fc + stribeck)


#: Friction's field of each kernel row.
ROW_FIELDS = {
    FrictionRow.FV: "viscous_nms_per_rad",
    FrictionRow.FC: "coulomb_nm",
    FrictionRow.FS: "static_nm",
    FrictionRow.VS: "stribeck_velocity_rad_per_s",
}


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
    def from_dict(cls, d: dict, scale: float = 1.0) -> Friction:
        """From a robot file's ``friction`` section; ``scale`` multiplies every torque."""
        return cls(
            viscous_nms_per_rad=scale * np.asarray(d["viscous_nms_per_rad"], dtype=float),
            coulomb_nm=scale * np.asarray(d["coulomb_nm"], dtype=float),
            static_nm=scale * np.asarray(d["static_nm"], dtype=float),
            stribeck_velocity_rad_per_s=np.asarray(d["stribeck_velocity_rad_per_s"], dtype=float),
        )

    @classmethod
    def none(cls, n: int) -> Friction:
        z = np.zeros(n)
        return cls(z, z, z, np.ones(n))

    def rows(self) -> np.ndarray:
        """The kernels' friction array, shape (4, n), float64, rows by :class:`FrictionRow`."""
        n = len(np.atleast_1d(self.viscous_nms_per_rad))
        fr = np.empty((len(FrictionRow), n))
        for row, name in ROW_FIELDS.items():
            fr[row] = np.asarray(getattr(self, name), dtype=np.float64)
        return fr
