"""Seeded run-to-run variation of a real rig, drawn the same way by the plant node and
the batch engine (so a lockstep run and a batch run with one seed stay bit-identical).

Three influences, each from its own stream of ``SeedSequence(seed).spawn(3)`` so that
switching one on does not change another's draws (all 0 = off, deterministic); their names
and ranges are rows of the plant's parameter table (:data:`robot_sim_node.parameters.INFLUENCES`):

``q0_dither_counts`` a ∈ [0, 1]
    The arm rests at home, but its true angle lies anywhere inside the encoder count
    that reads 0: q0_i = a · U[0, 1) · 2π / cpr_i.
``friction_variation`` σ ≥ 0
    Each joint's Fv, Fc, Fs are multiplied by one factor max(0, 1 + σ N(0, 1)) per run.
``torque_noise_frac`` σ ≥ 0
    Drive torque noise: N(0, (σ τ_max,i)²) drawn per sample, held over the period,
    added to the command before the amplifier clamp.

Pure numpy.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rig.base.counter import rad_per_count

from .friction import Friction
from .parameters import INFLUENCES as NAMES
from .parameters import TABLE


def check(q0_dither_counts: float, friction_variation: float, torque_noise_frac: float):
    """Reason why the influences are invalid (out of their rows' ranges in the plant's table), or None."""
    for name, v in zip(NAMES, (q0_dither_counts, friction_variation, torque_noise_frac), strict=True):
        reason = TABLE[name].item_reason(v)
        if reason:
            return f"influence {name}: {reason}"
    return None


@dataclass
class Draws:
    """What one seed gives: the initial angle, the friction factors, the torque-noise stream.

    Attributes
    ----------
    q0_rad : ndarray (n,) or None
    friction_factors : ndarray (n,)
    noise_sd_nm : ndarray (n,)
        Standard deviation of the drive noise per joint (zeros: off).
    noise_rng : numpy.random.Generator
    """

    q0_rad: np.ndarray | None
    friction_factors: np.ndarray
    noise_sd_nm: np.ndarray
    noise_rng: np.random.Generator

    @functools.cached_property
    def noisy(self) -> bool:
        """Whether any joint has drive noise (fixed by the draw; read every sample)."""
        return bool(np.any(self.noise_sd_nm > 0))

    def friction(self, base: Friction) -> Friction:
        """``base`` with Fv, Fc, Fs scaled by the per-joint factors."""
        f = self.friction_factors
        return Friction(
            base.viscous_nms_per_rad * f, base.coulomb_nm * f, base.static_nm * f, base.stribeck_velocity_rad_per_s
        )

    def noisy_command(self, tau_nm):
        """The command as the drive sees it: τ + noise (one draw per call = per sample)."""
        if not self.noisy:
            return tau_nm
        return tau_nm + self.noise_rng.standard_normal(len(self.noise_sd_nm)) * self.noise_sd_nm


def draw(
    seed: int,
    counts_per_rev,
    torque_limit_nm,
    q0_dither_counts: float = 0.0,
    friction_variation: float = 0.0,
    torque_noise_frac: float = 0.0,
) -> Draws:
    """Draw one run's influences from ``seed`` (see the module docstring).

    Parameters
    ----------
    seed : int
    counts_per_rev, torque_limit_nm : array_like, shape (n,)
    q0_dither_counts, friction_variation, torque_noise_frac : float
        The influences' sizes; 0 switches one off.
    """
    reason = check(q0_dither_counts, friction_variation, torque_noise_frac)
    if reason:
        raise ValueError(reason)
    n = len(counts_per_rev)
    s_q0, s_fr, s_tau = (np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(3))
    q0 = None
    if q0_dither_counts > 0:
        q0 = q0_dither_counts * s_q0.random(n) * rad_per_count(counts_per_rev)
    factors = np.ones(n)
    if friction_variation > 0:
        factors = np.maximum(0.0, 1.0 + friction_variation * s_fr.standard_normal(n))
    sd = torque_noise_frac * np.asarray(torque_limit_nm, dtype=float)
    return Draws(q0, factors, sd, s_tau)
