"""``rig calibrate``: fit the 3-DOF plant to paper 003's PD steady errors (rig/studies/calibrate.py fits)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rig.studies import calibrate


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="fit the 3-DOF plant's friction / gravity to paper 003's PD steady errors",
        description="Fit the plant of buap_3dof to the PD steady-state errors of paper 003 (both targets), "
        "compare the friction and gravity-mismatch readings on the HE indices, and write the "
        "better one to config/calibration/buap_3dof.yaml.",
    )
    p.add_argument(
        "--reading",
        choices=("auto", *calibrate.READINGS),
        default="auto",
        help="which reading to write (default: the one that reads the HE indices better)",
    )
    p.add_argument(
        "--target2-weight",
        type=float,
        default=0.25,
        metavar="W",
        help="weight of the [135, 70, 110] static rest residuals (default 0.25)",
    )
    p.add_argument("--out", type=Path, default=None, help="output file (default config/calibration/buap_3dof.yaml)")
    p.add_argument("--no-write", action="store_true", help="fit and report, write nothing")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--max-evals", type=int, default=40, metavar="N", help="plant runs per fit at most (default 40)")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    if not 0.0 <= args.target2_weight <= 10.0:
        print("rig: error: --target2-weight must be in [0, 10]", file=sys.stderr)
        return 2
    tty = sys.stderr.isatty()

    def progress(reading, runs):
        if tty:
            print(f"\rcalibrate: {reading:8s} plant runs {runs:3d}", end="", file=sys.stderr, flush=True)

    report = calibrate.calibrate(
        args.reading, args.target2_weight, args.max_evals, args.out, not args.no_write, progress
    )
    if tty:
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        print_report(report)
    return 0


def print_report(report) -> None:
    """Each reading's parameters, residuals and check against Table VI; the file written."""

    def fmt(v, d=3):
        return "[" + ", ".join(f"{x:.{d}f}" for x in v) + "]"

    for name, rep in report["readings"].items():
        mark = "  <- chosen" if name == report["chosen"] else ""
        params = ", ".join(f"{k} = {v:.5g}" for k, v in rep["parameters"].items())
        print(f"reading {name}{mark}: {params}  ({rep['plant_runs']} plant runs, {rep['seconds']} s)")
        a = rep["pd_45_45_90"]
        print(
            f"  PD [45,45,90]   steady error {fmt(a['emulated_steady_error_deg'])} deg, paper "
            f"{fmt(a['paper_steady_error_deg'])}, residual {fmt(a['residual_pct'], 1)} %"
        )
        b = rep["pd_135_70_110_static"]
        print(
            f"  PD [135,70,110] static rest  {fmt(b['rest_error_deg'], 2)} deg, paper "
            f"{fmt(b['paper_steady_error_deg'], 2)}, residual {fmt(b['residual_pct'], 1)} %"
        )
        v = rep["validation"]
        cells = ", ".join(
            f"{law.upper()} {v[law]['l2_0_5_deg']:.2f} ({v[law]['l2_0_5_rel_pct']:+.1f} %)"
            for law in ("he1", "he2", "he3", "pd")
        )
        print(f"  check, L2 0-5 s on [45,45,90] vs Table VI: {cells}; RMS {v['score_rms_pct']:.1f} %")
    if "written" in report:
        print(f"wrote {report['written']}")
