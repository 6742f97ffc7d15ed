"""The encoder board's 32-bit signed counters: the one implementation of the int32 wrap.

wrap(x) = (x + 2³¹) mod 2³² − 2³¹ ∈ [−2³¹, 2³¹), the two's-complement reading of an integer
(docs/model.md §1: the board's counters are 32-bit signed). The plant's quantisation wraps
its counts with it, the estimator and the encoder guard take the difference of two readings
with it (so a counter wrap is a step of one count, not 2³²).
"""

from __future__ import annotations

import numpy as np

from rig.base.jit import interpreted, jit

INT32_SPAN = 1 << 32
INT32_HALF = 1 << 31
INT32_MIN = -INT32_HALF
INT32_MAX = INT32_HALF - 1


@jit
def wrap_int32(x):
    """(x + 2³¹) mod 2³² − 2³¹ of an int64 (or, through :func:`wrap_int32_array`, an int64 array)."""
    return (x + INT32_HALF) % INT32_SPAN - INT32_HALF


#: The same source on numpy arrays (elementwise, any shape, int64), for code outside the kernels.
wrap_int32_array = interpreted(wrap_int32)


def rad_per_count(counts_per_rev) -> np.ndarray:
    """The angle of one count, 2π / cpr_i [rad], shape (n,) of ``counts_per_rev`` (n,): the
    estimator's q = counts · 2π / cpr and the width of the count that reads 0."""
    return 2.0 * np.pi / np.asarray(counts_per_rev, dtype=np.float64)
