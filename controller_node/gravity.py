"""The controller's own nominal gravity model ĝ(q). Pure numpy.

The controller compensates the gravity it *believes* in (the paper's printed
coefficients), which may differ from the plant's true gravity: that gap is the
gravity mismatch the emulator can inject. It knows nothing of the emulator.
"""

from __future__ import annotations

import math

import numpy as np


def gravity_buap_3dof(q_rad, coeffs_nm):
    """ĝ(q) = [0, a sin q2 + b sin(q2+q3), b sin(q2+q3)] of paper 003, shape (3,) [N·m].

    Parameters
    ----------
    q_rad : array_like, shape (3,)
    coeffs_nm : array_like, shape (2,)
        [a, b]; the paper prints [1.02, 0.20].
    """
    a, b = coeffs_nm
    gb = b * math.sin(q_rad[1] + q_rad[2])
    return np.array([0.0, a * math.sin(q_rad[1]) + gb, gb])


def gravity_sanchez_2dof(q_rad, coeffs_nm):
    """ĝ(q) = [0, c sin q2] of paper 000, shape (2,) [N·m]; coeffs_nm = [c]."""
    return np.array([0.0, coeffs_nm[0] * math.sin(q_rad[1])])


def nominal_gravity(model: str, coeffs_nm):
    """ĝ as a function of q for a robot file's ``model`` and ``nominal_gravity_nm``."""
    fn = {"buap_3dof": gravity_buap_3dof, "sanchez_2dof": gravity_sanchez_2dof}[model]
    c = tuple(float(v) for v in coeffs_nm)

    def g(q):
        return fn(q, c)

    # How the compiled regulator (rig.base.kernel.regulate) evaluates the same ĝ.
    from rig.base.kernel import MODEL_KINDS

    g.kernel_kind = MODEL_KINDS[model]
    g.kernel_coefficients = c
    return g
