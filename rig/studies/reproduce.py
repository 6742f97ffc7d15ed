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

The plant is the experiment's, which is the calibrated one, with the calibration
``config/calibration/<robot>.yaml`` applied when it exists (``--calibration none`` runs
the uncalibrated MODEL plant, ``PATH`` picks another file). ``readings`` (``--reading``)
runs paper 003's gains as printed, as the misprint search corrects them
(``config/<experiment>_corrected.yaml``, :mod:`rig.studies.misprints`), or both; each
row carries its ``reading`` and the values it ``corrected``. Runs use the batch engine;
``--via-graph`` hands each run to the lockstep graph runner
(``rig.engines.lockstep.run_experiment``, same signature and Result as
:func:`rig.engines.batch.run_experiment`). The command line is rig/cli/reproduce.py.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from rig.analysis.metrics import improvement_pct, relative_pct
from rig.base.robots import config_dir
from rig.engines import batch, lockstep
from rig.engines.batch import Influences
from rig.engines.calibration import calibration_for, stored_calibration
from rig.engines.experiment import load_experiment
from rig.studies.papers import load_papers, terneus_target

EXPERIMENTS = {
    "terneus": (("buap_45_45_90", ("he1", "he2", "he3", "pd")), ("buap_135_70_110", ("he1", "he2", "he3", "pd"))),
    "sanchez": (("sanchez_2dof", ("pd", "psi")),),
}
#: What a real rig varies from run to run (see rig.engines.batch): the true start anywhere inside
#: the zero count, ±2 % friction per joint and run, drive noise 0.2 % of peak torque (1σ).
DEFAULT_INFLUENCES = {"q0_dither_counts": 1.0, "friction_variation": 0.02, "torque_noise_frac": 0.002}
#: The readings of the printed gains (``--reading``): as printed, and as the misprint search
#: corrects them (``config/<experiment>_corrected.yaml``, where a target has corrections).
READINGS = ("printed", "corrected")
ROW_KEYS = (
    "reading",
    "paper",
    "target_deg",
    "law",
    "l2_0_5_deg",
    "l2_4_5_deg",
    "steady_error_deg",
    "paper_l2_0_5_deg",
    "paper_l2_4_5_deg",
    "spread_pct",
)


#: The paper figures of a row with none (a user law's).
NO_FIGURES = dict.fromkeys(("paper_l2_0_5_deg", "paper_l2_4_5_deg", "paper_steady_error_deg", "paper_spread_pct"))


# -- pieces ------------------------------------------------------------------------------


def influences_of(
    no_influences: bool = False, q0_dither_counts=None, friction_variation=None, torque_noise_frac=None
) -> dict:
    """The runs' stochastic influences: :data:`DEFAULT_INFLUENCES` with the given ones
    replaced (None keeps the default); ``{}`` with ``no_influences``.

    Raises
    ------
    ValueError
        When a value is out of range (:meth:`rig.engines.batch.Influences.of`).
    """
    if no_influences:
        return {}
    out = dict(DEFAULT_INFLUENCES)
    for key, value in (
        ("q0_dither_counts", q0_dither_counts),
        ("friction_variation", friction_variation),
        ("torque_noise_frac", torque_noise_frac),
    ):
        if value is not None:
            out[key] = value
    Influences.of(out)
    return out


def runner(via_graph: bool):
    """The function that runs one experiment: the batch engine's, or the lockstep graph's
    (same signature, same :class:`rig.engines.batch.Result`)."""
    return lockstep.run_experiment if via_graph else batch.run_experiment


def paper_figures(papers: dict, paper: str, target_deg, law: str) -> dict:
    if paper == "terneus":
        entry = terneus_target(papers, target_deg)["results"][law]
        spread = papers["terneus_hyperbolic_family"]["claims"]["run_to_run_spread_pct"].get(law)
        return {
            "paper_l2_0_5_deg": entry["l2_0_5_deg"],
            "paper_l2_4_5_deg": entry["l2_4_5_deg"],
            "paper_steady_error_deg": list(entry["steady_error_deg"]),
            "paper_spread_pct": spread,
        }
    entry = papers["sanchez_2dof_simulator"]["results"][law]
    return {
        "paper_l2_0_5_deg": entry["l2_deg"],
        "paper_l2_4_5_deg": None,
        "paper_steady_error_deg": None,
        "paper_spread_pct": None,
    }


