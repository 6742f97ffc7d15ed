"""``--save-bags best:K``: the best points re-run in this process and written as bags."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from rig.studies.sweep.expand import expand
from rig.studies.sweep.pareto import best, group_label, point_stats
from rig.studies.sweep.run import measure, result_of
from rig.studies.sweep.spec import Spec


def save_bags(out: Path, rows, spec: Spec, k: int, file=None) -> list:
    """Bags of the best ``k`` points of each group (their first seed), re-run in this process.

    Each goes to ``out/bags/best<rank>_<experiment>_<law>_p<point>_s<seed>``; a re-run whose
    L² 0–5 s differs from the table's is noted on ``file`` (stdout). Returns the bags' paths.
    """
    file = file or sys.stdout
    runs = {r["run_key"]: r for r in expand(spec)}
    by_point = {}
    for r in rows:
        if r.get("run_id") is not None:
            by_point.setdefault((group_label(r), r["law"], r["point"]), []).append(r)
    written = []
    for label, g in best(point_stats(rows, spec), spec.objective, k).items():
        for rank, s in enumerate(g["best"], 1):
            row = min(by_point[(label, s["law"], s["point"])], key=lambda r: r["seed"])
            run = runs.get(row["run_key"])
            if run is None:
                continue
            result = result_of(run)
            again = measure(result, spec.robot)
            if again["l2_0_5_deg"] != row["l2_0_5_deg"]:
                print(
                    f"note: run {row['run_id']} re-ran to L2 0-5 s {again['l2_0_5_deg']} (table: {row['l2_0_5_deg']})",
                    file=file,
                )
            path = out / "bags" / f"best{rank}_{row['experiment']}_{row['law']}_p{row['point']}_s{row['seed']}"
            if path.exists():
                shutil.rmtree(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            written.append(result.to_bag(path))
    return written
