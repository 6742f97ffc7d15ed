"""The regulators of the papers: f, ψ, every law and its saturation, as one compiled kernel.

All laws act on q̃ = q_d − q and q̇ elementwise and end in the actuator saturation
τ = clip(τ_raw, −τ_max, τ_max) (Table I, :func:`rig.base.saturation.saturate`) before
anything leaves the controller.

=============  =======================================================  ==================
law            τ_raw                                                    paper
=============  =======================================================  ==================
``pd``         Kp q̃ − Kv q̇ + ĝ(q)             (q̃ in deg, q̇ in deg/s)  003 eq. (17)
``pd_nocomp``  Kp q̃ − Kv q̇                     (no gravity compensation)
``he1..3``     Kp f(λ q̃) − Kv f(α q̇) + ĝ(q)   λ = 1, 2, 3 [1/deg]      003 eq. (2)
``psi``        Kp ψ(q̃) − Kv ψ(q̇) + ĝ(q)       (q̃ in rad, q̇ in rad/s)  000 eqs. (17)–(18)
=============  =======================================================  ==================

(docs/model.md §2 and §3.) ĝ is the controller's own nominal gravity model, passed as data
(:class:`rig.base.gravity.Gravity`), not the plant's. :func:`regulate` is the one
implementation (the controller node through :class:`Regulator`, and the batch engine's
loop); the readable numpy forms are test oracles (``test/oracles/laws.py``).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from rig.base.gravity import BUAP_3DOF, Gravity, buap_gravity, sanchez_gravity
from rig.base.jit import jit_noalloc
from rig.base.saturation import saturate


class LawId(IntEnum):
    """The kernel's law ids."""

    PD = 0
    PD_NOCOMP = 1
    HE = 2
    PSI = 3


class GainRow(IntEnum):
    """Rows of the kernel's gain array ``K``, shape (3, n) (unused rows zero)."""

    KP = 0  # Kp: N·m/deg (pd), N·m (he, psi)
    KV = 1  # Kv: N·m·s/deg (pd), N·m (he, psi)
    ALPHA = 2  # α [s/deg] (he)


