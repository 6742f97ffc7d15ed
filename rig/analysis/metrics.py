"""The indices of a run, from its sampled signals: the one implementation of each. Pure numpy.

The definitions are those of docs/model.md §2.4; every summary (the batch engine's
``Result``, ``rig reproduce``, ``rig sweep``, ``rig calibrate``) and ``rig analyze`` of a
bag compute them here.

Sample times
------------
Every index takes the times of its samples as ``times``, in one of two forms:

- a float T [s]: N uniform samples at t_k = k·T, sample k standing for [t_k, t_k + T);
  the run covers [0, N·T) (the batch engine's ``Result``, whose final state at N·T is
  kept apart from its samples);
- an array (N,) of non-decreasing sample times [s]: the run covers [t_0, t_{N−1}], its
  last sample marking its end (a bag, whose last truth sample is the final state).

Means over a window (``rule``)
------------------------------
``riemann`` (the definition): the mean over the samples with t0 ≤ t_k < t1, the window
first clipped to the run. On uniform samples it is the left Riemann sum of the integral
divided by (t1 − t0), which is what the rig's logger computes on its 400 Hz samples.
``trapezoid`` (``rig analyze --rule trapezoid``): the integral of the piecewise-linear
interpolant over [t0, t1] ∩ [t_0, t_{N−1}], divided by that length.

Indices
-------
- L²[q̃] = sqrt( mean of ‖q̃‖² over [t0, t1) )  (paper 003 eq. (18), paper 000) [deg];
- steady error: the mean of q̃ over the last 0.1 s of the run, per joint [deg];
- settling time, overshoot, peak torque, saturated fraction (of the applied torque; of the
  raw command), sample-period statistics, the velocity error statistics, the Table VI
  improvement and the relative difference, as their functions state.
"""

from __future__ import annotations

import numpy as np

RIEMANN = "riemann"
TRAPEZOID = "trapezoid"
#: The integration rules of a window mean; the first is the definition.
RULES = (RIEMANN, TRAPEZOID)
#: The windows of paper 003's Tables VI and VII [s].
TRANSIENT_WINDOW_S = (0.0, 5.0)
STATIONARY_WINDOW_S = (4.0, 5.0)
#: The steady-state error is the mean over this last stretch of the run [s].
STEADY_TAIL_S = 0.1
#: ``rig analyze`` also reports L² over the last second of the run [s] (Table VII's window).
LAST_S = 1.0
#: Settling: q stays within this fraction of the step of its final value ...
SETTLING_BAND = 0.02
#: ... or within this [deg], whichever is wider.
SETTLING_FLOOR_DEG = 0.01
#: A torque with |τ| ≥ limit·(1 − this) is saturated.
SATURATION_TOL = 1e-9
#: Window ends are compared with sample times to this [s] (float noise of k·T and of ns/1e9).
TIME_TOL_S = 1e-12


# --------------------------------------------------------------------------------------
# Sample times and window means
# --------------------------------------------------------------------------------------


def sample_times(times, n_samples: int) -> tuple[np.ndarray, float]:
    """(t_k (N,), the run's end [s]) of ``times`` (module docstring) for N samples."""
    if np.ndim(times) == 0:
        period_s = float(times)
        return np.arange(n_samples) * period_s, n_samples * period_s
    t = np.asarray(times, dtype=float)
    if len(t) != n_samples:
        raise ValueError(f"{len(t)} sample times for {n_samples} samples")
    return t, float(t[-1])


def in_interval(t_s, a_s: float, b_s: float) -> np.ndarray:
    """The samples with a ≤ t_k ≤ b (to TIME_TOL_S): a boolean mask (N,) of ``t_s`` (N,) [s]."""
    t = np.asarray(t_s, dtype=float)
    return (t >= a_s - TIME_TOL_S) & (t <= b_s + TIME_TOL_S)


