"""The sliding friction torque of docs/model.md §1, elementwise numpy."""

from __future__ import annotations

import numpy as np


def sliding(friction, qd, direction):
    """Fv q̇ + d (Fc + (Fs − Fc) exp(−(q̇/vs)²)), shape (n,) [N·m]; 0 where d = 0 (stuck).

    ``friction``: a :class:`robot_sim_node.friction.Friction`; ``qd`` [rad/s] and
    ``direction`` (±1 or 0) of shape (n,).
    """
    f = friction
    stribeck = (f.static_nm - f.coulomb_nm) * np.exp(-((qd / f.stribeck_velocity_rad_per_s) ** 2))
    return np.where(direction != 0, f.viscous_nms_per_rad * qd + direction * (f.coulomb_nm + stribeck), 0.0)