def make_row(paper, config, law, results, figures) -> dict:
    l2a = np.array([r.l2_0_5_deg for r in results])
    l2b = np.array([r.l2_4_5_deg for r in results])
    steady = np.array([r.steady_error_deg for r in results]).mean(axis=0)
    mean = float(l2a.mean())
    row = {
        "paper": paper,
        "target_deg": [float(v) for v in results[0].target_deg],
        "law": law,
        "l2_0_5_deg": mean,
        "l2_4_5_deg": float(l2b.mean()),
        "steady_error_deg": [float(v) for v in steady],
        "paper_l2_0_5_deg": figures["paper_l2_0_5_deg"],
        "paper_l2_4_5_deg": figures["paper_l2_4_5_deg"],
        "spread_pct": float(100.0 * np.abs(l2a - mean).max() / mean) if mean > 0 else 0.0,
    }
    row.update(
        {
            "paper_steady_error_deg": figures["paper_steady_error_deg"],
            "paper_spread_pct": figures["paper_spread_pct"],
            "l2_0_5_rel_pct": relative_pct(row["l2_0_5_deg"], row["paper_l2_0_5_deg"]),
            "l2_4_5_rel_pct": relative_pct(row["l2_4_5_deg"], row["paper_l2_4_5_deg"]),
            "runs": len(results),
            "config": config,
        }
    )
    return row


