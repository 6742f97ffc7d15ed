"""What a sweep found: the points' mean indices, the best points, the Pareto front.

A point's statistics are the mean over its seeds of the :data:`INDEX_COLUMNS`, only when
every seed's run is ``ok``; "better" is lower (the indices are L² norms of the error).
"""

from __future__ import annotations

from rig.studies.sweep.run import INDEX_COLUMNS
from rig.studies.sweep.spec import Spec


def group_label(row) -> str:
    """A row's case, ``<experiment> [<target deg>, ...]``."""
    n = sum(1 for k in row if k.startswith("target_deg["))
    target = ", ".join(f"{row['target_deg[' + str(j) + ']']:g}" for j in range(n))
    return f"{row['experiment']} [{target}]"


def point_stats(rows, spec: Spec) -> list:
    """One entry per (case, point): the mean indices over its seeds (only runs with status ok)."""
    groups = {}
    for r in rows:
        if r.get("run_id") is None:
            continue
        key = (group_label(r), r["law"], r["point"])
        groups.setdefault(key, []).append(r)
    out = []
    for (label, law, point), rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok"]
        entry = {
            "group": label,
            "law": law,
            "point": point,
            "runs": len(rs),
            "ok": len(ok),
            "values": {p.name: rs[0].get(p.name) for p in spec.parameters},
            "gains": rs[0].get("gains"),
        }
        for c in INDEX_COLUMNS:
            vals = [r[c] for r in ok if r[c] is not None]
            entry[c] = sum(vals) / len(vals) if vals and len(ok) == len(rs) else None
        out.append(entry)
    return out


def best(stats, objective, k) -> dict:
    """The best ``k`` points of each group by ``objective`` (points with every seed ok), with the baselines."""
    out = {}
    for s in stats:
        out.setdefault(s["group"], {"best": [], "baseline": []})
        if s["point"] < 0:
            out[s["group"]]["baseline"].append(s)
        elif s[objective] is not None:
            out[s["group"]]["best"].append(s)
    for g in out.values():
        g["best"].sort(key=lambda s: s[objective])
        g["best"] = g["best"][:k]
    return out


def pareto(stats) -> list:
    """The points of ``stats`` that no other point beats in both L² 0–5 s and L² 4–5 s."""
    pts = [s for s in stats if s["l2_0_5_deg"] is not None and s["l2_4_5_deg"] is not None]
    pts.sort(key=lambda s: (s["l2_0_5_deg"], s["l2_4_5_deg"]))
    front, best_st = [], float("inf")
    for s in pts:
        if s["l2_4_5_deg"] < best_st:
            front.append(s)
            best_st = s["l2_4_5_deg"]
    return front


def dominates(s, base) -> bool:
    """True when point ``s`` is better than ``base`` in both L² 0–5 s and L² 4–5 s."""
    return all(s[c] is not None and base[c] is not None and s[c] < base[c] for c in INDEX_COLUMNS)
