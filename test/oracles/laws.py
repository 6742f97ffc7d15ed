"""The control laws of docs/model.md §2 and §3 (f, ψ, ĝ, saturation, τ_raw), elementwise numpy."""

from __future__ import annotations

import math

import numpy as np

DEG = 180.0 / math.pi
#: |x| beyond which f = ±1 and ψ = ±√2 to double precision (docs/model.md §2).
F_SAT = 20.0
#: λ [1/deg] of HE1–3 (docs/model.md §2).
HE_LAMBDA_PER_DEG = {"he1": 1.0, "he2": 2.0, "he3": 3.0}


def he_f(x):
    """f(x) = sinh x (1 − e^{−cosh x}) / (cosh x + e^{−cosh x}), sign(x) for |x| > 20; any shape."""
    x = np.asarray(x, dtype=float)
    xc = np.clip(x, -F_SAT, F_SAT)
    ch = np.cosh(xc)
    e = np.exp(-ch)
    return np.where(np.abs(x) > F_SAT, np.sign(x), np.sinh(xc) * (1.0 - e) / (ch + e))


def psi(x):
    """ψ(x) = tanh(x) √(2 − sech² x); any shape."""
    x = np.asarray(x, dtype=float)
    sech = 1.0 / np.cosh(np.clip(x, -F_SAT, F_SAT))
    return np.tanh(x) * np.sqrt(2.0 - sech * sech)


def saturate(tau_nm, limit_nm):
    """clip(τ, −τ_max, τ_max), shape (n,) [N·m]."""
    return np.clip(tau_nm, -np.asarray(limit_nm), np.asarray(limit_nm))


def gravity(model: str, coefficients_nm, q):
    """ĝ(q) [N·m]: 3-DOF [0, a s2 + b s23, b s23], 2-DOF [0, c s2]."""
    if model == "sanchez_2dof":
        return np.array([0.0, coefficients_nm[0] * math.sin(q[1])])
    a, b = coefficients_nm
    return np.array([0.0, a * math.sin(q[1]) + b * math.sin(q[1] + q[2]), b * math.sin(q[1] + q[2])])


def control_torque(law: str, gains: dict, q_d_rad, q_rad, qd_rad_per_s, gravity_nm):
    """τ_raw [N·m] of one law before saturation; gains by name, arrays of shape (n,)."""
    e = np.asarray(q_d_rad) - np.asarray(q_rad)
    v = np.asarray(qd_rad_per_s)
    if law in ("pd", "pd_nocomp"):
        tau = gains["kp_nm_per_deg"] * (e * DEG) - gains["kv_nms_per_deg"] * (v * DEG)
        return tau if law == "pd_nocomp" else tau + gravity_nm
    if law in HE_LAMBDA_PER_DEG:
        lam = HE_LAMBDA_PER_DEG[law]
        damping = gains["kv_nm"] * he_f(gains["alpha_s_per_deg"] * v * DEG)
        return gains["kp_nm"] * he_f(lam * e * DEG) - damping + gravity_nm
    if law == "psi":
        return gains["kp_nm"] * psi(e) - gains["kv_nm"] * psi(v) + gravity_nm
    raise ValueError(f"unknown law {law!r}")
