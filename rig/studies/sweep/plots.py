"""``--plots``: heatmaps of an index over two varied parameters, and the Pareto front.

``heatmap_<index>.png``: one panel per (target, law), the index over the spec's two
``plots.heatmap`` parameters (a grid: the best over the other parameters; random points:
a scatter). ``pareto.png``: transient (L² 0–5 s) against stationary (L² 4–5 s) index of
every point, the front and the baseline per law. matplotlib is imported only here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.studies.sweep.pareto import pareto, point_stats
from rig.studies.sweep.spec import Spec


def write_plots(out: Path, rows, spec: Spec) -> list:
    """``heatmap_<index>.png`` (an index over two varied parameters, best over the others) and
    ``pareto.png`` (transient vs stationary L², the front drawn) in ``out``; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    stats = point_stats(rows, spec)
    groups = list(dict.fromkeys(s["group"] for s in stats))  # in run order
    laws = list(dict.fromkeys(s["law"] for s in stats))
    files = []
    if spec.heatmap and groups:
        for idx in spec.plot_index:
            fig, axes = plt.subplots(
                len(groups), len(laws), figsize=(5.0 * len(laws), 4.2 * len(groups)), squeeze=False
            )
            for ax, (group, law) in zip(axes.flat, [(g, law) for g in groups for law in laws], strict=True):
                _heatmap_panel(fig, ax, stats, spec, idx, group, law)
            files.append(_save(plt, fig, out / f"heatmap_{idx}.png"))
    if groups and any(s["l2_4_5_deg"] is not None for s in stats):
        fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4.4), squeeze=False)
        for ax, group in zip(axes[0], groups, strict=True):
            for i, law in enumerate(laws):
                _pareto_law(ax, [s for s in stats if s["group"] == group and s["law"] == law], law, f"C{i}")
            ax.set_yscale("log")
            ax.set_xlabel("L2 0-5 s [deg] (transient)")
            ax.set_ylabel("L2 4-5 s [deg] (stationary)")
            ax.set_title(f"{group}: transient vs stationary", fontsize=9)
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=7)
        files.append(_save(plt, fig, out / "pareto.png"))
    return files


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heatmap_panel(fig, ax, stats, spec: Spec, idx: str, group: str, law: str) -> None:
    """One (target, law) panel of index ``idx``: a grid image or a scatter, its colour bar, the baseline."""
    x, y = spec.heatmap
    pars = {p.name: p for p in spec.parameters}
    mine = [s for s in stats if s["group"] == group and s["law"] == law]
    ok = [s for s in mine if s["point"] >= 0 and s[idx] is not None]
    base = next((s for s in mine if s["point"] < 0), None)
    title = f"{group} {law.upper()}"
    if spec.sample == "grid":
        im = _grid_image(ax, ok, idx, pars[x].grid(), pars[y].grid(), x, y)
        if any(len(p.grid()) > 1 for p in spec.parameters if p.name not in (x, y)):
            title += " (best over the others)"
        if len(spec.seeds) > 1:
            title += f", mean of {len(spec.seeds)} seeds"
    else:
        vals = np.array([s[idx] for s in ok])
        im = ax.scatter(
            [s["values"][x] for s in ok], [s["values"][y] for s in ok], c=vals, s=14, cmap="viridis_r", norm=_norm(vals)
        )
        for p, setter in ((pars[x], ax.set_xscale), (pars[y], ax.set_yscale)):
            if p.kind in ("logspace", "loguniform"):
                setter("log")
    if base and base[idx] is not None:
        title += f"\nbaseline {base[idx]:.3g}"
    fig.colorbar(im, ax=ax, label=idx.replace("_deg", " [deg]").replace("l2_", "L2 ").replace("_", "-"))
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title, fontsize=9)


def _grid_image(ax, ok, idx: str, xs: list, ys: list, x: str, y: str):
    """The grid of index ``idx`` over ``xs`` × ``ys`` (the lowest where other parameters vary), labelled
    cell by cell when it has at most 64 cells; returns the image."""
    grid = np.full((len(ys), len(xs)), np.nan)
    for s in ok:
        i, j = ys.index(s["values"][y]), xs.index(s["values"][x])
        grid[i, j] = s[idx] if np.isnan(grid[i, j]) else min(grid[i, j], s[idx])
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r", norm=_norm(grid[np.isfinite(grid)]))
    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys])
    if grid.size <= 64:
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(grid[i, j]):
                    light = im.norm(grid[i, j]) > 0.5  # viridis_r: high values are dark
                    ax.text(
                        j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w" if light else "k"
                    )
    return im


def _pareto_law(ax, stats, law: str, color: str) -> None:
    """One law's points of one target, its Pareto front and its baseline (a star)."""
    pts = [s for s in stats if s["point"] >= 0 and s["l2_4_5_deg"] is not None and s["l2_0_5_deg"] is not None]
    if pts:
        ax.scatter(
            [s["l2_0_5_deg"] for s in pts],
            [s["l2_4_5_deg"] for s in pts],
            s=10,
            alpha=0.45,
            color=color,
            label=law.upper(),
        )
        front = pareto(pts)
        ax.plot(
            [s["l2_0_5_deg"] for s in front],
            [s["l2_4_5_deg"] for s in front],
            "-o",
            ms=4,
            color=color,
            label=f"{law.upper()} Pareto front",
        )
    for b in (s for s in stats if s["point"] < 0):
        if b["l2_4_5_deg"] is not None:
            ax.scatter(
                [b["l2_0_5_deg"]],
                [b["l2_4_5_deg"]],
                marker="*",
                s=180,
                color=color,
                edgecolor="k",
                label=f"{law.upper()} baseline (the file's gains)",
                zorder=5,
            )


def _norm(values):
    """A log colour scale where the values span more than a decade, else linear."""
    from matplotlib.colors import LogNorm, Normalize

    if not len(values):
        return None
    lo, hi = float(min(values)), float(max(values))
    if lo > 0 and hi / lo > 10:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1e-12)
