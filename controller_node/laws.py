"""The regulators of the papers, as pure functions of the measured state. Pure numpy.

All laws act on q̃ = q_d − q and q̇ elementwise and end in the actuator saturation
τ = clip(τ_raw, −τ_max, τ_max) (Table I) before anything leaves the controller.

=============  =======================================================  ==================
law            τ_raw                                                    paper
=============  =======================================================  ==================
``pd``         Kp q̃ − Kv q̇ + ĝ(q)             (q̃ in deg, q̇ in deg/s)  003 eq. (17)
``pd_nocomp``  Kp q̃ − Kv q̇                     (no gravity compensation)
``he1..3``     Kp f(λ q̃) − Kv f(α q̇) + ĝ(q)   λ = 1, 2, 3 [1/deg]      003 eq. (2)
``psi``        Kp ψ(q̃) − Kv ψ(q̇) + ĝ(q)       (q̃ in rad, q̇ in rad/s)  000 eqs. (17)–(18)
=============  =======================================================  ==================

ĝ is the controller's own nominal gravity model (:mod:`gravity`), not the plant's.
"""

from __future__ import annotations

import numpy as np

from rig.base import kernel

LAWS = tuple(kernel.LAW_IDS)
#: λ [1/deg] of each HE law (rig.base.kernel.LAW_IDS holds it).
HE_LAMBDA_PER_DEG = {law: lam for law, (law_id, lam) in kernel.LAW_IDS.items() if law_id == 2}
_DEG = kernel.DEG_PER_RAD
#: Beyond this |x|, f(x) = ±1 and ψ(x) = ±√2 to double precision.
_F_SAT = kernel.F_SAT


def he_f(x):
    """The hyperbolic–exponential saturation of paper 003, elementwise.

    f(x) = sinh x (1 − e^{−cosh x}) / (cosh x + e^{−cosh x}) = d/dx ln(cosh x + e^{−cosh x})

    Odd, strictly increasing, f(0) = 0, f′(0) = tanh(½), f(±∞) = ±1. Overflow-safe:
    f(x) = sign(x) for |x| > 20 (the difference is below double precision there).

    Parameters
    ----------
    x : array_like, any shape (dimensionless)

    Returns
    -------
    ndarray, same shape, in (−1, 1)
    """
    x = np.asarray(x, dtype=float)
    xc = np.clip(x, -_F_SAT, _F_SAT)
    ch = np.cosh(xc)
    e = np.exp(-ch)
    val = np.sinh(xc) * (1.0 - e) / (ch + e)
    return np.where(np.abs(x) > _F_SAT, np.sign(x), val)


def psi(x):
    """The tanh-type function of paper 000, elementwise.

    ψ(x) = tanh(x) √(2 cosh² x − 1) / cosh x = tanh(x) √(2 − sech² x)

    Odd, ψ′(0) = 1, ψ(±∞) = ±√2; written with sech so that it never overflows.

    Parameters
    ----------
    x : array_like, any shape (rad or rad/s, as the law uses it)

    Returns
    -------
    ndarray, same shape, in (−√2, √2)
    """
    x = np.asarray(x, dtype=float)
    sech = 1.0 / np.cosh(np.clip(x, -_F_SAT, _F_SAT))
    return np.tanh(x) * np.sqrt(2.0 - sech * sech)


def saturate(tau_nm, limit_nm):
    """Actuator saturation clip(τ, −τ_max, τ_max), shape (n,) [N·m]."""
    return np.clip(tau_nm, -np.asarray(limit_nm), np.asarray(limit_nm))


