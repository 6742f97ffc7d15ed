"""One run of a sweep: a run dict → the engine's result → one table row.

Every run goes through :func:`run_one` (a run dict → a row; it never raises), whose engine
call is :func:`result_of`; workers execute :func:`run_chunk`. A faster engine (e.g. one
that runs a whole chunk at once) replaces :func:`run_chunk` or :func:`result_of` and
nothing else.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import replace

import numpy as np

from rig.analysis import metrics
from rig.engines.batch import run_experiment

#: The indices a run measures: the columns a spec may rank by and plot.
INDEX_COLUMNS = ("l2_0_5_deg", "l2_4_5_deg")
#: A run's status: ok; diverged (left its joint travel); nan (non-finite state); error (the engine raised).
STATUSES = ("ok", "diverged", "nan", "error")
#: Per-joint measured columns: steady error [deg], peak applied torque [N·m], saturated fraction.
JOINT_COLUMNS = ("steady_error_deg", "peak_tau_nm", "sat_frac")


def experiment_of(run):
    """The Experiment a run describes (law, target, gains and friction scale applied)."""
    exp = run["exp"].with_controller(**run["controller"])
    if run["friction_scale"] != exp.plant["friction_scale"]:
        exp = replace(exp, plant={**exp.plant, "friction_scale": run["friction_scale"]})
    return exp


def result_of(run):
    """The engine call: a run dict → :class:`rig.engines.batch.Result` (used for rows and for bags)."""
    return run_experiment(
        experiment_of(run),
        duration_s=run["duration_s"],
        seed=run["seed"],
        influences=run["influences"] or None,
        plant_overrides=run["overrides"],
        substeps=run["substeps"],
    )


def _row_head(run) -> dict:
    row = {
        "run_id": run["run_id"],
        "run_key": run["run_key"],
        "point": run["point"],
        "experiment": run["experiment"],
        "law": run["law"],
        "seed": run["seed"],
    }
    for j, v in enumerate(run["controller"]["target_deg"]):
        row[f"target_deg[{j}]"] = v
    row.update(run["values"])
    return row


def measure(result, robot) -> dict:
    """Status and indices of one :class:`rig.engines.batch.Result` (a row's measured part).

    Parameters
    ----------
    result : rig.engines.batch.Result
        Arrays of shape (N, n): ``q``, ``qd`` [rad, rad/s], ``tau_raw``, ``tau_applied`` [N·m].
    robot : dict
        The robot file: joint travel [deg], torque limits [N·m].

    Returns
    -------
    dict
        ``status``, ``message``, the :data:`INDEX_COLUMNS` [deg] and, per joint j,
        ``steady_error_deg[j]``, ``peak_tau_nm[j]`` = max |τ_applied,j|
        (:func:`rig.analysis.metrics.peak_torque_nm`), ``sat_frac[j]`` = the fraction of samples
        with |τ_raw,j| ≥ τ_max,j (:func:`rig.analysis.metrics.raw_limit_fraction`).
    """
    n = len(robot["joint_names"])
    arrays = (result.q, result.qd, result.tau_applied, result.q_final, result.qd_final)
    if not all(np.isfinite(a).all() for a in arrays):
        return _not_finite(result, n)
    out = {"status": "ok", "message": None}
    deg = np.degrees(np.vstack([result.q, result.q_final[None, :]]))
    lo, hi = np.asarray(robot["position_min_deg"]), np.asarray(robot["position_max_deg"])
    outside = (deg < lo - 1e-9) | (deg > hi + 1e-9)
    if outside.any():
        k, j = map(int, np.argwhere(outside)[0])
        far = deg[:, j][np.argmax(np.abs(deg[:, j]))]
        out.update(
            status="diverged",
            message=f"{robot['joint_names'][j]} left its travel [{lo[j]:g}, {hi[j]:g}] deg at "
            f"t = {k * result.period_s:.3f} s (reached {far:.1f} deg)",
        )
    idx = result.indices()
    out.update({c: idx[c] for c in INDEX_COLUMNS})
    per_joint = (
        idx["steady_error_deg"],
        metrics.peak_torque_nm(result.tau_applied),
        metrics.raw_limit_fraction(result.tau_raw, robot["torque_limit_nm"]),
    )
    for j in range(n):
        for name, values in zip(JOINT_COLUMNS, per_joint, strict=True):
            out[f"{name}[{j}]"] = float(values[j])
    return out


def _not_finite(result, n) -> dict:
    """The row part of a run whose state went non-finite: status nan, from when, no indices."""
    bad = ~(np.isfinite(result.q).all(axis=1) & np.isfinite(result.qd).all(axis=1))
    k = int(np.argmax(bad)) if bad.any() else len(result.t)
    out = {"status": "nan", "message": f"non-finite state from t = {k * result.period_s:.4f} s"}
    out.update({c: None for c in INDEX_COLUMNS})
    for j in range(n):
        for name in JOINT_COLUMNS:
            out[f"{name}[{j}]"] = None
    return out


def one_line(exc) -> str:
    """An exception as one line, ``Type: text`` (at most 300 characters)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{type(exc).__name__}: {text}"[:300]


def run_one(run) -> dict:
    """One run → one table row. Never raises: an engine failure is a row with status ``error``."""
    t0 = time.perf_counter()
    row = _row_head(run)
    try:
        result = result_of(run)
        row.update(measure(result, run["exp"].robot))
        row["gains"] = json.dumps(result.gains, separators=(",", ":"))
    except Exception as exc:
        row.update(status="error", message=one_line(exc))
        row["gains"] = None
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def run_chunk(runs) -> list:
    """What a worker executes: a chunk of runs → their rows (the place to swap in a batched engine)."""
    return [run_one(r) for r in runs]
