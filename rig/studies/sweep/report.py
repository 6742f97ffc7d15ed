"""The printout of a sweep: counts, per target the baselines and the best points, the failures."""

from __future__ import annotations

import sys

from rig.analysis.metrics import relative_pct
from rig.studies.sweep.execute import Outcome
from rig.studies.sweep.pareto import best, dominates, point_stats
from rig.studies.sweep.spec import Spec


def report(outcome: Outcome, spec: Spec, file=None) -> None:
    """Print what the sweep ran and found (``docs/sweeps.md``: the printout) to ``file`` (stdout)."""
    file = file or sys.stdout
    rows = outcome.rows
    counts = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    rate = outcome.ran / outcome.wall_s if outcome.wall_s > 0 and outcome.ran else 0.0
    print(
        f"{spec.name}: {outcome.total} runs in the spec; {outcome.ran} run now on {outcome.pool} "
        f"in {outcome.wall_s:.1f} s ({rate:.2f} runs/s), {outcome.skipped} found in the output; "
        + ", ".join(f"{v} {k}" for k, v in counts.items()),
        file=file,
    )
    done = len([r for r in rows if r.get("run_id") is not None])
    if outcome.interrupted or done < outcome.total:
        print(f"{outcome.total - done} runs not done yet: rig sweep ... --resume continues", file=file)
    stats = point_stats(rows, spec)
    for label, g in best(stats, spec.objective, spec.best).items():
        _group(label, g, [s for s in stats if s["group"] == label], spec, file)
    for r in [r for r in rows if r["status"] != "ok"][:5]:
        print(
            f"  run {r['run_id']} ({r['law']}, point {r['point']}, seed {r['seed']}): {r['status']}: {r['message']}",
            file=file,
        )


def _group(label, g, stats, spec: Spec, file) -> None:
    """One target's lines: its baselines, its best points (``*``: beats its baseline on both), the count."""
    obj = spec.objective
    print(f"\n{label}: best {len(g['best'])} by {obj} (mean over {len(spec.seeds)} seed(s))", file=file)
    for s in g["baseline"]:
        print(f"  baseline {s['law']:4s}  {_indices(s)}  (the experiment file's gains)", file=file)
    for i, s in enumerate(g["best"], 1):
        base = next((b for b in g["baseline"] if b["law"] == s["law"]), None)
        rel = ""
        if base and base[obj]:
            rel = f"  ({relative_pct(s[obj], base[obj]):+.1f}% vs baseline {s['law']})"
        mark = "*" if base and dominates(s, base) else " "
        print(
            f"  {i:2d}.{mark}{s['law']:4s}  {_indices(s)}  point {s['point']}: {_fmt_values(s['values'])}{rel}",
            file=file,
        )
    for b in g["baseline"]:
        pts = [s for s in stats if s["law"] == b["law"] and s["point"] >= 0]
        if pts and b["l2_4_5_deg"] is not None:
            k = sum(dominates(s, b) for s in pts)
            print(
                f"  {k} of {len(pts)} {b['law']} points (*) beat its baseline on both L2 0-5 s and L2 4-5 s", file=file
            )


def _indices(s) -> str:
    return f"L2 0-5 s {_opt(s['l2_0_5_deg'])}  L2 4-5 s {_opt(s['l2_4_5_deg'])}"


def _fmt_values(values) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in values.items() if v is not None) or "-"


def _opt(v, d=3):
    return "   -   " if v is None else f"{v:7.{d}f}"
