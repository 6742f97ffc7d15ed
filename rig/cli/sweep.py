"""``rig sweep SPEC.yaml``: the command line of :mod:`rig.studies.sweep`.

The sweep package (numba, pyarrow) is imported when the command runs, not when ``rig
--help`` builds its parsers.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path


def _save_bags_arg(text):
    m = re.fullmatch(r"best:(\d+)", text)
    if not m or int(m.group(1)) < 1:
        raise argparse.ArgumentTypeError(f"expected best:K with K >= 1, got {text!r}")
    return int(m.group(1))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="gain sweeps and Monte Carlo studies: many batch runs in parallel, a table, the best",
        description="Expand SPEC.yaml (experiments x targets x laws x varied parameters x seeds; "
        "docs/sweeps.md) into batch-engine runs, run them on every local core, a local Dask "
        "cluster or an existing one, and write OUT/results.parquet with one row per run.",
    )
    p.add_argument("spec", type=Path, metavar="SPEC.yaml")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: sweeps/<spec name>)")
    p.add_argument(
        "--workers", type=int, metavar="N", help="worker processes (default: every core; 0: run in this process)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler to submit the runs to (tcp://host:8786), or 'local' for a LocalCluster "
        "of --workers processes",
    )
    p.add_argument("--resume", action="store_true", help="skip the runs already in the output")
    p.add_argument("--limit", type=int, metavar="N", help="run at most N new runs, then stop (--resume goes on)")
    p.add_argument("--chunk", type=int, metavar="N", help="runs per task (default: adaptive, ~2 s per task)")
    p.add_argument("--csv", action="store_true", help="also write OUT/results.csv")
    p.add_argument("--plots", action="store_true", help="write OUT/heatmap_<index>.png and OUT/pareto.png")
    p.add_argument(
        "--save-bags",
        type=_save_bags_arg,
        metavar="best:K",
        help="write bags of the best K points of each target into OUT/bags/",
    )
    p.add_argument("--best", type=int, metavar="K", help="how many of the best to print (default: the spec's, 5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def _refused(args) -> str | None:
    """Why the options exclude each other, or None."""
    if args.best is not None and args.best < 1:
        return "--best must be >= 1"
    if args.workers is not None and args.workers < 0:
        return "--workers must be >= 0"
    if args.scheduler and args.workers == 0:
        return "--workers 0 (this process) and --scheduler exclude each other"
    return None


def cmd_sweep(args) -> int:
    from rig.studies import sweep as sw

    spec = sw.load_spec(args.spec)
    problem = _refused(args)
    if problem:
        print(f"rig: error: {problem}", file=sys.stderr)
        return 2
    if args.best is not None:
        spec.best = args.best
    out = args.out or Path("sweeps") / spec.name
    try:
        outcome = sw.sweep(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            limit=args.limit,
            chunk=args.chunk,
            progress=not args.quiet,
        )
    except RuntimeError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    written = [out / sw.RESULTS]
    if args.csv:
        sw.write_csv(outcome.rows, sw.columns(spec), out / "results.csv")
        written.append(out / "results.csv")
    sw.report(outcome, spec)
    if args.plots:
        written += sw.write_plots(out, outcome.rows, spec)
    if args.save_bags:
        written += [Path(b) for b in sw.save_bags(out, outcome.rows, spec, args.save_bags)]
    print("\nwrote " + ", ".join(str(w) for w in written))
    return 130 if outcome.interrupted else 0
