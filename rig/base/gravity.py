"""The arms' gravity g(q): one closed form for the plant's true g and the controller's nominal ĝ.

docs/model.md §1 (3-DOF arm, paper 003) and §3 (2-DOF robot, paper 000)::

    3-DOF:  g(q) = [0, a sin q2 + b sin(q2 + q3), b sin(q2 + q3)]   [N·m], coefficients [a, b]
    2-DOF:  g(q) = [0, c sin q2]                                    [N·m], coefficient  [c]

Why here, in the base layer: the plant (``robot_sim_node``, with the arm's true coefficients)
and the controller (``controller_node``, with the nominal ones it believes in) both evaluate
this equation, and the controller must not import the emulated plant (a real rig's driver
replaces ``robot_sim_node`` alone). Below both, it is one implementation each can import.

The model kinds (:data:`MODEL_KINDS`) are the arms' ids in every kernel. ĝ travels as data,
:class:`Gravity` (kind and coefficients), not as a function object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.base.jit import interpreted, jit_noalloc

BUAP_3DOF = 0
SANCHEZ_2DOF = 1
#: A robot file's ``model`` → its kind in the kernels.
MODEL_KINDS = {"buap_3dof": BUAP_3DOF, "sanchez_2dof": SANCHEZ_2DOF}
#: Number of gravity coefficients of each kind.
GRAVITY_COEFFICIENTS = {BUAP_3DOF: 2, SANCHEZ_2DOF: 1}


@jit_noalloc
def buap_gravity(a_nm, b_nm, s2, s23):
    """(g2, g3) [N·m] of the 3-DOF arm: g2 = a s2 + b s23, g3 = b s23 (g1 = 0), docs/model.md §1.

    Parameters
    ----------
    a_nm, b_nm : float
        The coefficients [a, b] [N·m] (the paper prints [1.02, 0.20]).
    s2, s23 : float
        sin q2 and sin(q2 + q3), as the caller computes them.
    """
    g3 = b_nm * s23
    return a_nm * s2 + g3, g3


@jit_noalloc
def sanchez_gravity(c_nm, s2):
    """g2 = c s2 [N·m] of the 2-DOF robot (g1 = 0), docs/model.md §3; s2 = sin q2."""
    return c_nm * s2


@dataclass(frozen=True)
class Gravity:
    """A gravity model as data: its kind (:data:`MODEL_KINDS`) and coefficients [N·m].

    Attributes
    ----------
    kind : int
    coefficients_nm : tuple of float, length 2 (3-DOF: [a, b]) or 1 (2-DOF: [c])
    """

    kind: int
    coefficients_nm: tuple

    def __post_init__(self):
        if self.kind not in GRAVITY_COEFFICIENTS:
            raise ValueError(f"unknown gravity kind {self.kind!r}")
        coefficients = tuple(float(v) for v in self.coefficients_nm)
        if len(coefficients) != GRAVITY_COEFFICIENTS[self.kind]:
            raise ValueError(
                f"expected {GRAVITY_COEFFICIENTS[self.kind]} gravity coefficients, got {len(coefficients)}"
            )
        object.__setattr__(self, "coefficients_nm", coefficients)

    @classmethod
    def of(cls, model: str, coefficients_nm) -> Gravity:
        """From a robot file's ``model`` name and coefficients (e.g. ``nominal_gravity_nm``)."""
        if model not in MODEL_KINDS:
            raise ValueError(f"unknown model {model!r} (known: {', '.join(MODEL_KINDS)})")
        return cls(MODEL_KINDS[model], tuple(coefficients_nm))

    def kernel_coefficients(self) -> np.ndarray:
        """The coefficients as the kernels take them: float64, shape (1,) or (2,)."""
        return np.array(self.coefficients_nm, dtype=np.float64)

    def torque_nm(self, q_rad) -> np.ndarray:
        """g(q) [N·m], shape (n,), of joint angles q [rad], shape (n,): the closed forms above,
        for numpy callers outside the kernels (e.g. the calibration's static rest)."""
        q = np.asarray(q_rad, dtype=float)
        g = np.zeros(q.shape[0])
        if self.kind == BUAP_3DOF:
            a, b = self.coefficients_nm
            g[1], g[2] = interpreted(buap_gravity)(a, b, math.sin(q[1]), math.sin(q[1] + q[2]))
        else:
            g[1] = interpreted(sanchez_gravity)(self.coefficients_nm[0], math.sin(q[1]))
        return g