def window_integral(t_s, y, a_s: float, b_s: float) -> np.ndarray:
    """∫_a^b of the piecewise-linear interpolant of samples ``y`` at times ``t_s``.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Non-decreasing sample times [s].
    y : array_like, shape (N,) or (N, k)
    a_s, b_s : float
        The interval [s], clipped to [t_0, t_{N−1}]; the interpolant is cut exactly at its ends.

    Returns
    -------
    ndarray, shape () or (k,): the integral [unit of y · s] (0 for an empty interval).
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    a, b = max(a_s, t[0]), min(b_s, t[-1])
    if not b > a:
        return np.zeros(y.shape[1:])
    i0 = np.searchsorted(t, a, side="right")
    i1 = np.searchsorted(t, b, side="left")
    y2 = y.reshape(len(t), -1)
    ya = np.array([np.interp(a, t, c) for c in y2.T])
    yb = np.array([np.interp(b, t, c) for c in y2.T])
    tt = np.concatenate([[a], t[i0:i1], [b]])
    yy = np.vstack([ya, y2[i0:i1], yb])
    out = np.sum(np.diff(tt)[:, None] * (yy[1:] + yy[:-1]) / 2.0, axis=0)
    return out.reshape(y.shape[1:])


def window_mean(y, times, t0_s: float, t1_s: float, rule: str = RIEMANN) -> np.ndarray:
    """The mean of ``y`` over the window [t0, t1) of the run (module docstring, ``rule``).

    Parameters
    ----------
    y : array_like, shape (N,) or (N, k)
    times : float or array_like (N,)
        The period T [s] of uniform samples, or the sample times [s].
    t0_s, t1_s : float
        The window [s].
    rule : {"riemann", "trapezoid"}

    Returns
    -------
    ndarray, shape () or (k,), unit of y

    Raises
    ------
    ValueError
        If the window, clipped to the run, holds no sample (riemann) or no time (trapezoid).
    """
    y = np.asarray(y, dtype=float)
    t, end_s = sample_times(times, len(y))
    if rule == RIEMANN:
        sel = (t >= t0_s - TIME_TOL_S) & (t < min(t1_s, end_s) - TIME_TOL_S)
        if not sel.any():
            raise ValueError(f"window [{t0_s:g}, {t1_s:g}) s holds no sample of a run over [{t[0]:g}, {end_s:g}] s")
        return y[sel].mean(axis=0)
    if rule != TRAPEZOID:
        raise ValueError(f"rule must be one of {RULES}, not {rule!r}")
    a, b = max(t0_s, t[0]), min(t1_s, t[-1])
    if not b > a:
        raise ValueError(f"window [{t0_s:g}, {t1_s:g}] s holds no time of a run over [{t[0]:g}, {t[-1]:g}] s")
    return window_integral(t, y, a, b) / (b - a)


def tail_mean(y, times, tail_s: float = STEADY_TAIL_S, rule: str = RIEMANN) -> np.ndarray:
    """The mean of ``y`` (N,) or (N, k) over the last ``tail_s`` of the run, [end − tail, end)."""
    y = np.asarray(y, dtype=float)
    t, end_s = sample_times(times, len(y))
    return window_mean(y, times, max(float(t[0]), end_s - tail_s), end_s, rule)


# --------------------------------------------------------------------------------------
# The paper's indices
# --------------------------------------------------------------------------------------


def l2_deg(error_deg, times, t0_s: float, t1_s: float, rule: str = RIEMANN) -> float:
    """L²[q̃] = sqrt( (1/(t1 − t0)) ∫_{t0}^{t1} ‖q̃‖² dt ) over the window [t0, t1) [deg].

    Paper 003 eq. (18), paper 000: the root-mean-square of the position error vector's
    norm, evaluated as :func:`window_mean` of ‖q̃_k‖² (``rule``).

    Parameters
    ----------
    error_deg : array_like, shape (N, n)
        q̃ = q_d − q per sample [deg].
    times : float or array_like (N,)
        The period T [s] of uniform samples, or the sample times [s].
    t0_s, t1_s : float
        The window [s], clipped to the run.
    rule : {"riemann", "trapezoid"}

    Raises
    ------
    ValueError
        If the window holds no sample of the run.
    """
    sq = np.sum(np.asarray(error_deg, dtype=float) ** 2, axis=1)
    return float(np.sqrt(window_mean(sq, times, t0_s, t1_s, rule)))


def steady_error_deg(error_deg, times, tail_s: float = STEADY_TAIL_S, rule: str = RIEMANN) -> np.ndarray:
    """The steady-state error: the mean of q̃ (N, n) over the last ``tail_s`` of the run, shape (n,) [deg]."""
    return tail_mean(error_deg, times, tail_s, rule)


def indices(error_deg, times) -> dict:
    """The paper's three indices of one run: L² 0–5 s, L² 4–5 s (None where the run does
    not reach the window), steady error [deg]. ``error_deg`` (N, n), ``times`` as :func:`l2_deg`."""

    def maybe(window_s):
        try:
            return l2_deg(error_deg, times, *window_s)
        except ValueError:
            return None

    return {
        "l2_0_5_deg": maybe(TRANSIENT_WINDOW_S),
        "l2_4_5_deg": maybe(STATIONARY_WINDOW_S),
        "steady_error_deg": [float(v) for v in steady_error_deg(error_deg, times)],
    }


def improvement_pct(value, baseline):
    """Table VI's "difference": 100 (L²_baseline − L²) / L²_baseline [%]; None without a baseline."""
    return None if not baseline else 100.0 * (baseline - value) / baseline


def relative_pct(value, reference):
    """How far ``value`` lies from ``reference``: 100 (value / reference − 1) [%]; None without a reference
    (None or 0), e.g. an emulated index against the paper's."""
    return None if not reference else 100.0 * (value / reference - 1.0)


# --------------------------------------------------------------------------------------
# The step response and the torques
# --------------------------------------------------------------------------------------


