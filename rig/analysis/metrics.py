"""The papers' performance indices, from sampled position errors. Pure numpy.

L²[q̃] = sqrt( (1/(t1 − t0)) ∫_{t0}^{t1} ‖q̃‖² dt )   (paper 003 eq. (18), paper 000 eq. (27))

evaluated on the rig's samples as the mean over the samples k with t0 ≤ k·T < t1 of
‖q̃_k‖² (a left Riemann sum, what the rig's logger computes), in degrees. The
steady-state error is the mean of q̃ over the last 0.1 s of the run, per joint.
"""

from __future__ import annotations

import numpy as np

#: The windows of paper 003's Tables VI and VII [s].
TRANSIENT_WINDOW_S = (0.0, 5.0)
STATIONARY_WINDOW_S = (4.0, 5.0)
#: The steady-state error is the mean over this last stretch of the run [s].
STEADY_TAIL_S = 0.1


def window(n_samples: int, period_s: float, t0_s: float, t1_s: float) -> slice:
    """Samples k with t0 ≤ k·T < t1 (rounded to whole samples), clipped to the run."""
    k0 = max(0, int(round(t0_s / period_s)))
    k1 = min(n_samples, int(round(t1_s / period_s)))
    if k1 <= k0:
        raise ValueError(f"window [{t0_s}, {t1_s}) s holds no sample of a {n_samples * period_s:g} s run")
    return slice(k0, k1)


def l2_deg(error_deg, period_s: float, t0_s: float, t1_s: float) -> float:
    """L²[q̃] over [t0, t1) [deg]; ``error_deg`` shape (N, n), sample k at t = k·T."""
    e = np.asarray(error_deg, dtype=float)
    w = window(len(e), period_s, t0_s, t1_s)
    return float(np.sqrt(np.mean(np.sum(e[w] ** 2, axis=1))))


def steady_error_deg(error_deg, period_s: float, tail_s: float = STEADY_TAIL_S):
    """Mean error over the last ``tail_s`` of the run, shape (n,) [deg]."""
    e = np.asarray(error_deg, dtype=float)
    k = max(1, int(round(tail_s / period_s)))
    return e[-k:].mean(axis=0)


def indices(error_deg, period_s: float) -> dict:
    """The paper's three indices of one run: L² 0–5 s, L² 4–5 s (None where the run is
    too short for the window), steady error."""
    def maybe(window_s):
        try:
            return l2_deg(error_deg, period_s, *window_s)
        except ValueError:
            return None

    return {
        "l2_0_5_deg": maybe(TRANSIENT_WINDOW_S),
        "l2_4_5_deg": maybe(STATIONARY_WINDOW_S),
        "steady_error_deg": [float(v) for v in steady_error_deg(error_deg, period_s)],
    }
