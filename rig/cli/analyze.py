"""``rig analyze BAG`` and ``rig compare BAG…``: the paper's indices, figures and tables of runs, from their bags."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from rig.analysis import metrics
from rig.analysis.plots import write_plots
from rig.analysis.report import compare, format_compare, format_report, write_csv
from rig.analysis.run import load_run
from rig.analysis.summary import analyze_run, with_anomalies
from rig.base import contract
from rig.base.errors import BagError, ConfigError


def _json_default(o):
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _error(exc) -> int:
    print(f"rig: error: {exc}", file=sys.stderr)
    return 2


def cmd_analyze(args) -> int:
    try:
        run = load_run(args.bag, args.controller, args.robot)
        result = with_anomalies(analyze_run(run, args.window, args.rule), run)
        files = []
        if args.csv:
            write_csv(run, args.csv, args.window)
            files.append(str(args.csv))
        if args.plots:
            files += write_plots(run, result, args.plots)
    except (BagError, ConfigError, OSError) as exc:
        return _error(exc)
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        print(format_report(result))
        for f in files:
            print(f"wrote {f}")
    return 0


def cmd_compare(args) -> int:
    try:
        table = compare(args.bags, args.baseline, args.rule, args.controller)
    except (BagError, ConfigError, OSError) as exc:
        return _error(exc)
    print(json.dumps(table, default=_json_default) if args.json else format_compare(table))
    return 0


def _common(p) -> None:
    p.add_argument(
        "--controller",
        metavar="NODE",
        help=f"the controller to analyse (default: the only one, or /{contract.CONTROLLER_NODE})",
    )
    p.add_argument(
        "--rule",
        choices=metrics.RULES,
        default=metrics.RIEMANN,
        help="the mean over a window: riemann (default: the sample mean over t0 ≤ t_k < t1, as every "
        "summary computes it) or trapezoid (the integral of the interpolated samples; the default "
        "until 2026-12-15, about 0.2 %% below riemann's L² on a step run)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze",
        help="the paper's indices and plots of a run, from its bag",
        description="L²[q̃], steady error, settling, overshoot, torques, saturation, "
        "sample periods, velocity error and controller switches of a run, "
        "from its bag alone.",
    )
    p.add_argument("bag", help="bag directory (rosbag2, MCAP storage) or .mcap file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--csv", metavar="FILE", help="write a tidy time series (one row per sample and joint)")
    p.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"), help="analyse only T0 ≤ t ≤ T1 [s]")
    p.add_argument("--robot", help="robot file name (default: from the joint names)")
    _common(p)
    p.set_defaults(func=cmd_analyze)

    c = subparsers.add_parser(
        "compare",
        help="a Table-VI-style comparison of runs",
        description="One row per bag: law, target, L² of the run and of its last second, "
        "improvement in % over the baseline (default: the first bag).",
    )
    c.add_argument("bags", nargs="+", metavar="BAG")
    c.add_argument("--baseline", metavar="BAG", help="the bag the others are compared with (default: the first)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    _common(c)
    c.set_defaults(func=cmd_compare)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m rig.cli.analyze")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
