"""Incremental encoders as the rig's counter board reads them: quantisation of the true angles.

counts_i = wrap_int32(floor(q_i · cpr_i / 2π))                    (docs/model.md §1)

held in a 32-bit signed counter that wraps (…, 2³¹ − 1, −2³¹, …) as the board's does
(:mod:`rig.base.counter`). :func:`quantize_into` is the kernel (the plant node and the batch
engine's loop run it); :func:`quantize` its numpy wrapper.
"""

from __future__ import annotations

import math

import numpy as np

from rig.base.counter import wrap_int32
from rig.base.jit import jit_noalloc

TWO_PI = 2.0 * math.pi
#: Beyond this |q · cpr / 2π| the count is not an int64: the reading is 0.
INT64_SAFE = 9.2e18


@jit_noalloc
def quantize_into(q, cpr, counts):
    """counts_i = wrap_int32(floor(q_i · cpr_i / 2π)) into ``counts`` (int64, (n,)).

    Parameters
    ----------
    q : ndarray, shape (n,)
        True joint angles [rad] (unbounded: many turns wrap the counter).
    cpr : ndarray, shape (n,), float64
        Counts per revolution.
    counts : ndarray, shape (n,), int64
        Receives the readings, each in [−2³¹, 2³¹); 0 for a NaN, infinite or beyond-int64
        angle (a diverged state).
    """
    for i in range(q.shape[0]):
        x = q[i] * cpr[i] / TWO_PI
        if not abs(x) < INT64_SAFE:
            counts[i] = 0
            continue
        counts[i] = wrap_int32(np.int64(math.floor(x)))


def quantize(q_rad, counts_per_rev):
    """Encoder counts of joint angles (:func:`quantize_into`).

    Parameters
    ----------
    q_rad : array_like, shape (n,)
        Joint angles [rad].
    counts_per_rev : array_like of int, shape (n,)

    Returns
    -------
    ndarray of int64, shape (n,)
        The counter readings, each in the int32 range (0 for a NaN, infinite or
        out-of-range angle).
    """
    q = np.ascontiguousarray(q_rad, dtype=np.float64)
    counts = np.empty(q.shape, dtype=np.int64)
    cpr = np.ascontiguousarray(np.broadcast_to(np.asarray(counts_per_rev, dtype=np.float64), q.shape))
    quantize_into(q.reshape(-1), cpr.reshape(-1), counts.reshape(-1))
    return counts
