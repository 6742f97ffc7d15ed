"""A run's analysis as text and tables: the report, the Table-VI-style comparison, the CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from rig.analysis.anomalies import anomaly_lines
from rig.analysis.metrics import RIEMANN, improvement_pct, in_interval
from rig.analysis.run import Run, match_estimates
from rig.analysis.summary import analyze
from rig.base import contract


def fmt_list(values, spec: str = "{:.4g}") -> str:
    """``[a, b, c]`` with each number formatted by ``spec`` and None as an em dash."""
    return "[" + ", ".join("—" if v is None else spec.format(v) for v in values) + "]"


def _period_lines(sample_period: dict) -> list:
    return [
        f"period {key}: mean {st['mean_ms']:.4f} ms, std {st['std_ms']:.4f}, "
        f"min {st['min_ms']:.3f}, max {st['max_ms']:.3f}, p99 {st['p99_ms']:.3f}"
        for key, st in sample_period.items()
        if isinstance(st, dict)
    ]


def _at_sample(switch: dict) -> str:
    return "" if switch.get("sample") is None else f" (sample {switch['sample']})"


def _from_sample(segment: dict) -> str:
    return "" if segment.get("start_sample") is None else f" from sample {segment['start_sample']}"


def _switch_and_segment_lines(r: dict) -> list:
    lines = []
    if r["switches"]:
        lines.append("switches:")
        lines += [
            f"  t = {s['t_s']:.4f} s{_at_sample(s)}  {s['from']} → {s['to']} ({', '.join(s['changed'])})"
            for s in r["switches"]
        ]
    if len(r["segments"]) > 1:
        lines.append("segments:")
        lines += [
            f"  {s['index']}: {s['law']:<6} {s['t_start_s']:8.4f} – {s['t_end_s']:8.4f} s"
            f"{_from_sample(s)}  "
            f"L² {s['l2_deg']:.4f} deg, last 1 s {s['l2_last_1s_deg']:.4f} deg, "
            f"steady {fmt_list(s['steady_error_deg'])} deg"
            for s in r["segments"]
            if "l2_deg" in s
        ]
    return lines


def format_report(r: dict) -> str:
    """The text of ``rig analyze`` for an :func:`rig.analysis.summary.analyze_run` result."""
    lines = [
        f"bag:               {r['bag']}",
        f"robot:             {r['robot']} ({', '.join(r['joints'])}), controller {r['controller']}",
        f"law:               {r['law']}   target {fmt_list(r['target_deg'], '{:g}')} deg",
        (
            f"window:            {r['window_s'][0]:.4f} – {r['window_s'][1]:.4f} s ({r['samples']} samples, "
            f"time from {r['time_source']})"
        ),
        f"L²[q̃]:             {r['l2_deg']:.4f} deg (run), {r['l2_last_1s_deg']:.4f} deg (last 1 s)",
        f"steady error:      {fmt_list(r['steady_error_deg'])} deg (mean over the last 0.1 s)",
        f"settling time:     {fmt_list(r['settling_time_s'])} s (±2 %)",
        f"overshoot:         {fmt_list(r['overshoot_pct'])} % of the step, {fmt_list(r['overshoot_deg'])} deg past q_d",
        f"peak torque:       {fmt_list(r['peak_torque_nm'])} N·m (limits {fmt_list(r['torque_limit_nm'], '{:g}')})",
        f"saturated:         {fmt_list([100 * v for v in r['saturation_fraction']], '{:.1f}')} % of samples",
    ]
    lines += _period_lines(r["sample_period"])
    ve = r["velocity_error"]
    if ve:
        lines.append(
            f"velocity error:    rms {fmt_list(ve['rms_deg_s'])} deg/s, max {fmt_list(ve['max_abs_deg_s'])} "
            f"({ve['matched']} estimates matched)"
        )
    else:
        lines.append(f"velocity error:    — (no {contract.JOINT_STATES} in the bag)")
    return "\n".join(lines + _switch_and_segment_lines(r) + anomaly_lines(r.get("anomalies") or {}))


def compare(paths, baseline=None, rule: str = RIEMANN, controller=None) -> dict:
    """A Table-VI-style comparison: one row per bag, improvement in % over the baseline's L².

    ``baseline`` (a bag, default the first of ``paths``) is added to the rows if it is not
    among them.
    """
    paths = list(paths)
    if baseline is not None and str(baseline) not in [str(p) for p in paths]:
        paths = [baseline, *paths]
    base_key = str(baseline) if baseline is not None else str(paths[0])
    results = {str(p): analyze(p, controller=controller, rule=rule) for p in paths}
    base = results[base_key]
    rows = []
    for p in paths:
        r = results[str(p)]
        rows.append(
            {
                "bag": str(p),
                "law": r["law"],
                "target_deg": r["target_deg"],
                "l2_deg": r["l2_deg"],
                "l2_last_1s_deg": r["l2_last_1s_deg"],
                "improvement_pct": improvement_pct(r["l2_deg"], base["l2_deg"]),
                "improvement_last_1s_pct": improvement_pct(r["l2_last_1s_deg"], base["l2_last_1s_deg"]),
                "steady_error_deg": r["steady_error_deg"],
                "duration_s": r["duration_s"],
                "baseline": str(p) == base_key,
            }
        )
    return {"baseline": base_key, "rule": rule, "rows": rows}


def _pct_cell(value, is_baseline: bool) -> str:
    return "baseline" if is_baseline else ("—" if value is None else f"{value:+.1f}")


def format_compare(table: dict) -> str:
    """The text of ``rig compare`` for a :func:`compare` table."""
    head = ["bag", "law", "target [deg]", "L² run [deg]", "L² last 1 s [deg]", "Δ run [%]", "Δ last 1 s [%]"]
    body = [
        [
            Path(r["bag"]).name,
            r["law"],
            fmt_list(r["target_deg"], "{:g}"),
            f"{r['l2_deg']:.4f}",
            f"{r['l2_last_1s_deg']:.4f}",
            _pct_cell(r["improvement_pct"], r["baseline"]),
            _pct_cell(r["improvement_last_1s_pct"], r["baseline"]),
        ]
        for r in table["rows"]
    ]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [line.format(*head), line.format(*["-" * w for w in widths])]
    lines += [line.format(*row) for row in body]
    lines.append("Δ: improvement over the baseline, 100·(L²_baseline − L²)/L²_baseline")
    return "\n".join(lines)


CSV_COLUMNS = [
    "t_s",
    "segment",
    "law",
    "joint",
    "q_deg",
    "q_d_deg",
    "error_deg",
    "velocity_deg_s",
    "velocity_est_deg_s",
    "torque_nm",
]


def _cell(value: float) -> str:
    return "" if not np.isfinite(value) else f"{value:.9g}"


def write_csv(run: Run, path, window=None) -> int:
    """A tidy time series (one row per sample and joint, :data:`CSV_COLUMNS`) of the samples
    in ``window`` (T0, T1) [s] (all if None); returns the number of rows."""
    sel = np.ones(len(run.t), dtype=bool)
    if window is not None:
        sel = in_interval(run.t, window[0], window[1])
    est_v = np.full_like(run.v_deg, np.nan)
    idx_est, idx_true = match_estimates(run)
    est_v[idx_true] = run.est_v_deg[idx_est]
    error = run.error_deg
    rows = 0
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for i in np.flatnonzero(sel):
            law = run.settings[run.segment[i]]["law"]
            for j, name in enumerate(run.joint_names):
                w.writerow(
                    [
                        f"{run.t[i]:.6f}",
                        int(run.segment[i]),
                        law,
                        name,
                        f"{run.q_deg[i, j]:.9g}",
                        f"{run.qd_deg[i, j]:.9g}",
                        f"{error[i, j]:.9g}",
                        f"{run.v_deg[i, j]:.9g}",
                        _cell(est_v[i, j]),
                        _cell(run.tau[i, j]),
                    ]
                )
                rows += 1
    return rows
