"""``rig reproduce``: the papers' experiments on the emulated rigs, side by side with the papers.

Paper 003 (``terneus``): both targets × HE1, HE2, HE3, PD with the papers' gains
(``config/buap_45_45_90.yaml``, ``config/buap_135_70_110.yaml``), 5 s from home.
Paper 000 (``sanchez``): PD vs ψ on the 2-DOF robot (``config/sanchez_2dof.yaml``; the
paper gives no target, gains or duration — that file documents the choice).

Each experiment runs ``--runs`` times (default 10, as the papers average ten runs) with
seeds ``--seed``, ``--seed`` + 1, … and the stochastic influences of :mod:`rig.engines.batch`
(defaults :data:`DEFAULT_INFLUENCES`; ``--no-influences`` for deterministic runs). The
table shows the mean indices next to the paper's (``papers.yaml``), the relative
differences and the run-to-run spread: the largest deviation of one run's L² 0–5 s from
the mean, in % of the mean (the paper's "difference with the average").

The plant is the experiment's, with the calibration ``config/calibration/<robot>.yaml``
applied when it exists (``--calibration none`` leaves the robot file's plant, ``PATH``
picks another file). Runs use the batch engine; ``--via-graph`` hands each run to the
lockstep graph runner (``rig.engines.lockstep.run_experiment``, same signature and Result as
:func:`rig.engines.batch.run_experiment`) once that exists.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from rig.engines.calibration import calibration_for

EXPERIMENTS = {
    "terneus": (("buap_45_45_90", ("he1", "he2", "he3", "pd")),
                ("buap_135_70_110", ("he1", "he2", "he3", "pd"))),
    "sanchez": (("sanchez_2dof", ("pd", "psi")),),
}
#: What a real rig varies from run to run (see rig.engines.batch): the true start anywhere inside
#: the zero count, ±2 % friction per joint and run, drive noise 0.2 % of peak torque (1σ).
DEFAULT_INFLUENCES = {"q0_dither_counts": 1.0, "friction_variation": 0.02, "torque_noise_frac": 0.002}
#: Module and function that run one experiment over DDS in lockstep (issue 4, item 1).
GRAPH_RUNNER = ("rig.engines.lockstep", "run_experiment")
ROW_KEYS = ("paper", "target_deg", "law", "l2_0_5_deg", "l2_4_5_deg", "steady_error_deg",
            "paper_l2_0_5_deg", "paper_l2_4_5_deg", "spread_pct")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce", help="run the papers' experiments and compare with the published figures",
        description="Run the experiments of paper 003 (terneus: 2 targets x HE1, HE2, HE3, PD) and paper 000 "
                    "(sanchez: PD vs psi) N times each with seeded stochastic influences, and print the indices "
                    "side by side with papers.yaml.")
    p.add_argument("--paper", choices=("terneus", "sanchez", "all"), default="all")
    p.add_argument("--runs", type=int, default=10, metavar="N", help="runs per experiment (default 10)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write error/torque plots and L2 bar charts here")
    p.add_argument("--seed", type=int, default=0, help="seed of run 1 (run i uses seed + i - 1; default 0)")
    p.add_argument("--calibration", default="auto", metavar="auto|none|PATH",
                   help="plant calibration to apply (default: config/calibration/<robot>.yaml if present)")
    p.add_argument("--no-influences", action="store_true", help="deterministic runs (every influence off)")
    p.add_argument("--dither-counts", type=float, default=None, metavar="A",
                   help=f"initial-position dither, counts (default {DEFAULT_INFLUENCES['q0_dither_counts']})")
    p.add_argument("--friction-variation", type=float, default=None, metavar="SIGMA",
                   help=f"relative friction variation per run (default {DEFAULT_INFLUENCES['friction_variation']})")
    p.add_argument("--torque-noise", type=float, default=None, metavar="SIGMA",
                   help="drive torque noise, fraction of peak torque "
                        f"(default {DEFAULT_INFLUENCES['torque_noise_frac']})")
    p.add_argument("--duration", type=float, default=5.0, metavar="S", help="length of each run (default 5 s)")
    p.add_argument("--via-graph", action="store_true", help="run over DDS in lockstep instead of the batch engine")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_reproduce)


# -- pieces ------------------------------------------------------------------------------

def influences_of(args) -> dict:
    if args.no_influences:
        return {}
    out = dict(DEFAULT_INFLUENCES)
    for key, value in (("q0_dither_counts", args.dither_counts), ("friction_variation", args.friction_variation),
                       ("torque_noise_frac", args.torque_noise)):
        if value is not None:
            out[key] = value
    return out


def runner(via_graph: bool):
    """The function that runs one experiment: the batch engine, or the lockstep graph's."""
    if not via_graph:
        from rig.engines.batch import run_experiment

        return run_experiment
    import importlib

    module, name = GRAPH_RUNNER
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return None


