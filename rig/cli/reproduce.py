"""``rig reproduce``: the papers' experiments, side by side with the papers (rig/studies/reproduce.py runs them)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from rig.studies import reproduce


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="run the papers' experiments and compare with the published figures",
        description="Run the experiments of paper 003 (terneus: 2 targets x HE1, HE2, HE3, PD) and paper 000 "
        "(sanchez: PD vs psi) N times each with seeded stochastic influences, and print the indices "
        "side by side with papers.yaml.",
    )
    p.add_argument("--paper", choices=("terneus", "sanchez", "all"), default="all")
    p.add_argument("--runs", type=int, default=10, metavar="N", help="runs per experiment (default 10)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write error/torque plots and L2 bar charts here")
    p.add_argument("--seed", type=int, default=0, help="seed of run 1 (run i uses seed + i - 1; default 0)")
    p.add_argument(
        "--calibration",
        default="auto",
        metavar="auto|none|PATH",
        help="plant calibration: auto (config/calibration/<robot>.yaml if present: the calibrated rig, default), "
        "none (the uncalibrated MODEL plant), or a file",
    )
    p.add_argument(
        "--reading",
        choices=(*reproduce.READINGS, "both"),
        default="printed",
        help="paper 003's gains as printed (default), as the misprint search corrects them "
        "(config/<experiment>_corrected.yaml), or both, two rows side by side",
    )
    p.add_argument("--no-influences", action="store_true", help="deterministic runs (every influence off)")
    p.add_argument(
        "--dither-counts",
        type=float,
        default=None,
        metavar="A",
        help=f"initial-position dither, counts (default {reproduce.DEFAULT_INFLUENCES['q0_dither_counts']})",
    )
    p.add_argument(
        "--friction-variation",
        type=float,
        default=None,
        metavar="SIGMA",
        help=f"relative friction variation per run (default {reproduce.DEFAULT_INFLUENCES['friction_variation']})",
    )
    p.add_argument(
        "--torque-noise",
        type=float,
        default=None,
        metavar="SIGMA",
        help="drive torque noise, fraction of peak torque "
        f"(default {reproduce.DEFAULT_INFLUENCES['torque_noise_frac']})",
    )
    p.add_argument("--duration", type=float, default=5.0, metavar="S", help="length of each run (default 5 s)")
    p.add_argument("--via-graph", action="store_true", help="run over DDS in lockstep instead of the batch engine")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--law",
        action="append",
        default=[],
        metavar="LAW",
        help="also run this user law (module:Class, file.py:Class, an entry point) on each experiment (repeatable)",
    )
    p.set_defaults(func=cmd_reproduce)


class Progress:
    """A one-line progress bar on stderr (redrawn in place on a terminal, else a line per row)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self.t0 = time.monotonic()

    def step(self, label: str) -> None:
        self.done += 1
        if self.tty:
            width = 30
            filled = int(width * self.done / self.total)
            el = time.monotonic() - self.t0
            eta = el / self.done * (self.total - self.done)
            print(
                f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done:3d}/{self.total} "
                f"{el:5.0f} s, ~{eta:4.0f} s left  {label:40.40s}",
                end="",
                file=self.stream,
                flush=True,
            )

    def row(self, label: str) -> None:
        if self.enabled and not self.tty:
            print(
                f"reproduce: {self.done}/{self.total} runs, {time.monotonic() - self.t0:.0f} s: {label}",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.tty:
            print("\r" + " " * 110 + "\r", end="", file=self.stream, flush=True)


def cmd_reproduce(args) -> int:
    if args.runs < 1:
        print("rig: error: --runs must be >= 1", file=sys.stderr)
        return 2
    if not args.duration > 0:
        print("rig: error: --duration must be > 0", file=sys.stderr)
        return 2
    try:
        influences = reproduce.influences_of(
            args.no_influences, args.dither_counts, args.friction_variation, args.torque_noise
        )
    except ValueError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    chosen = ("terneus", "sanchez") if args.paper == "all" else (args.paper,)
    readings = reproduce.READINGS if args.reading == "both" else (args.reading,)
    total = args.runs * sum(len(laws) + len(args.law) for p in chosen for _, laws in reproduce.EXPERIMENTS[p])
    total *= len(readings)
    progress = Progress(total, enabled=not args.quiet)
    t0 = time.monotonic()
    try:
        rows, kept, notes = reproduce.reproduce(
            chosen,
            args.runs,
            args.seed,
            influences,
            args.calibration,
            args.duration,
            args.via_graph,
            progress,
            readings=readings,
            user_laws=tuple(args.law),
        )
    except RuntimeError as exc:
        progress.close()
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    progress.close()
    wall = time.monotonic() - t0
    if args.plots:
        reproduce.write_plots(args.plots, rows, kept)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print_table(rows, notes, args, influences, wall)
    return 0


# -- output --------------------------------------------------------------------------------


def _f(v, d=2):
    return "-" if v is None else f"{v:.{d}f}"


def _pct(v):
    return "-" if v is None else f"{v:+.0f}%"


def _vec(v, d=3):
    return "-" if v is None else "[" + ", ".join(f"{x:.{d}g}" for x in v) + "]"


def _spread(v):
    return "-" if v is None else _f(v, 1) + "%"


def _corrected_note(row) -> str:
    """The values a row's reading corrects: ``he2 [135,70,110]: he2.kv_nm[0] = 5 (printed 50)``."""
    values = ", ".join(
        f"{c['parameter']}[{c['index']}] = {c['value']:g} (printed {c['printed']:g})" for c in row["corrected"]
    )
    return f"{row['law']} {reproduce.target_label(row['target_deg'])} corrected ({row['config']}): {values}"


def print_table(rows, notes, args, influences, wall_s) -> None:
    """The rows side by side with the papers, the improvements over PD, the checks, the settings."""
    head = (
        f"{'reading':10s} {'paper':8s} {'target [deg]':14s} {'law':4s} | {'L2 0-5 s':>8s} {'paper':>6s} {'diff':>5s} | "
        f"{'L2 4-5 s':>8s} {'paper':>6s} {'diff':>6s} | {'steady error [deg]':26s} {'paper':26s} | "
        f"{'spread':>6s} {'paper':>5s}"
    )
    print(head)
    print("-" * len(head))
    marks = []
    for r in rows:
        mark = ""
        if r.get("corrected"):
            marks.append(_corrected_note(r))
            mark = "*" * len(marks)
        print(
            f"{r.get('reading', 'printed') + mark:10s} {r['paper']:8s} {reproduce.target_label(r['target_deg']):14s} "
            f"{r['law']:4s} | {_f(r['l2_0_5_deg']):>8s} "
            f"{_f(r['paper_l2_0_5_deg']):>6s} {_pct(r['l2_0_5_rel_pct']):>5s} | {_f(r['l2_4_5_deg'], 3):>8s} "
            f"{_f(r['paper_l2_4_5_deg']):>6s} {_pct(r['l2_4_5_rel_pct']):>6s} | "
            f"{_vec(r['steady_error_deg']):26s} {_vec(r['paper_steady_error_deg']):26s} | "
            f"{_f(r['spread_pct'], 1) + '%':>6s} {_spread(r['paper_spread_pct']):>5s}"
        )
    for i, note in enumerate(marks, 1):
        print(f"{'*' * i} {note}")
    print()
    for line in reproduce.improvements(rows):
        print(line)
    print()
    for ok, text in reproduce.checks(rows):
        print(f"[{'PASS' if ok else 'FAIL'}] {text}")
    print()
    infl = ", ".join(f"{k} = {v:g}" for k, v in influences.items()) if influences else "none (deterministic)"
    print(
        f"{args.runs} run(s) per experiment, seeds {args.seed}..{args.seed + args.runs - 1}; influences: {infl}; "
        f"{'lockstep graph' if args.via_graph else 'batch engine'}, {wall_s:.0f} s"
    )
    for n in dict.fromkeys(notes):
        print(n)
