"""PNG figures of a run like the paper's: position errors, applied torques, the performance index.

matplotlib (Agg) is imported inside :func:`write_plots` only: the analysis imports without it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.analysis.metrics import in_interval
from rig.analysis.report import fmt_list
from rig.analysis.run import Run

DPI = 110


def _error_axis(ax, t, error_deg, j: int, name: str, info: dict) -> None:
    ax.plot(t, error_deg[:, j], lw=1.2)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_ylabel(f"q̃{j + 1} [deg]")
    ax.text(
        0.99,
        0.92,
        f"{name}: steady {info['steady_error_deg'][j]:.4g} deg",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=8,
    )


def _torque_axis(ax, t, tau_nm, j: int, name: str, info: dict, limit_nm: float) -> None:
    ax.plot(t, tau_nm[:, j], lw=1.0, color="C3")
    for sign in (1, -1):
        ax.axhline(sign * limit_nm, color="0.5", lw=0.8, ls="--")
    ax.set_ylabel(f"τ{j + 1} [N·m]")
    ax.text(
        0.99,
        0.92,
        f"{name}: peak {info['peak_torque_nm'][j]:.3g} N·m, saturated {100 * info['saturation_fraction'][j]:.1f} %",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=8,
    )


def _mark_switches(axes, switches) -> None:
    for ax in axes[:, 0]:
        for sw in switches:
            ax.axvline(sw["t_s"], color="C2", lw=0.9, ls=":")
    for sw in switches:
        axes[0, 0].annotate(
            f"{sw['from']}→{sw['to']}",
            (sw["t_s"], 1.0),
            xycoords=("data", "axes fraction"),
            ha="left",
            va="bottom",
            fontsize=7,
            color="C2",
        )


def _series_figures(plt, run: Run, mask, info: dict, title: str, path_stem: Path, switches=()) -> list:
    """``<stem>_errors.png`` and ``<stem>_torques.png``: one panel per joint over the samples ``mask``."""
    t, n = run.t[mask], len(run.joint_names)
    error, tau = run.error_deg[mask], run.tau[mask]
    files = []
    for kind, heading in (("errors", "Position errors"), ("torques", "Applied torques")):
        fig, axes = plt.subplots(n, 1, sharex=True, figsize=(8, 2.2 * n + 0.6), squeeze=False)
        for j, name in enumerate(run.joint_names):
            if kind == "errors":
                _error_axis(axes[j, 0], t, error, j, name, info)
            else:
                _torque_axis(axes[j, 0], t, tau, j, name, info, run.robot["torque_limit_nm"][j])
            axes[j, 0].grid(alpha=0.3)
        _mark_switches(axes, switches)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"{heading}\n{title}", fontsize=9)
        fig.tight_layout()
        path = Path(f"{path_stem}_{kind}.png")
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        files.append(str(path))
    return files


def _index_bars(plt, run: Run, result: dict, path: Path) -> str:
    """Bars of L² over the run (and each segment, if several) and over its last second."""
    segs = [s for s in result["segments"] if "l2_deg" in s]
    several = len(segs) > 1
    labels = ["run"] + ([f"{s['index']}: {s['law']}" for s in segs] if several else [])
    panels = [("l2_deg", "L²[q̃] over the run/segment"), ("l2_last_1s_deg", "L²[q̃] over its last 1 s")]
    fig, axes = plt.subplots(1, 2, figsize=(max(6.5, 1.6 * len(labels) + 4), 3.6))
    x = np.arange(len(labels))
    for ax, (key, title) in zip(axes, panels):
        values = [result[key]] + ([s[key] for s in segs] if several else [])
        bars = ax.bar(x, values, 0.6, color=["C0"] + ["C1"] * (len(values) - 1))
        for bar in bars:
            ax.annotate(
                f"{bar.get_height():.4g}",
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        ax.set_xticks(x, labels)
        ax.set_ylabel("[deg]")
        ax.set_title(title, fontsize=9)
        ax.margins(y=0.15)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"Performance index — {Path(run.path).name} ({result['law']})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)


def write_plots(run: Run, result: dict, out_dir) -> list[str]:
    """Write the figures of a run into ``out_dir``; returns the files written.

    Per segment (of at least 2 samples) its position errors and applied torques, one
    panel per joint (and the whole run's, with the switches marked, when the window
    holds several segments); a bar chart of the performance index. ``result`` is
    :func:`rig.analysis.summary.analyze_run`'s for ``run``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = Path(run.path).name
    inwin = in_interval(run.t, *result["window_s"])
    seg_ids = list(dict.fromkeys(int(s) for s in run.segment[inwin]))
    files = []
    if len(seg_ids) > 1:
        files += _series_figures(
            plt, run, inwin, result, f"{name} — whole run: {result['law']}", out_dir / "run", result["switches"]
        )
    for seg in result["segments"]:
        if seg.get("samples", 0) < 2:
            continue
        k = seg["index"]
        title = f"{name} — segment {k}: {seg['law']}, q_d = {fmt_list(seg['target_deg'], '{:g}')} deg"
        files += _series_figures(
            plt, run, (run.segment == seg_ids[k]) & inwin, seg, title, out_dir / f"segment{k}_{seg['law']}"
        )
    files.append(_index_bars(plt, run, result, out_dir / "performance_index.png"))
    return files