def settling_time_s(t_s, q_deg, q_final_deg) -> list:
    """Per joint, the time from t_0 after which q stays within the settling band of its final value.

    The band is ±max(SETTLING_BAND·|step|, SETTLING_FLOOR_DEG), step = q_final − q(t_0).
    ``t_s`` (N,), ``q_deg`` (N, n), ``q_final_deg`` (n,). Returns n floats [s], 0 if q
    never leaves the band, None if it is outside at the last sample (not settled).
    """
    out = []
    for j in range(q_deg.shape[1]):
        step = q_final_deg[j] - q_deg[0, j]
        band = max(SETTLING_BAND * abs(step), SETTLING_FLOOR_DEG)
        outside = np.flatnonzero(np.abs(q_deg[:, j] - q_final_deg[j]) > band)
        if not len(outside):
            out.append(0.0)
        elif outside[-1] == len(t_s) - 1:
            out.append(None)
        else:
            out.append(float(t_s[outside[-1] + 1] - t_s[0]))
    return out


def overshoot(q_deg, q_final_deg, q_target_deg, head) -> tuple[list, list]:
    """(overshoot [% of the step] per joint, overshoot past the target [deg] per joint).

    The first: how far q goes past its final value (in the step's direction) over the
    samples ``head`` (a boolean mask (N,), the samples before the tail that defines
    q_final; all samples if it is empty), in % of the step q_final − q(t_0) (0 for a
    step under 1e-9 deg). The second: how far q goes past q_target, in the direction of
    q_target − q(t_0), over all samples. ``q_deg`` (N, n); 0 where it does not.
    """
    pct, deg = [], []
    before = q_deg[head] if head.any() else q_deg
    for j in range(q_deg.shape[1]):
        step = q_final_deg[j] - q_deg[0, j]
        direction = 1.0 if step >= 0 else -1.0
        past_final = float(np.max(direction * (before[:, j] - q_final_deg[j])))
        pct.append(max(0.0, past_final) / abs(step) * 100.0 if abs(step) > 1e-9 else 0.0)
        to_target = 1.0 if q_target_deg[j] - q_deg[0, j] >= 0 else -1.0
        deg.append(max(0.0, float(np.max(to_target * (q_deg[:, j] - q_target_deg[j])))))
    return pct, deg


def peak_torque_nm(tau_nm) -> np.ndarray:
    """max |τ| per joint over the samples (N, n) with a finite torque, shape (n,) [N·m] (NaN: none)."""
    tau = np.asarray(tau_nm, dtype=float)
    finite = np.isfinite(tau)
    if not finite.any():
        return np.full(tau.shape[1], np.nan)
    return np.nanmax(np.abs(np.where(finite, tau, np.nan)), axis=0)


def saturation_fraction(tau_nm, limit_nm) -> np.ndarray:
    """The fraction of samples (N, n) with |τ| ≥ limit·(1 − SATURATION_TOL), per joint, shape (n,)."""
    tau = np.asarray(tau_nm, dtype=float)
    limits = np.asarray(limit_nm, dtype=float)
    return np.where(np.isfinite(tau), np.abs(tau) >= limits * (1 - SATURATION_TOL), False).mean(axis=0)


def raw_limit_fraction(tau_raw_nm, limit_nm) -> np.ndarray:
    """The fraction of samples (N, n) whose raw command reaches the limit, |τ_raw| ≥ limit
    (no tolerance; NaN counts as not reaching it), per joint, shape (n,).

    Not :func:`saturation_fraction`: that one reads the saturated (applied) torque, which
    sits at the limit to float noise, hence its tolerance; this one reads the command
    before saturation (``rig sweep``'s ``sat_frac``).
    """
    tau = np.asarray(tau_raw_nm, dtype=float)
    return (np.abs(tau) >= np.asarray(limit_nm, dtype=float)).mean(axis=0)


# --------------------------------------------------------------------------------------
# The rig's timing and its estimator
# --------------------------------------------------------------------------------------


def period_stats_ms(times_ns) -> dict | None:
    """Statistics of the periods between successive times (M,) [ns], in ms; None under 2 times."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if len(times_ns) < 2:
        return None
    d = np.diff(times_ns) / 1e6
    return {
        "mean_ms": float(d.mean()),
        "std_ms": float(d.std()),
        "min_ms": float(d.min()),
        "max_ms": float(d.max()),
        "p50_ms": float(np.percentile(d, 50)),
        "p99_ms": float(np.percentile(d, 99)),
        "count": len(d),
    }


def error_stats(diff) -> dict:
    """rms, max |·| and mean per column of paired differences (P, n), e.g. estimated − true velocity."""
    diff = np.asarray(diff, dtype=float)
    return {
        "rms": np.sqrt(np.mean(diff**2, axis=0)),
        "max_abs": np.max(np.abs(diff), axis=0),
        "mean": diff.mean(axis=0),
    }