def paper_figures(papers: dict, paper: str, target_deg, law: str) -> dict:
    from rig.studies.papers import terneus_target

    if paper == "terneus":
        entry = terneus_target(papers, target_deg)["results"][law]
        spread = papers["terneus_hyperbolic_family"]["claims"]["run_to_run_spread_pct"].get(law)
        return {"paper_l2_0_5_deg": entry["l2_0_5_deg"], "paper_l2_4_5_deg": entry["l2_4_5_deg"],
                "paper_steady_error_deg": list(entry["steady_error_deg"]), "paper_spread_pct": spread}
    entry = papers["sanchez_2dof_simulator"]["results"][law]
    return {"paper_l2_0_5_deg": entry["l2_deg"], "paper_l2_4_5_deg": None,
            "paper_steady_error_deg": None, "paper_spread_pct": None}


def make_row(paper, config, law, results, figures) -> dict:
    import numpy as np

    l2a = np.array([r.l2_0_5_deg for r in results])
    l2b = np.array([r.l2_4_5_deg for r in results])
    steady = np.array([r.steady_error_deg for r in results]).mean(axis=0)
    mean = float(l2a.mean())
    row = {
        "paper": paper, "target_deg": [float(v) for v in results[0].target_deg], "law": law,
        "l2_0_5_deg": mean, "l2_4_5_deg": float(l2b.mean()),
        "steady_error_deg": [float(v) for v in steady],
        "paper_l2_0_5_deg": figures["paper_l2_0_5_deg"], "paper_l2_4_5_deg": figures["paper_l2_4_5_deg"],
        "spread_pct": float(100.0 * np.abs(l2a - mean).max() / mean) if mean > 0 else 0.0,
    }
    row.update({
        "paper_steady_error_deg": figures["paper_steady_error_deg"],
        "paper_spread_pct": figures["paper_spread_pct"],
        "l2_0_5_rel_pct": _rel(row["l2_0_5_deg"], row["paper_l2_0_5_deg"]),
        "l2_4_5_rel_pct": _rel(row["l2_4_5_deg"], row["paper_l2_4_5_deg"]),
        "runs": len(results), "config": config,
    })
    return row


