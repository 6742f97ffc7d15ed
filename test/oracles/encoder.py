"""The counter board of docs/model.md §1: quantisation and the 32-bit wrap, in Python integers."""

from __future__ import annotations

import math

import numpy as np


def wrap_int32(counts):
    """Two's-complement int32 reading of integers: ((c + 2³¹) mod 2³²) − 2³¹, int64 array."""
    return np.array([((int(c) + 2**31) % 2**32) - 2**31 for c in np.atleast_1d(counts)], dtype=np.int64)


def quantize(q_rad, counts_per_rev):
    """wrap_int32(floor(q · cpr / 2π)) per joint; 0 for a non-finite or beyond-int64 angle."""
    out = []
    for q, cpr in zip(np.atleast_1d(q_rad), np.atleast_1d(counts_per_rev)):
        x = float(q) * float(cpr) / (2.0 * math.pi)
        out.append(int(wrap_int32([math.floor(x)])[0]) if abs(x) < 9.2e18 else 0)
    return np.array(out, dtype=np.int64)
