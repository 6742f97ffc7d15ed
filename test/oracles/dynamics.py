"""M(q), C(q, q̇), g(q) and the energies of both rigs as matrices (docs/model.md §1, §3)."""

from __future__ import annotations

import math

import numpy as np


def _buap_groups(model):
    """The 3-DOF arm's parameters written out from its physical set (docs/model.md §1)."""
    p = model.params
    I2x, I2y, I2z = p.I2_kgm2
    I3x, I3y, I3z = p.I3_kgm2
    return p, I2x, I2y, I2z, I3x, I3y, I3z


def mass_matrix(model, q):
    """Inertia matrix M(q), shape (n, n) [kg·m²]."""
    if model.n == 2:
        return _sanchez_mass(model, q)
    p, I2x, I2y, I2z, I3x, I3y, I3z = _buap_groups(model)
    m2, m3, l2, lc2, lc3 = p.m2_kg, p.m3_kg, p.l2_m, p.lc2_m, p.lc3_m
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
    c3 = math.cos(q[2])
    m11 = (
        p.I1_kgm2
        + (I2x + m2 * lc2**2) * s2**2
        + I2z * c2**2
        + I3x * s23**2
        + I3z * c23**2
        + m3 * (l2 * s2 + lc3 * s23) ** 2
    )
    m22 = I2y + m2 * lc2**2 + I3y + m3 * (l2**2 + lc3**2 + 2 * l2 * lc3 * c3)
    m23 = I3y + m3 * (lc3**2 + l2 * lc3 * c3)
    m33 = I3y + m3 * lc3**2
    return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])


def coriolis_matrix(model, q, qd):
    """C(q, q̇), shape (n, n) [kg·m²/s], Christoffel form."""
    if model.n == 2:
        return _sanchez_coriolis(model, q, qd)
    p, I2x, _, I2z, I3x, _, I3z = _buap_groups(model)
    m2, m3, l2, lc2, lc3 = p.m2_kg, p.m3_kg, p.l2_m, p.lc2_m, p.lc3_m
    d1, d2, d3 = qd[0], qd[1], qd[2]
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
    s3 = math.sin(q[2])
    b = m3 * l2 * lc3
    h2 = (
        (I2x - I2z + m2 * lc2**2 + m3 * l2**2) * s2 * c2
        + (I3x - I3z + m3 * lc3**2) * s23 * c23
        + b * math.sin(2 * q[1] + q[2])
    )
    h3 = (I3x - I3z + m3 * lc3**2) * s23 * c23 + b * s2 * c23
    return np.array(
        [
            [h2 * d2 + h3 * d3, h2 * d1, h3 * d1],
            [-h2 * d1, -b * s3 * d3, -b * s3 * (d2 + d3)],
            [-h3 * d1, b * s3 * d2, 0.0],
        ]
    )


def gravity(model, q):
    """g(q) [N·m], shape (n,), of the model's true coefficients."""
    g = model.gravity_nm
    if model.n == 2:
        return np.array([0.0, g[0] * math.sin(q[1])])
    a, b = g
    return np.array([0.0, a * math.sin(q[1]) + b * math.sin(q[1] + q[2]), b * math.sin(q[1] + q[2])])


def potential_energy(model, q) -> float:
    """V(q) [J] with ∂V/∂q = g(q); zero at home."""
    g = model.gravity_nm
    if model.n == 2:
        return g[0] * (1.0 - math.cos(q[1]))
    return g[0] * (1.0 - math.cos(q[1])) + g[1] * (1.0 - math.cos(q[1] + q[2]))


def kinetic_energy(model, q, qd) -> float:
    """T = ½ q̇ᵀ M(q) q̇ [J]."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ mass_matrix(model, q) @ qd)


def energy(model, q, qd) -> float:
    """Total mechanical energy T + V [J]."""
    return kinetic_energy(model, q, qd) + potential_energy(model, q)


def _sanchez_terms(model):
    p = model.params
    sb = math.sin(p.beta_rad)
    a = p.l1_m * math.cos(p.alpha_rad) - p.lc2_m * math.cos(p.beta_rad)
    B = p.m2_kg * p.lc2_m**2 * sb**2
    return p, a, B, sb


def _sanchez_mass(model, q):
    """m11 = I1 + m1 lc1² cos² α + m2 a² + B s2², m12 = m2 lc2 a sin β c2, m22 = I2 + B (docs/model.md §3)."""
    p, a, B, sb = _sanchez_terms(model)
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    m11 = p.I1_kgm2 + p.m1_kg * p.lc1_m**2 * math.cos(p.alpha_rad) ** 2 + p.m2_kg * a**2 + B * s2**2
    m12 = p.m2_kg * p.lc2_m * a * sb * c2
    return np.array([[m11, m12], [m12, p.I2_kgm2 + B]])


def _sanchez_coriolis(model, q, qd):
    """c11 = B s2 c2 q̇2, c12 = B s2 c2 q̇1 − m2 lc2 a sin β s2 q̇2, c21 = −B s2 c2 q̇1, c22 = 0."""
    p, a, B, sb = _sanchez_terms(model)
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    bsc = B * s2 * c2
    return np.array([[bsc * qd[1], bsc * qd[0] - p.m2_kg * p.lc2_m * a * sb * s2 * qd[1]], [-bsc * qd[0], 0.0]])
