"""The indices of a loaded run, over its window and each segment: ``rig analyze``'s numbers.

Every formula is :mod:`rig.analysis.metrics`'s (docs/model.md §2.4); this module only
chooses the samples. The keys of :func:`analyze_run`'s result, per run (the window)
and per segment:

- ``l2_deg``: L²[q̃] over the window [t_start, t_end) (q̃ = q_d − q of the true state,
  q_d the target in force at each sample); ``l2_last_1s_deg``: over its last second;
- ``steady_error_deg``: the mean q̃ over the last 0.1 s, per joint;
- ``settling_time_s``: per joint, the time from the start after which q stays within
  ±2 % of the step (from q at the start to its final value, the mean over the last
  0.1 s; at least ±0.01 deg); ``null`` if it has not settled before the end;
- ``overshoot_pct``: per joint, how far q goes past its final value before the last
  0.1 s, in % of the step; ``overshoot_deg``: how far past q_d, in degrees;
- ``peak_torque_nm``: max |applied torque| per joint; ``saturation_fraction``: the
  fraction of samples with |applied| ≥ limit·(1 − 1e-9), the robot file's limits;
- ``sample_period``: statistics of the actual period (ms) of the truth stamps and of
  the log times of the main topics;
- ``velocity_error``: the estimate against the truth, each estimate matched to the truth
  sample of the same encoder reading (:func:`rig.analysis.run.match_estimates`), in
  deg/s; ``matched`` of ``estimates`` (an estimate after a stall of the estimator, which
  divides several samples' motion by one period, is part of the error it measures).

A run of the batch engine written as a bag (``Result.to_bag``) gives the ``l2_deg`` of
its summary's ``l2_0_5_deg`` for a 5 s run, bit for bit: the same samples, the same function.
"""

from __future__ import annotations

import numpy as np

from rig.analysis.anomalies import anomalies
from rig.analysis.metrics import (
    LAST_S,
    RIEMANN,
    RULES,
    STEADY_TAIL_S,
    TIME_TOL_S,
    error_stats,
    in_interval,
    l2_deg,
    overshoot,
    peak_torque_nm,
    period_stats_ms,
    saturation_fraction,
    settling_time_s,
    steady_error_deg,
    tail_mean,
)
from rig.analysis.run import Run, load_run, match_estimates, same_settings
from rig.bags import open_bag
from rig.base import contract
from rig.base.errors import AnalysisError


def floats(values) -> list:
    """JSON-ready floats; None for None, NaN and ±inf."""
    return [None if v is None or not np.isfinite(v) else float(v) for v in values]


def window_indices(run: Run, sel: np.ndarray, rule: str = RIEMANN) -> dict:
    """The indices over the samples ``sel`` (a boolean mask (N,), contiguous in time, ≥ 2 samples)."""
    t, q, e, tau = run.t[sel], run.q_deg[sel], run.error_deg[sel], run.tau[sel]
    a, b = float(t[0]), float(t[-1])
    tail_a = max(a, b - STEADY_TAIL_S)
    q_final = tail_mean(q, t, STEADY_TAIL_S, rule)
    pct, deg = overshoot(q, q_final, run.qd_deg[sel][-1], t < tail_a - TIME_TOL_S)
    return {
        "t_start_s": a,
        "t_end_s": b,
        "samples": len(t),
        "l2_deg": l2_deg(e, t, a, b, rule),
        "l2_last_1s_deg": l2_deg(e, t, max(a, b - LAST_S), b, rule),
        "steady_error_deg": floats(steady_error_deg(e, t, STEADY_TAIL_S, rule)),
        "settling_time_s": settling_time_s(t, q, q_final),
        "overshoot_pct": floats(pct),
        "overshoot_deg": floats(deg),
        "peak_torque_nm": floats(peak_torque_nm(tau)),
        "saturation_fraction": floats(saturation_fraction(tau, run.robot["torque_limit_nm"])),
    }


def velocity_error(run: Run, a_s: float, b_s: float) -> dict | None:
    """Estimated − true velocity over the truth samples in [a, b] [deg/s]; None without matches."""
    idx_est, idx_true = match_estimates(run)
    inwin = in_interval(run.t[idx_true], a_s, b_s)
    idx_est, idx_true = idx_est[inwin], idx_true[inwin]
    if not len(idx_est):
        return None
    log_win = run.log_ns[in_interval(run.t, a_s, b_s)]
    est_in = (run.est_log_ns >= log_win[0]) & (run.est_log_ns <= log_win[-1])
    dv = error_stats(run.est_v_deg[idx_est] - run.v_deg[idx_true])
    dq = error_stats(run.est_q_deg[idx_est] - run.q_deg[idx_true])
    return {
        "matched": len(idx_est),
        "estimates": int(est_in.sum()),
        "rms_deg_s": floats(dv["rms"]),
        "max_abs_deg_s": floats(dv["max_abs"]),
        "mean_deg_s": floats(dv["mean"]),
        "position_max_abs_deg": floats(dq["max_abs"]),
    }


