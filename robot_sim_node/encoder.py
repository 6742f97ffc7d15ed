"""Incremental encoders as the rig's counter board reads them. Pure numpy.

counts = floor(q · cpr / 2π), held in a 32-bit signed counter that wraps
(…, 2³¹ − 1, −2³¹, …) as the board's does. The arithmetic is
:func:`rig.base.kernel.quantize`, which the batch engine's loop runs too.
"""

from __future__ import annotations

import numpy as np

from rig.base import kernel

INT32_SPAN = 1 << 32
INT32_MIN = -(1 << 31)


def wrap_int32(counts):
    """Wrap integers into the int32 range like a 32-bit two's-complement counter.

    Parameters
    ----------
    counts : array_like of int, shape (n,)

    Returns
    -------
    ndarray of int64, shape (n,), each in [−2³¹, 2³¹ − 1]
    """
    c = np.asarray(counts, dtype=np.int64)
    return (c - INT32_MIN) % INT32_SPAN + INT32_MIN


def quantize(q_rad, counts_per_rev):
    """Encoder counts of joint angles: wrap_int32(floor(q · cpr / 2π)).

    Parameters
    ----------
    q_rad : array_like, shape (n,)
        Joint angles [rad] (unbounded: many turns wrap the counter).
    counts_per_rev : array_like of int, shape (n,)

    Returns
    -------
    ndarray of int64, shape (n,)
        The counter readings, each in the int32 range (0 for a NaN, infinite or
        out-of-range angle).
    """
    q = np.ascontiguousarray(q_rad, dtype=np.float64)
    counts = np.empty(q.shape, dtype=np.int64)
    kernel.quantize(q.reshape(-1), np.ascontiguousarray(np.broadcast_to(
        np.asarray(counts_per_rev, dtype=np.float64), q.shape)).reshape(-1), counts.reshape(-1))
    return counts