def _short(path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _rel(ours, paper):
    if paper is None or paper == 0:
        return None
    return 100.0 * (ours / paper - 1.0)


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
            print(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done:3d}/{self.total} "
                  f"{el:5.0f} s, ~{eta:4.0f} s left  {label:40.40s}", end="", file=self.stream, flush=True)

    def row(self, label: str) -> None:
        if self.enabled and not self.tty:
            print(f"reproduce: {self.done}/{self.total} runs, {time.monotonic() - self.t0:.0f} s: {label}",
                  file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print("\r" + " " * 110 + "\r", end="", file=self.stream, flush=True)


# -- the command ---------------------------------------------------------------------------

def reproduce(papers_chosen, runs, seed=0, influences=None, calibration="auto", duration_s=5.0,
              via_graph=False, progress=None, keep=False):
    """Run the experiments; returns (rows, {(config, law): [Result, ...]} if keep, notes)."""
    from rig.engines.experiment import load_experiment
    from rig.studies.papers import load_papers

    papers = load_papers()
    run = runner(via_graph)
    if run is None:
        raise RuntimeError(f"--via-graph needs {'.'.join(GRAPH_RUNNER)}() (lockstep over DDS, issue 4 item 1), "
                           "which is not available yet")
    rows, kept, notes = [], {}, []
    for paper in papers_chosen:
        for config, laws in EXPERIMENTS[paper]:
            exp = load_experiment(config)
            overrides, cal_path = calibration_for(exp.robot["name"], calibration)
            notes.append(f"{config}: plant = robot file {exp.robot['name']}"
                         + (f" + calibration {_short(cal_path)}" if cal_path else " (uncalibrated)"))
            for law in laws:
                results = []
                for i in range(runs):
                    r = run(exp, law=law, duration_s=duration_s, seed=seed + i, influences=influences or None,
                            plant_overrides=overrides)
                    results.append(r)
                    if progress:
                        progress.step(f"{paper} {config} {law} run {i + 1}/{runs}")
                figures = paper_figures(papers, paper, exp.controller["target_deg"], law)
                row = make_row(paper, config, law, results, figures)
                rows.append(row)
                if progress:
                    progress.row(f"{paper} {_tgt(row['target_deg'])} {law}")
                if keep:
                    kept[(config, law)] = results
                else:
                    kept[(config, law)] = results[:1]
    return rows, kept, notes


def cmd_reproduce(args) -> int:
    if args.runs < 1:
        print("rig: error: --runs must be >= 1", file=sys.stderr)
        return 2
    if not args.duration > 0:
        print("rig: error: --duration must be > 0", file=sys.stderr)
        return 2
    try:
        from rig.engines.batch import Influences

        influences = influences_of(args)
        Influences.of(influences)
    except ValueError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    chosen = ("terneus", "sanchez") if args.paper == "all" else (args.paper,)
    total = args.runs * sum(len(laws) for p in chosen for _, laws in EXPERIMENTS[p])
    progress = Progress(total, enabled=not args.quiet)
    t0 = time.monotonic()
    try:
        rows, kept, notes = reproduce(chosen, args.runs, args.seed, influences, args.calibration, args.duration,
                                      args.via_graph, progress)
    except RuntimeError as exc:
        progress.close()
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    progress.close()
    wall = time.monotonic() - t0
    if args.plots:
        write_plots(args.plots, rows, kept)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print_table(rows, notes, args, influences, wall)
    return 0


# -- output --------------------------------------------------------------------------------

def _tgt(v):
    return "[" + ",".join(f"{x:g}" for x in v) + "]"


def _f(v, d=2):
    return "-" if v is None else f"{v:.{d}f}"


def _pct(v):
    return "-" if v is None else f"{v:+.0f}%"


def _vec(v, d=3):
    return "-" if v is None else "[" + ", ".join(f"{x:.{d}g}" for x in v) + "]"


def print_table(rows, notes, args, influences, wall_s) -> None:
    head = (f"{'paper':8s} {'target [deg]':14s} {'law':4s} | {'L2 0-5 s':>8s} {'paper':>6s} {'diff':>5s} | "
            f"{'L2 4-5 s':>8s} {'paper':>6s} {'diff':>6s} | {'steady error [deg]':26s} {'paper':26s} | "
            f"{'spread':>6s} {'paper':>5s}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['paper']:8s} {_tgt(r['target_deg']):14s} {r['law']:4s} | {_f(r['l2_0_5_deg']):>8s} "
              f"{_f(r['paper_l2_0_5_deg']):>6s} {_pct(r['l2_0_5_rel_pct']):>5s} | {_f(r['l2_4_5_deg'], 3):>8s} "
              f"{_f(r['paper_l2_4_5_deg']):>6s} {_pct(r['l2_4_5_rel_pct']):>6s} | "
              f"{_vec(r['steady_error_deg']):26s} {_vec(r['paper_steady_error_deg']):26s} | "
              f"{_f(r['spread_pct'], 1) + '%':>6s} {(_f(r['paper_spread_pct'], 1) + '%') if r['paper_spread_pct'] is not None else '-':>5s}")
    print()
    for line in improvements(rows):
        print(line)
    print()
    for ok, text in checks(rows):
        print(f"[{'PASS' if ok else 'FAIL'}] {text}")
    print()
    infl = ", ".join(f"{k} = {v:g}" for k, v in influences.items()) if influences else "none (deterministic)"
    print(f"{args.runs} run(s) per experiment, seeds {args.seed}..{args.seed + args.runs - 1}; influences: {infl}; "
          f"{'lockstep graph' if args.via_graph else 'batch engine'}, {wall_s:.0f} s")
    for n in dict.fromkeys(notes):
        print(n)


def _by(rows, paper, target=None):
    return {r["law"]: r for r in rows if r["paper"] == paper and (target is None or r["target_deg"] == target)}


def _terneus_targets(rows) -> list:
    """The targets of paper 003's rows, in the order they first appear."""
    targets = []
    for r in rows:
        if r["paper"] == "terneus" and r["target_deg"] not in targets:
            targets.append(r["target_deg"])
    return targets


def improvements(rows):
    out = []
    for t in _terneus_targets(rows):
        b = _by(rows, "terneus", t)
        if "pd" not in b:
            continue
        pd = b["pd"]
        cells = []
        for law in ("he1", "he2", "he3"):
            if law in b:
                ours = 100 * (1 - b[law]["l2_0_5_deg"] / pd["l2_0_5_deg"])
                paper = 100 * (1 - b[law]["paper_l2_0_5_deg"] / pd["paper_l2_0_5_deg"])
                st = 100 * (1 - b[law]["l2_4_5_deg"] / pd["l2_4_5_deg"])
                pst = 100 * (1 - b[law]["paper_l2_4_5_deg"] / pd["paper_l2_4_5_deg"])
                cells.append(f"{law.upper()} {ours:.0f}% (paper {paper:.0f}%), stationary {st:.0f}% (paper {pst:.0f}%)")
        out.append(f"HE better than PD on {_tgt(t)}: " + "; ".join(cells))
    s = _by(rows, "sanchez")
    if "pd" in s and "psi" in s:
        ours = 100 * (1 - s["psi"]["l2_0_5_deg"] / s["pd"]["l2_0_5_deg"])
        out.append(f"psi better than PD on the 2-DOF rig {_tgt(s['pd']['target_deg'])}: {ours:.1f}% (paper 21.6%)")
    return out


def checks(rows):
    """The issue's fidelity targets, each (passed, text)."""
    out = []
    for t in _terneus_targets(rows):
        b = _by(rows, "terneus", t)
        if not all(k in b for k in ("he1", "he2", "he3", "pd")):
            continue
        l = {k: b[k]["l2_0_5_deg"] for k in b}
        close = abs(l["he1"] - l["he2"]) / min(l["he1"], l["he2"]) <= 0.05
        ok = close and max(l["he1"], l["he2"]) < l["he3"] < l["pd"]
        out.append((ok, f"{_tgt(t)}: HE1 ~ HE2 (within 5%) < HE3 < PD in L2 0-5 s: "
                        f"{l['he1']:.2f}, {l['he2']:.2f}, {l['he3']:.2f}, {l['pd']:.2f}"))
        st = {k: 100 * (1 - b[k]["l2_4_5_deg"] / b["pd"]["l2_4_5_deg"]) for k in ("he1", "he2", "he3")}
        out.append((all(v >= 90 for v in st.values()),
                    f"{_tgt(t)}: stationary (4-5 s) HE at least 90% better than PD: "
                    + ", ".join(f"{k.upper()} {v:.0f}%" for k, v in st.items())))
        if t == [45.0, 45.0, 90.0]:
            rel = {k: b[k]["l2_0_5_rel_pct"] for k in ("he1", "he2", "he3")}
            out.append((all(abs(v) <= 15 for v in rel.values()),
                        f"{_tgt(t)}: every HE L2 0-5 s within 15% of the paper: "
                        + ", ".join(f"{k.upper()} {v:+.1f}%" for k, v in rel.items())))
            pd = b["pd"]
            rel = [100 * (o / p - 1) for o, p in zip(pd["steady_error_deg"], pd["paper_steady_error_deg"])]
            out.append((all(abs(v) <= 10 for v in rel),
                        f"{_tgt(t)}: PD steady errors within 10% of the paper: "
                        + ", ".join(f"{v:+.1f}%" for v in rel)))
    s = _by(rows, "sanchez")
    if "pd" in s and "psi" in s:
        imp = 100 * (1 - s["psi"]["l2_0_5_deg"] / s["pd"]["l2_0_5_deg"])
        out.append((15 <= imp <= 30, f"2-DOF: psi better than PD by 15-30% (paper 21.6%): {imp:.1f}%"))
    return out


def write_plots(directory, rows, kept) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for (config, law), results in kept.items():
        r = results[0]
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for j, name in enumerate(r.joint_names):
            ax1.plot(r.t, r.error_deg[:, j], label=name)
            ax2.plot(r.t, r.tau_applied[:, j], label=name)
        ax1.set_ylabel("position error [deg]")
        ax1.set_title(f"{config} {law.upper()} (run 1, seed {r.seed})")
        ax1.grid(True, alpha=0.3)
        ax1.legend()
        ax2.set_ylabel("applied torque [N m]")
        ax2.set_xlabel("t [s]")
        ax2.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(directory / f"{config}_{law}.png", dpi=110)
        plt.close(fig)
    groups = {}
    for r in rows:
        groups.setdefault((r["paper"], tuple(r["target_deg"])), []).append(r)
    for (paper, target), rs in groups.items():
        fig, ax = plt.subplots(figsize=(6, 3.5))
        x = np.arange(len(rs))
        ax.bar(x - 0.2, [r["l2_0_5_deg"] for r in rs], 0.4, label="emulator")
        ax.bar(x + 0.2, [r["paper_l2_0_5_deg"] or 0.0 for r in rs], 0.4, label="paper")
        ax.set_xticks(x, [r["law"].upper() for r in rs])
        ax.set_ylabel("L2 0-5 s [deg]")
        ax.set_title(f"{paper} {_tgt(target)}")
        ax.legend()
        fig.tight_layout()
        fig.savefig(directory / f"{paper}_{'_'.join(f'{v:g}' for v in target)}_l2.png", dpi=110)
        plt.close(fig)