def sample_periods(run: Run, sel: np.ndarray) -> dict:
    """Period statistics [ms] of the truth sample times and of the main topics' log times in ``sel``."""
    stamps_ns = np.round(run.t[sel] * 1e9).astype(np.int64) + run.t0_stamp_ns
    out = {f"{contract.TRUE_JOINT_STATES} ({run.time_source})": period_stats_ms(stamps_ns)}
    lo_ns, hi_ns = run.log_ns[sel][0], run.log_ns[sel][-1]
    for topic, times in run.log_times.items():
        out[f"{topic} (log_time)"] = period_stats_ms(times[(times >= lo_ns) & (times <= hi_ns)])
    out["nominal_ms"] = run.robot["sample_period_s"] * 1e3
    return out


def law_label(settings: list) -> str:
    """The laws in force one after the other, e.g. ``he1→pd``."""
    laws = []
    for s in settings:
        if not laws or laws[-1] != s["law"]:
            laws.append(s["law"])
    return "→".join(laws)


def _changed(prev: dict, new: dict) -> list:
    """Which of law, target_deg, gains differ between two settings."""
    return [key for key in ("law", "target_deg", "gains") if not same_settings({key: prev[key]}, {key: new[key]})]


def segments_and_switches(run: Run, sel: np.ndarray, rule: str = RIEMANN) -> tuple[list, list]:
    """(segments, switches) of the samples ``sel``: the indices per segment, each switch's time and change."""
    idx = np.flatnonzero(sel)
    seg_ids = list(dict.fromkeys(int(s) for s in run.segment[idx]))
    segments, switches = [], []
    for k, sid in enumerate(seg_ids):
        m = np.zeros(len(run.t), dtype=bool)
        m[idx[run.segment[idx] == sid]] = True
        s = run.settings[sid]
        entry = {"index": k, "law": s["law"], "target_deg": floats(s["target_deg"]), "gains": s["gains"]}
        if m.sum() >= 2:
            entry.update(window_indices(run, m, rule))
        else:
            t1 = float(run.t[m][0])
            entry.update({"t_start_s": t1, "t_end_s": t1, "samples": int(m.sum())})
        if k:
            entry["start_sample"] = _sample_index(run, entry["t_start_s"])
        segments.append(entry)
        if k:
            prev = run.settings[seg_ids[k - 1]]
            switches.append(
                {
                    "t_s": entry["t_start_s"],
                    "sample": _sample_index(run, entry["t_start_s"]),
                    "from": prev["law"],
                    "to": s["law"],
                    "changed": _changed(prev, s),
                }
            )
    return segments, switches


def _sample_index(run: Run, t_s: float):
    """The plant's sample k at time ``t_s`` of the run (its stamp k·T), or None on a log-time axis."""
    if run.time_source != "header.stamp":
        return None
    return round((run.t0_stamp_ns + t_s * 1e9) / (run.robot["sample_period_s"] * 1e9))


def _window_mask(run: Run, window) -> np.ndarray:
    """The samples of ``window`` (T0, T1) [s] (all if None); AnalysisError under 2 samples."""
    if window is None:
        sel = np.ones(len(run.t), dtype=bool)
    else:
        w0, w1 = float(window[0]), float(window[1])
        if not w1 > w0:
            raise AnalysisError(f"empty window [{w0:g}, {w1:g}] s: the end must be after the start")
        sel = in_interval(run.t, w0, w1)
        if sel.sum() < 2:
            raise AnalysisError(
                f"window [{w0:g}, {w1:g}] s holds {int(sel.sum())} samples "
                f"(the run spans {run.t[0]:g} to {run.t[-1]:g} s)"
            )
    if sel.sum() < 2:
        raise AnalysisError(f"{run.path}: {contract.TRUE_JOINT_STATES} holds fewer than 2 samples after t = 0")
    return sel


def analyze_run(run: Run, window=None, rule: str = RIEMANN) -> dict:
    """The JSON-ready analysis of a loaded run over ``window`` (T0, T1) [s] (module docstring lists the keys)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}")
    sel = _window_mask(run, window)
    tw = run.t[sel]
    segments, switches = segments_and_switches(run, sel, rule)
    out = {
        "bag": run.path,
        "robot": run.robot["name"],
        "joints": run.joint_names,
        "controller": run.controller,
        "time_source": run.time_source,
        "rule": rule,
        "t0_stamp_ns": run.t0_stamp_ns,
        "law": law_label(segments),
        "target_deg": segments[-1]["target_deg"],
        "window_s": [float(tw[0]), float(tw[-1])],
        "duration_s": float(tw[-1] - tw[0]),
    }
    out.update(window_indices(run, sel, rule))
    out["torque_limit_nm"] = floats(run.robot["torque_limit_nm"])
    out["sample_period"] = sample_periods(run, sel)
    out["velocity_error"] = velocity_error(run, float(tw[0]), float(tw[-1]))
    out["switches"] = switches
    out["segments"] = segments
    out["topics"] = dict(sorted(run.topics.items()))
    return out


def analyze(path, window=None, controller=None, robot=None, rule: str = RIEMANN) -> dict:
    """:func:`rig.analysis.run.load_run` + :func:`analyze_run`, and the run's ``anomalies``
    (:func:`rig.analysis.anomalies.anomalies`: watchdog trips, dropped commands, extra writers)."""
    run = load_run(path, controller, robot)
    return with_anomalies(analyze_run(run, window, rule), run)


def with_anomalies(result: dict, run: Run) -> dict:
    """``result`` (of :func:`analyze_run`) with the ``anomalies`` of the run's bag added."""
    result["anomalies"] = anomalies(open_bag(run.path), run.controller, run.robot["torque_limit_nm"])
    return result