def _short(path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def reading_config(config: str, reading: str) -> str:
    """The experiment file of ``config`` under a reading: ``<config>_corrected`` for the corrected
    one where config/ has it, else ``config`` itself (a target whose printed gains stand)."""
    if reading == "corrected" and (config_dir() / f"{config}_corrected.yaml").is_file():
        return f"{config}_corrected"
    return config


def corrections(printed, corrected, law: str) -> list:
    """The gains of ``law`` a corrected experiment changes: ``[{parameter, index, printed, value}]``.

    ``printed`` and ``corrected`` are loaded experiments of one target; only the law's own
    gains (``<law>.<name>``) are compared.
    """
    out = []
    for key, value in corrected.controller.items():
        if not key.startswith(f"{law}."):
            continue
        for j, (p, v) in enumerate(zip(printed.controller[key], value)):
            if p != v:
                out.append({"parameter": key, "index": j, "printed": p, "value": v})
    return out


def reading_rows(paper, config, law, readings, results_of) -> list:
    """One row per reading of one experiment and law (:func:`make_row`), with ``reading`` and
    ``corrected`` (the law's values that reading changes, :func:`corrections`).

    ``results_of(experiment)`` runs it; the experiments under each reading are loaded here,
    and a reading that changes nothing reuses the printed reading's runs.
    """
    printed = load_experiment(config)
    rows, done = [], {}
    for reading in readings:
        name = reading_config(config, reading)
        exp = printed if name == config else load_experiment(name)
        changed = corrections(printed, exp, law)
        key = name if changed else config
        if key not in done:
            done[key] = results_of(exp)
        rows.append((reading, name, changed, done[key]))
    return rows


# -- the command ---------------------------------------------------------------------------


def reproduce(
    papers_chosen,
    runs,
    seed=0,
    influences=None,
    calibration="auto",
    duration_s=5.0,
    via_graph=False,
    progress=None,
    keep=False,
    readings=("printed",),
    user_laws=(),
):
    """Run the experiments under each of ``readings`` (:data:`READINGS`); returns (rows,
    {(config, law): [Result, ...]} (all runs if keep, else the first), notes). Rows of one
    experiment and law follow each other, one per reading.

    ``user_laws``: user laws (``module:Class``, ``file.py:Class``, an entry point) run beside the
    paper's laws on each experiment, with their own parameters' defaults; no paper figure to match.
    """
    papers = load_papers()
    run = runner(via_graph)
    rows, kept, notes = [], {}, []
    for paper in papers_chosen:
        for config, laws in EXPERIMENTS[paper]:
            robot_name = load_experiment(config).robot["name"]
            overrides, cal_path = calibration_for(robot_name, calibration)
            notes.append(f"{config}: plant = {_plant_note(robot_name, calibration, cal_path)}")
            for law in (*laws, *user_laws):
                kw = dict(law=law, duration_s=duration_s, influences=influences or None, plant_overrides=overrides)
                results_of = partial(_runs, run, runs, seed, kw, progress, paper)
                for reading, name, changed, results in reading_rows(paper, config, law, readings, results_of):
                    figures = paper_figures(papers, paper, results[0].target_deg, law) if law in laws else NO_FIGURES
                    row = {"reading": reading, **make_row(paper, name, law, results, figures), "corrected": changed}
                    rows.append(row)
                    if progress:
                        progress.row(f"{paper} {target_label(row['target_deg'])} {law} ({reading})")
                    kept[(name, law)] = results if keep else results[:1]
    return rows, kept, notes


def _runs(run, runs: int, seed: int, kw: dict, progress, paper: str, exp) -> list:
    """``runs`` runs of one experiment (seeds ``seed`` …), ``kw`` the runner's other arguments."""
    out = []
    for i in range(runs):
        out.append(run(exp, seed=seed + i, **kw))
        if progress:
            progress.step(f"{paper} {Path(exp.path).stem} {kw['law']} run {i + 1}/{runs}")
    return out


def _plant_note(robot_name: str, calibration: str, cal_path) -> str:
    """Which plant the runs used, for the notes under the table."""
    if cal_path:
        return f"robot file {robot_name} + calibration {_short(cal_path)}"
    if calibration == "none" and stored_calibration(robot_name).is_file():
        return f"uncalibrated MODEL plant ({_short(stored_calibration(robot_name))}, section uncalibrated)"
    return f"robot file {robot_name} (uncalibrated)"


# -- output --------------------------------------------------------------------------------


def target_label(v) -> str:
    """A target as ``[45,45,90]`` [deg]."""
    return "[" + ",".join(f"{x:g}" for x in v) + "]"


def _by(rows, paper, target=None):
    return {r["law"]: r for r in rows if r["paper"] == paper and (target is None or r["target_deg"] == target)}


def _terneus_targets(rows) -> list:
    """The targets of paper 003's rows, in the order they first appear."""
    targets = []
    for r in rows:
        if r["paper"] == "terneus" and r["target_deg"] not in targets:
            targets.append(r["target_deg"])
    return targets


def _per_reading(rows, lines_of) -> list:
    """``lines_of`` over the rows of each reading, its lines prefixed by the reading when there are two."""
    readings = list(dict.fromkeys(r.get("reading", "printed") for r in rows))
    out = []
    for reading in readings:
        prefix = f"({reading}) " if len(readings) > 1 else ""
        for line in lines_of([r for r in rows if r.get("reading", "printed") == reading]):
            out.append((line[0], prefix + line[1]) if isinstance(line, tuple) else prefix + line)
    return out


def improvements(rows):
    """The HE (ψ) improvement over PD per target, the emulator's and the paper's: one line each."""
    return _per_reading(rows, _improvements)


def checks(rows):
    """The issue's fidelity targets, each (passed, text), per reading."""
    return _per_reading(rows, _checks)


def _within_10_pct(b, t) -> tuple:
    """Every HE and PD L² 0–5 s within 10 % of Table VI on target ``t``: (passed, text)."""
    rel = {k: b[k]["l2_0_5_rel_pct"] for k in ("he1", "he2", "he3", "pd")}
    return (
        all(abs(v) <= 10 for v in rel.values()),
        f"{target_label(t)}: every HE and PD L2 0-5 s within 10% of Table VI: "
        + ", ".join(f"{k.upper()} {v:+.1f}%" for k, v in rel.items()),
    )


def _improvements(rows):
    out = []
    for t in _terneus_targets(rows):
        b = _by(rows, "terneus", t)
        if "pd" not in b:
            continue
        pd = b["pd"]
        cells = []
        for law in ("he1", "he2", "he3"):
            if law in b:
                ours = improvement_pct(b[law]["l2_0_5_deg"], pd["l2_0_5_deg"])
                paper = improvement_pct(b[law]["paper_l2_0_5_deg"], pd["paper_l2_0_5_deg"])
                st = improvement_pct(b[law]["l2_4_5_deg"], pd["l2_4_5_deg"])
                pst = improvement_pct(b[law]["paper_l2_4_5_deg"], pd["paper_l2_4_5_deg"])
                cells.append(f"{law.upper()} {ours:.0f}% (paper {paper:.0f}%), stationary {st:.0f}% (paper {pst:.0f}%)")
        out.append(f"HE better than PD on {target_label(t)}: " + "; ".join(cells))
    s = _by(rows, "sanchez")
    if "pd" in s and "psi" in s:
        ours = improvement_pct(s["psi"]["l2_0_5_deg"], s["pd"]["l2_0_5_deg"])
        out.append(
            f"psi better than PD on the 2-DOF rig {target_label(s['pd']['target_deg'])}: {ours:.1f}% (paper 21.6%)"
        )
    return out


def _checks(rows):
    out = []
    for t in _terneus_targets(rows):
        b = _by(rows, "terneus", t)
        if not all(k in b for k in ("he1", "he2", "he3", "pd")):
            continue
        l = {k: b[k]["l2_0_5_deg"] for k in b}
        close = abs(l["he1"] - l["he2"]) / min(l["he1"], l["he2"]) <= 0.05
        ok = close and max(l["he1"], l["he2"]) < l["he3"] < l["pd"]
        out.append(
            (
                ok,
                f"{target_label(t)}: HE1 ~ HE2 (within 5%) < HE3 < PD in L2 0-5 s: "
                f"{l['he1']:.2f}, {l['he2']:.2f}, {l['he3']:.2f}, {l['pd']:.2f}",
            )
        )
        st = {k: improvement_pct(b[k]["l2_4_5_deg"], b["pd"]["l2_4_5_deg"]) for k in ("he1", "he2", "he3")}
        out.append(
            (
                all(v >= 90 for v in st.values()),
                f"{target_label(t)}: stationary (4-5 s) HE at least 90% better than PD: "
                + ", ".join(f"{k.upper()} {v:.0f}%" for k, v in st.items()),
            )
        )
        out.append(_within_10_pct(b, t))
        if t == [45.0, 45.0, 90.0]:
            rel = {k: b[k]["l2_0_5_rel_pct"] for k in ("he1", "he2", "he3")}
            out.append(
                (
                    all(abs(v) <= 15 for v in rel.values()),
                    f"{target_label(t)}: every HE L2 0-5 s within 15% of the paper: "
                    + ", ".join(f"{k.upper()} {v:+.1f}%" for k, v in rel.items()),
                )
            )
            pd = b["pd"]
            rel = [relative_pct(o, p) for o, p in zip(pd["steady_error_deg"], pd["paper_steady_error_deg"])]
            out.append(
                (
                    all(abs(v) <= 10 for v in rel),
                    f"{target_label(t)}: PD steady errors within 10% of the paper: "
                    + ", ".join(f"{v:+.1f}%" for v in rel),
                )
            )
    s = _by(rows, "sanchez")
    if "pd" in s and "psi" in s:
        imp = improvement_pct(s["psi"]["l2_0_5_deg"], s["pd"]["l2_0_5_deg"])
        out.append((15 <= imp <= 30, f"2-DOF: psi better than PD by 15-30% (paper 21.6%): {imp:.1f}%"))
    return out


def write_plots(directory, rows, kept) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
        ax.set_title(f"{paper} {target_label(target)}")
        ax.legend()
        fig.tight_layout()
        fig.savefig(directory / f"{paper}_{'_'.join(f'{v:g}' for v in target)}_l2.png", dpi=110)
        plt.close(fig)