def control_torque(law: str, gains: dict, q_d_rad, q_rad, qd_rad_per_s, gravity_nm):
    """τ_raw of one law, before saturation.

    Parameters
    ----------
    law : str
        One of :data:`LAWS`.
    gains : dict
        The law's gains, arrays of shape (n,):
        ``pd``/``pd_nocomp``: ``kp_nm_per_deg``, ``kv_nms_per_deg``;
        ``he1..3``: ``kp_nm``, ``kv_nm``, ``alpha_s_per_deg`` (λ from the law's name);
        ``psi``: ``kp_nm``, ``kv_nm``.
    q_d_rad, q_rad, qd_rad_per_s : ndarray, shape (n,)
        Target, measured angle [rad] and measured velocity [rad/s].
    gravity_nm : ndarray, shape (n,)
        ĝ(q) of the controller's nominal model [N·m].

    Returns
    -------
    ndarray, shape (n,)
        τ_raw [N·m].
    """
    e_rad = q_d_rad - q_rad
    if law in ("pd", "pd_nocomp"):
        tau = gains["kp_nm_per_deg"] * (e_rad * _DEG) - gains["kv_nms_per_deg"] * (qd_rad_per_s * _DEG)
        return tau if law == "pd_nocomp" else tau + gravity_nm
    if law in HE_LAMBDA_PER_DEG:
        lam = HE_LAMBDA_PER_DEG[law]
        return (gains["kp_nm"] * he_f(lam * e_rad * _DEG)
                - gains["kv_nm"] * he_f(gains["alpha_s_per_deg"] * qd_rad_per_s * _DEG) + gravity_nm)
    if law == "psi":
        return gains["kp_nm"] * psi(e_rad) - gains["kv_nm"] * psi(qd_rad_per_s) + gravity_nm
    raise ValueError(f"unknown law {law!r} (known: {', '.join(LAWS)})")


#: The gain names each law reads (the controller node's parameters are ``<group>.<name>``).
GAIN_KEYS = {
    "pd": ("pd", ("kp_nm_per_deg", "kv_nms_per_deg")),
    "pd_nocomp": ("pd", ("kp_nm_per_deg", "kv_nms_per_deg")),
    "he1": ("he1", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "he2": ("he2", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "he3": ("he3", ("kp_nm", "kv_nm", "alpha_s_per_deg")),
    "psi": ("psi", ("kp_nm", "kv_nm")),
}


class Regulator:
    """One law with its gains, target and limits: state (q, q̇) → saturated torque.

    Parameters
    ----------
    law : str
        One of :data:`LAWS`.
    gains : dict of str → array_like, shape (n,)
        As :func:`control_torque` reads them.
    target_rad : array_like, shape (n,)
    torque_limit_nm : array_like, shape (n,)
    gravity : callable
        ĝ(q) → ndarray (n,), the controller's nominal model.
    """

    def __init__(self, law, gains, target_rad, torque_limit_nm, gravity):
        if law not in LAWS:
            raise ValueError(f"unknown law {law!r} (known: {', '.join(LAWS)})")
        self.law = law
        self.gains = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
        self.target_rad = np.asarray(target_rad, dtype=float)
        self.torque_limit_nm = np.asarray(torque_limit_nm, dtype=float)
        self.gravity = gravity
        # The kernel's form of the law (rig.base.kernel.regulate).
        self._law_id, self._lam = kernel.LAW_IDS[law]
        group_keys = GAIN_KEYS[law][1]
        n = len(self.target_rad)
        self._K = np.zeros((3, n))
        for row, key in enumerate(group_keys):
            self._K[row] = self.gains[key]
        self._gkind, self._gcoef = gravity_kernel_form(gravity)
        self._regulate = kernel.regulate

    def warm(self) -> None:
        """Load the compiled kernel now (one command at the target), not at the first sample."""
        self.command(self.target_rad, np.zeros(len(self.target_rad)))

    def command(self, q_rad, qd_rad_per_s):
        """(τ saturated, τ_raw), each shape (n,) [N·m].

        The law of :func:`control_torque`, computed joint by joint by the kernel
        (:func:`rig.base.kernel.regulate`, the batch engine's too); equal to it up to
        the rounding of the elementary functions (``test_laws.py`` checks it).
        """
        n = len(self.target_rad)
        tau, raw = np.empty(n), np.empty(n)
        self._regulate(self._law_id, self._lam, self._K, self.target_rad, self.torque_limit_nm,
                       self._gkind, self._gcoef, np.ascontiguousarray(q_rad, dtype=np.float64),
                       np.ascontiguousarray(qd_rad_per_s, dtype=np.float64), tau, raw)
        return tau, raw


def gravity_kernel_form(gravity):
    """(kind, coefficients) of a nominal-gravity callable made by :func:`gravity.nominal_gravity`."""
    kind = getattr(gravity, "kernel_kind", None)
    if kind is None:
        raise ValueError("the controller's gravity model must come from controller_node.gravity.nominal_gravity")
    return kind, np.asarray(gravity.kernel_coefficients, dtype=np.float64)