#: law name → (law id, λ [1/deg]).
LAW_IDS = {
    "pd": (LawId.PD, 0.0),
    "pd_nocomp": (LawId.PD_NOCOMP, 0.0),
    "he1": (LawId.HE, 1.0),
    "he2": (LawId.HE, 2.0),
    "he3": (LawId.HE, 3.0),
    "psi": (LawId.PSI, 0.0),
}
LAWS = tuple(LAW_IDS)
#: λ [1/deg] of each HE law.
HE_LAMBDA_PER_DEG = {law: lam for law, (law_id, lam) in LAW_IDS.items() if law_id == LawId.HE}
#: The gain names each law reads (the controller node's parameters are ``<group>.<name>``).
GAIN_KEYS = {
    "pd": ("pd", ("kp_nm_per_deg", "kv_nms_per_deg")),
    "pd_nocomp": ("pd", ("kp_nm_per_deg", "kv_nms_per_deg")),
    "he1": ("he1", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "he2": ("he2", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "he3": ("he3", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "psi": ("psi", ("kp_nm", "kv_nm")),
}
#: gain name → its row of ``K``.
GAIN_ROWS = {
    "kp_nm_per_deg": GainRow.KP,
    "kv_nms_per_deg": GainRow.KV,
    "kp_nm": GainRow.KP,
    "kv_nm": GainRow.KV,
    "alpha_s_per_deg": GainRow.ALPHA,
}

DEG_PER_RAD = 180.0 / math.pi
#: Beyond this |x|, f(x) = ±1 and ψ(x) = ±√2 to double precision.
F_SAT = 20.0


@jit_noalloc
def he_f(x):
    """The hyperbolic–exponential saturation of paper 003 (docs/model.md §2), one float.

    f(x) = sinh x (1 − e^{−cosh x}) / (cosh x + e^{−cosh x}) = d/dx ln(cosh x + e^{−cosh x}):
    odd, strictly increasing, f(0) = 0, f′(0) = tanh ½, f(±∞) = ±1; ±1 for |x| > :data:`F_SAT`
    (overflow-safe; the difference is below double precision there).
    """
    if abs(x) > F_SAT:
        return 1.0 if x > 0 else -1.0
    ch = math.cosh(x)
    e = math.exp(-ch)
    return math.sinh(x) * (1.0 - e) / (ch + e)


@jit_noalloc
def psi(x):
    """ψ(x) = tanh(x) √(2 cosh² x − 1) / cosh x = tanh(x) √(2 − sech² x) of one float (docs/model.md §3).

    Odd, ψ′(0) = 1, ψ(±∞) = ±√2; written with sech of the clipped argument so that it never overflows.
    """
    sech = 1.0 / math.cosh(min(max(x, -F_SAT), F_SAT))
    return math.tanh(x) * math.sqrt(2.0 - sech * sech)


@jit_noalloc
def regulate(law, lam, K, target, limit, gkind, gcoef, q, qd, tau_out, raw_out):
    """τ_raw and τ = clip(τ_raw, −limit, limit) [N·m] of one law (module docstring's table).

    Parameters
    ----------
    law : int
        :class:`LawId`.
    lam : float
        λ [1/deg] of an HE law (unused otherwise).
    K : ndarray, shape (3, n)
        Gains by :class:`GainRow`.
    target, q : ndarray, shape (n,)
        q_d and the measured angle [rad]; q̃ = q_d − q.
    limit : ndarray, shape (n,)
        τ_max [N·m].
    gkind : int
        ĝ's kind (:data:`rig.base.gravity.MODEL_KINDS`).
    gcoef : ndarray, shape (2,) or (1,)
        ĝ's coefficients [N·m] (:func:`rig.base.gravity.buap_gravity`, ``sanchez_gravity``).
    qd : ndarray, shape (n,)
        Measured velocity [rad/s].
    tau_out, raw_out : ndarray, shape (n,)
        Receive τ and τ_raw [N·m].
    """
    n = q.shape[0]
    for i in range(n):
        e = target[i] - q[i]
        v = qd[i]
        if law == LawId.PD or law == LawId.PD_NOCOMP:
            raw_out[i] = K[GainRow.KP, i] * (e * DEG_PER_RAD) - K[GainRow.KV, i] * (v * DEG_PER_RAD)
        elif law == LawId.HE:
            raw_out[i] = K[GainRow.KP, i] * he_f(lam * e * DEG_PER_RAD) - K[GainRow.KV, i] * he_f(
                K[GainRow.ALPHA, i] * v * DEG_PER_RAD
            )
        else:
            raw_out[i] = K[GainRow.KP, i] * psi(e) - K[GainRow.KV, i] * psi(v)
    if law != LawId.PD_NOCOMP:
        if gkind == BUAP_3DOF:
            g2, g3 = buap_gravity(gcoef[0], gcoef[1], math.sin(q[1]), math.sin(q[1] + q[2]))
            raw_out[1] = raw_out[1] + g2
            raw_out[2] = raw_out[2] + g3
        else:
            raw_out[1] = raw_out[1] + sanchez_gravity(gcoef[0], math.sin(q[1]))
    saturate(raw_out, limit, tau_out)


class Regulator:
    """One law with its gains, target and limits: state (q, q̇) → saturated torque.

    Parameters
    ----------
    law : str
        One of :data:`LAWS`.
    gains : dict of str → array_like, shape (n,)
        The law's gains by the names :data:`GAIN_KEYS` lists.
    target_rad : array_like, shape (n,)
    torque_limit_nm : array_like, shape (n,)
    gravity : rig.base.gravity.Gravity
        ĝ, the controller's nominal model.
    """

    def __init__(self, law, gains, target_rad, torque_limit_nm, gravity: Gravity):
        if law not in LAWS:
            raise ValueError(f"unknown law {law!r} (known: {', '.join(LAWS)})")
        if not isinstance(gravity, Gravity):
            raise TypeError(f"gravity must be a rig.base.gravity.Gravity, got {type(gravity).__name__}")
        self.law = law
        self.gains = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
        self.target_rad = np.asarray(target_rad, dtype=float)
        self.torque_limit_nm = np.asarray(torque_limit_nm, dtype=float)
        self.gravity = gravity
        law_id, lam = LAW_IDS[law]
        K = np.zeros((len(GainRow), len(self.target_rad)))
        for key in GAIN_KEYS[law][1]:
            K[GAIN_ROWS[key]] = self.gains[key]
        #: The arguments of :func:`regulate` before the state (the batch engine's loop passes them too).
        self.kernel_args = (
            int(law_id),
            float(lam),
            K,
            self.target_rad,
            self.torque_limit_nm,
            int(gravity.kind),
            gravity.kernel_coefficients(),
        )

    def warm(self) -> None:
        """Load the compiled kernel now (one command at the target), not at the first sample."""
        self.command(self.target_rad, np.zeros(len(self.target_rad)))

    def command(self, q_rad, qd_rad_per_s):
        """(τ saturated, τ_raw), each shape (n,) [N·m], by :func:`regulate`."""
        n = len(self.target_rad)
        tau, raw = np.empty(n), np.empty(n)
        regulate(
            *self.kernel_args,
            np.ascontiguousarray(q_rad, dtype=np.float64),
            np.ascontiguousarray(qd_rad_per_s, dtype=np.float64),
            tau,
            raw,
        )
        return tau, raw
