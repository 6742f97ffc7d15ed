"""The estimator: encoder counts → joint angles and backward-difference velocities.

q_k = 2π c_k / cpr,   v_k = (q_k − q_{k−1}) / T,   v_0 = 0         (docs/model.md §1)

The counts are a 32-bit signed counter: the difference of two readings is taken modulo
2³² (:func:`rig.base.counter.wrap_int32`), and the position is the unwrapped count, so a
counter wrap is neither a position jump nor a velocity spike. It knows nothing of the
emulator (a real encoder board's counts are handled the same). :func:`estimate` is the
kernel (the encoder node through :class:`BackwardDifference`, and the batch engine's loop).
"""

from __future__ import annotations

import numpy as np

from rig.base.counter import rad_per_count, wrap_int32
from rig.base.jit import jit_noalloc


@jit_noalloc
def estimate(counts, last, unwrapped, first, rad_per_count, period_s, q_out, v_out):
    """One backward-difference sample: counts → q [rad], v [rad/s] (docs/model.md §1).

    Δc = wrap_int32(c − c_last) ∈ [−2³¹, 2³¹), unwrapped += Δc, q = unwrapped · 2π/cpr,
    v = Δc · (2π/cpr) / T; v = 0 on the ``first`` sample (unwrapped = c).

    Parameters
    ----------
    counts : ndarray, shape (n,), int64
        This sample's readings.
    last, unwrapped : ndarray, shape (n,), int64
        The estimator's state (previous reading, unwrapped count), updated in place.
    first : bool
    rad_per_count : ndarray, shape (n,)
        2π / cpr [rad].
    period_s : float
        T [s].
    q_out, v_out : ndarray, shape (n,)
        Receive q [rad] and v [rad/s].
    """
    for i in range(counts.shape[0]):
        if first:
            delta = 0
            unwrapped[i] = counts[i]
        else:
            delta = wrap_int32(counts[i] - last[i])
            unwrapped[i] = unwrapped[i] + delta
        last[i] = counts[i]
        q_out[i] = unwrapped[i] * rad_per_count[i]
        v_out[i] = delta * rad_per_count[i] / period_s


class BackwardDifference:
    """Counts → (q [rad], v [rad/s]) for n joints.

    Parameters
    ----------
    counts_per_rev : array_like of int, shape (n,)
    period_s : float
        Sample period T [s] of the backward difference.
    """

    def __init__(self, counts_per_rev, period_s: float):
        self.cpr = np.asarray(counts_per_rev, dtype=np.int64)
        if np.any(self.cpr <= 0):
            raise ValueError("counts_per_rev must be positive")
        if not period_s > 0:
            raise ValueError("period_s must be positive")
        self.period_s = float(period_s)
        self.rad_per_count = rad_per_count(self.cpr)
        self.n = len(self.cpr)
        self.reset()

    def warm(self) -> None:
        """Load the compiled kernel now (one update, then forgotten), not at the first sample."""
        self.update(np.zeros(self.n, dtype=np.int64))
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next sample is a first sample (velocity 0)."""
        self._first = True
        self._last = np.zeros(self.n, dtype=np.int64)
        self._unwrapped = np.zeros(self.n, dtype=np.int64)

    def update(self, counts):
        """Take one sample of counter readings.

        Parameters
        ----------
        counts : array_like of int, shape (n,)
            Counter readings, each in the int32 range.

        Returns
        -------
        q_rad : ndarray, shape (n,)
            Angle of the unwrapped count [rad].
        v_rad_per_s : ndarray, shape (n,)
            Backward difference (q_k − q_{k−1}) / T [rad/s]; zeros on the first sample.
        """
        c = np.asarray(counts, dtype=np.int64)
        if c.shape != (self.n,):
            raise ValueError(f"expected {self.n} counts, got shape {c.shape}")
        q, v = np.empty(self.n), np.empty(self.n)
        estimate(
            np.ascontiguousarray(c), self._last, self._unwrapped, self._first, self.rad_per_count, self.period_s, q, v
        )
        self._first = False
        return q, v
