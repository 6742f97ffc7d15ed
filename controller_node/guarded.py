"""A user law under guard: what it returns is checked and saturated, or withheld with its reason.

:class:`UserRegulator` is a user law (:mod:`controller_node.user_law`) with its parameters,
target and limits, with the built-in :class:`controller_node.laws.Regulator`'s ``command``;
it raises :class:`LawFault` instead of returning a torque that is not n finite numbers (an
exception in the law, a NaN or inf, the wrong length, a wrong type). Whatever it returns is
τ = clip(τ_raw, −τ_max, τ_max) (:func:`rig.base.saturation.saturate`, Table I).

:class:`Guard` is what the node and the batch engine run every sample through: it numbers
the samples (k), and on a fault withholds the command (None), keeps the reason for
/diagnostics and says it once per episode (one log line when a law starts failing, one when
it recovers). Pure Python/numpy.
"""

from __future__ import annotations

from numbers import Real

import numpy as np

from rig.base.saturation import saturate

from .user_law import LawSpec, RobotFacts


class LawFault(Exception):
    """A user law gave no usable torque; ``str()`` is the reason (one line)."""


class UserRegulator:
    """A loaded user law, built with its parameters: state (q, q̇) of sample k → (τ, τ_raw).

    Parameters
    ----------
    spec : LawSpec
    values : dict
        The controller's values: ``target_deg`` [deg] and the law's rows ``<group>.<name>``.
    robot : dict
        The robot file.

    Raises
    ------
    LawFault
        When the law's constructor raises.
    """

    #: A user law has no compiled kernel arguments (the batch engine takes its Python path).
    kernel_args = None

    def __init__(self, spec: LawSpec, values: dict, robot: dict):
        self.law = spec.name
        self.facts = RobotFacts.of(robot)
        self.target_rad = np.radians(np.asarray(values["target_deg"], dtype=float))
        self.torque_limit_nm = np.array(robot["torque_limit_nm"], dtype=float)
        self.period_s = self.facts.sample_period_s
        try:
            self.instance = spec.cls(self.facts, spec.params_of(values))
        except Exception as exc:  # the law's own error, reported as a reason
            raise LawFault(f"law {spec.name}: constructor raised {_one_line(exc)}") from None

    def warm(self) -> None:
        """Nothing to compile (and calling the law would change the state of a law with memory)."""

    def command(self, q_rad, qd_rad_per_s, k: int = 0):
        """(τ saturated, τ_raw), each shape (n,) [N·m], of sample ``k``; raises LawFault."""
        n = self.facts.n
        try:
            out = self.instance.torque(
                np.array(q_rad, dtype=float),
                np.array(qd_rad_per_s, dtype=float),
                self.target_rad.copy(),
                int(k),
                k * self.period_s,
            )
        except Exception as exc:  # any error of the law is a withheld command
            raise LawFault(f"raised {_one_line(exc)}") from None
        raw = _checked(out, n)
        tau = np.empty(n)
        saturate(raw, self.torque_limit_nm, tau)
        return tau, raw


def _one_line(exc: BaseException) -> str:
    text = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _checked(out, n: int) -> np.ndarray:
    """``out`` as a float64 array of shape (n,), or LawFault naming what is wrong."""
    if isinstance(out, np.ndarray):
        if out.dtype.kind not in "fiu":
            raise LawFault(f"returned an array of {out.dtype}, expected {n} floats")
        if out.shape != (n,):
            raise LawFault(f"returned shape {out.shape}, expected ({n},)")
    elif isinstance(out, (list, tuple)):
        if not all(isinstance(v, Real) and not isinstance(v, bool) for v in out):
            raise LawFault(f"returned {type(out).__name__} of non-numbers, expected {n} floats")
        if len(out) != n:
            raise LawFault(f"returned {len(out)} values, expected {n}")
    else:
        raise LawFault(f"returned {type(out).__name__}, expected {n} floats")
    raw = np.array(out, dtype=np.float64)
    if not np.all(np.isfinite(raw)):
        raise LawFault(f"returned a non-finite torque {raw.tolist()}")
    return raw


class Guard:
    """Every sample's command through one place: numbered, checked, withheld on a fault.

    Parameters
    ----------
    say : callable, optional
        (level, text) → None: the one line per episode (``"error"`` when a law starts failing,
        ``"info"`` when it recovers); the node passes its logger.
    """

    def __init__(self, say=None):
        self.say = say or (lambda level, text: None)
        self.k = 0
        self.withheld = 0
        self.faults = 0
        self.reason = None

    def command(self, regulator, q_rad, qd_rad_per_s):
        """(τ, τ_raw) of the next sample, or None when the law gave no usable torque."""
        k, self.k = self.k, self.k + 1
        if not isinstance(regulator, UserRegulator):
            return regulator.command(q_rad, qd_rad_per_s)
        try:
            out = regulator.command(q_rad, qd_rad_per_s, k)
        except LawFault as fault:
            self.withheld += 1
            if self.reason is None:
                self.faults += 1
                self.say("error", f"law {regulator.law} at sample {k}: {fault}: command withheld until it recovers")
            self.reason = f"law {regulator.law}: {fault}"
            return None
        if self.reason is not None:
            self.say("info", f"law {regulator.law} recovered at sample {k}: commanding again")
            self.reason = None
        return out

    def values(self) -> dict:
        """Counters for /diagnostics."""
        return {"law_faults": self.faults, "law_commands_withheld": self.withheld}

    def report(self):
        """(2, message) while the law is failing, else None."""
        return None if self.reason is None else (2, f"{self.reason}: commands withheld")
