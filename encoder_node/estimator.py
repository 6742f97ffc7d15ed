"""The estimator: encoder counts → joint angles and backward-difference velocities.

q_k = 2π c_k / cpr,   v_k = (q_k − q_{k−1}) / T,   v_0 = 0         (MODEL.md §1)

The counts are a 32-bit signed counter: the difference of two readings is taken
modulo 2³² (wrap-safe), and the position is the unwrapped count, so a counter wrap
is neither a position jump nor a velocity spike. Pure numpy; it knows nothing of the
emulator (a real encoder board's counts are handled the same). The arithmetic is
:func:`rig.base.kernel.estimate`, which the batch engine's loop runs too.
"""

from __future__ import annotations

import numpy as np

from rig.base.kernel import estimate as _estimate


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
        self.rad_per_count = 2.0 * np.pi / self.cpr.astype(np.float64)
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
        _estimate(np.ascontiguousarray(c), self._last, self._unwrapped, self._first, self.rad_per_count,
                  self.period_s, q, v)
        self._first = False
        return q, v
