"""Saturation: τ = clip(τ_cmd, −τ_max, τ_max), the one implementation of the amplifier clamp
(robot_sim_node) and the controller's output saturation (controller_node), docs/model.md §2.

Both layers need the same equation and the controller must not import the plant, so it
lives below both. NaN stays NaN (neither comparison holds); the callers reject non-finite
inputs before they get here.
"""

from __future__ import annotations

from rig.base.jit import jit_noalloc


@jit_noalloc
def clip(x, limit):
    """clip(x, −limit, limit) of one float: ``limit`` if x > limit, ``−limit`` if x < −limit, else x."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


@jit_noalloc
def saturate(x, limit, out):
    """out_i = clip(x_i, −limit_i, limit_i) [N·m]; x, limit, out float64 arrays of shape (n,)."""
    for i in range(x.shape[0]):
        out[i] = clip(x[i], limit[i])
