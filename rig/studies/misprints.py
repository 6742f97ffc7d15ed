"""The misprint search: which reading of the printed gains explains what paper 003 reports.

For one target of paper 003, every gain printed for it (Table IV's kv and α of HE1–3,
Table V's kp and kv of PD) gets every single misprint of one kind (:func:`variants`):

* ``x10^k``: the value times 10^k, k = −4 … +1 (a lost or extra exponent digit);
* ``point dropped`` / ``point lost`` / ``point moved``: the printed digits with the
  decimal point removed, inserted or moved (``0.46`` → ``46``, ``50`` → ``5.0``);
* ``digit swap``: two adjacent digits transposed, the point kept (``0.46`` → ``0.64``);
* ``column x10^k``: one gain vector (a table column for one law) times 10^k, counted as
  one misprint (a wrong unit or exponent in the column's head).

Each reading — the printed one, every single candidate and every pair of candidates
on two different gains of one law — is run once on the batch engine (deterministic, the
calibrated plant) and scored (:func:`statements`) against what the paper states for
that target: Table VI's L² 0–5 s (within :data:`L2_TOLERANCE`), the settling time and
steady errors of its text, and, for PD, its rules: no saturation ("without entering the
saturation zone"), k_vi ≪ k_pi (:data:`KV_KP_MAX`), k_pi = 80 % |τ_max,i| / q̃_i(0)
(within :data:`KP_RULE_TOLERANCE`). Readings rank by statements met, then by changes,
then by the L² miss (:func:`rank`): the reading that explains the most with the fewest
changes first. The laws are independent (a gain of one law changes only that law's
run), so a reading of the whole target is one reading per law.

``python -m rig.studies.misprints [--target 135,70,110] [--top N] [--json]`` prints the
ranking. Candidate generation is pure (:func:`variants`, :func:`candidates`); the search
calls :func:`rig.engines.batch.run_experiment`, ≈ 8 ms a run here.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import dataclass, field

import numpy as np

from rig.analysis import metrics
from rig.engines import batch
from rig.engines.calibration import calibration_for
from rig.engines.experiment import load_experiment, swept_value_reason
from rig.studies.papers import load_papers, terneus_target

#: The exponents of the ``x10^k`` misprints.
EXPONENTS = (-4, -3, -2, -1, 1)
#: Table VI's L² 0–5 s is met when the run is within this fraction of it.
L2_TOLERANCE = 0.10
#: The text's "steady state begins approximately at t": met within this [s] of t.
SETTLE_TOLERANCE_S = 0.75
#: A steady error is met within max(this fraction of the printed one, :data:`STEADY_FLOOR_DEG`).
STEADY_TOLERANCE = 0.25
STEADY_FLOOR_DEG = 0.1
#: "k_vi ≪ k_pi" (Table V's units): k_vi ≤ this × k_pi for every joint. The gains printed
#: for [45, 45, 90] have k_v/k_p ≤ 0.022.
KV_KP_MAX = 0.1
#: "k_pi = 80 % |τ_max,i| / q̃_i(0)": met within this fraction. The gains printed for
#: [45, 45, 90] miss it by up to +27 % (k_p3 = 0.045 against 0.036).
KP_RULE_TOLERANCE = 0.30
#: A law's printed gains are corrected only when a reading meets this many statements more.
MIN_EVIDENCE = 2
#: The fraction of |τ_max| in that rule.
KP_RULE_FRACTION = 0.8

#: The printed gains, as the paper prints them (its Tables IV and V; decimal points as
#: in the text). ``{target: {law: {parameter: [printed strings per joint]}}}``; the table
#: of each parameter is in :data:`TABLE_OF`.
PRINTED = {
    (135.0, 70.0, 110.0): {
        "he1": {"kv_nm": ("9", "0.1", "0.1"), "alpha_s_per_deg": ("0.01", "0.01", "0.0002")},
        "he2": {"kv_nm": ("50", "0.001", "0.15"), "alpha_s_per_deg": ("0.02", "0.040", "0.002")},
        "he3": {"kv_nm": ("22", "0.05", "1"), "alpha_s_per_deg": ("0.013", "0.01", "0.04")},
        "pd": {"kp_nm_per_deg": ("0.09", "0.46", "0.03"), "kv_nms_per_deg": ("4.0", "10", "0.2")},
    },
}
TABLE_OF = {"kv_nm": "IV", "alpha_s_per_deg": "IV", "kp_nm_per_deg": "V", "kv_nms_per_deg": "V"}
#: The experiment file of each target.
EXPERIMENT_OF = {(135.0, 70.0, 110.0): "buap_135_70_110", (45.0, 45.0, 90.0): "buap_45_45_90"}


# -- candidates (pure) ----------------------------------------------------------------------


def _with_point(digits: str, point: int) -> float:
    """The number the digit string reads with a decimal point before position ``point``."""
    return float(digits[:point] + "." + digits[point:]) if 0 < point < len(digits) else float(digits or "0")


def variants(printed: str) -> dict:
    """Every single misprint of one printed number: ``{true value: (kinds, ...)}``.

    ``printed`` is the number as printed (``"0.46"``, ``"50"``). The printed value itself,
    zero and negative values are left out; a value two kinds give lists both.
    """
    value = float(printed)
    out: dict = {}

    def add(v, kind):
        v = float(f"{v:.12g}")
        if v > 0 and not np.isclose(v, value, rtol=1e-12, atol=0):
            out.setdefault(v, [])
            if kind not in out[v]:
                out[v].append(kind)

    for k in EXPONENTS:
        add(value * 10.0**k, f"x10^{k}")
    digits = printed.replace(".", "")
    point = printed.find(".")
    if point >= 0:
        add(float(digits), "point dropped")
    for p in range(1, len(digits)):
        if p != point:
            add(_with_point(digits, p), "point lost" if point < 0 else "point moved")
    for i in range(len(digits) - 1):
        if digits[i] != digits[i + 1]:
            swapped = digits[:i] + digits[i + 1] + digits[i] + digits[i + 2 :]
            add(_with_point(swapped, point if point >= 0 else len(swapped)), "digit swap")
    return {v: tuple(kinds) for v, kinds in out.items()}


@dataclass(frozen=True)
class Change:
    """One misprint: the law's gain ``parameter`` (joint ``index``, or every joint when None)
    printed as ``printed`` but read as ``value`` (a list when ``index`` is None)."""

    law: str
    parameter: str
    index: int | None
    printed: str
    value: float | tuple
    kinds: tuple

    @property
    def gain(self) -> tuple:
        """Which printed gain it changes (a column change counts as one gain of its own)."""
        return (self.law, self.parameter, self.index)

    @property
    def distance(self) -> float:
        """|log10(read / printed)| (of the column's factor for a column change)."""
        read = self.value[0] if self.index is None else self.value
        printed = float(self.printed.strip("[]").split(",")[0])
        return abs(float(np.log10(read / printed)))

    def label(self) -> str:
        """``he2.kv_nm[0] 50 -> 5 (x10^-1, point lost)`` (index 0 is the base)."""
        where = f"{self.law}.{self.parameter}" + ("[:]" if self.index is None else f"[{self.index}]")
        value = "[" + ", ".join(f"{v:g}" for v in self.value) + "]" if self.index is None else f"{self.value:g}"
        return f"{where} {self.printed} -> {value} ({', '.join(self.kinds)})"


def candidates(printed_law: dict, law: str) -> list:
    """Every single misprint of one law's printed gains (:class:`Change`, columns included).

    ``printed_law``: ``{parameter: [printed strings per joint]}`` (one law of :data:`PRINTED`).
    """
    out = []
    for parameter, strings in printed_law.items():
        for j, s in enumerate(strings):
            for v, kinds in variants(s).items():
                out.append(Change(law, parameter, j, s, v, kinds))
        printed = "[" + ", ".join(strings) + "]"
        for k in EXPONENTS:
            column = tuple(float(f"{float(s) * 10.0**k:.12g}") for s in strings)
            out.append(Change(law, parameter, None, printed, column, (f"column x10^{k}",)))
    return out


def readings(changes: list, max_changes: int = 2) -> list:
    """The printed reading (``()``), then every combination of up to ``max_changes`` changes
    on different gains (a column change and a change of one of its joints do not combine)."""
    out = [()]
    for n in range(1, max_changes + 1):
        for combo in itertools.combinations(changes, n):
            params = [(c.parameter, c.index) for c in combo]
            columns = {c.parameter for c in combo if c.index is None}
            if len(set(params)) == n and not any(p in columns for p, i in params if i is not None):
                out.append(combo)
    return out


def apply(controller: dict, reading) -> dict:
    """The controller values (``<law>.<parameter>`` lists) with the reading's changes in force."""
    changed = {}
    for c in reading:
        key = f"{c.law}.{c.parameter}"
        vec = list(changed.get(key, controller[key]))
        if c.index is None:
            vec = list(c.value)
        else:
            vec[c.index] = c.value
        changed[key] = [float(v) for v in vec]
    return changed


def admissible(reading) -> bool:
    """Every value of the reading lies in its parameter's range (the controller's table)."""
    for c in reading:
        values = c.value if c.index is None else (c.value,)
        if any(swept_value_reason("controller_node", f"{c.law}.{c.parameter}", v) for v in values):
            return False
    return True


# -- scoring ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Statement:
    """One thing the paper states, and whether a run meets it.

    ``value`` is the run's figure, ``paper`` the paper's (None for a rule), ``miss`` the
    relative miss of an L² (0 for the others).
    """

    name: str
    ok: bool
    value: object
    paper: object
    miss: float = 0.0


def settling_s(result) -> float | None:
    """When the run settles: the latest joint's :func:`rig.analysis.metrics.settling_time_s`
    about its steady value (the mean of the last 0.1 s) [s]; None if a joint never does."""
    q_deg = np.degrees(result.q)
    final = result.target_deg - result.steady_error_deg
    times = metrics.settling_time_s(result.t, q_deg, final)
    return None if any(t is None for t in times) else max(times)


def kp_rule_nm_per_deg(robot: dict, target_deg) -> np.ndarray:
    """k_pi = 80 % |τ_max,i| / q̃_i(0) [N·m/deg] (Section VII), shape (n,); the arm starts at home."""
    return KP_RULE_FRACTION * np.abs(robot["torque_limit_nm"]) / np.abs(np.asarray(target_deg, dtype=float))


def statements(result, law: str, paper: dict, gains: dict, robot: dict) -> list:
    """The paper's statements for one law on one target, each met or not by ``result``.

    Parameters
    ----------
    result : rig.engines.batch.Result
        One run of the law under a reading.
    paper : dict
        The target's figures for the law (``papers.yaml``): ``l2_0_5_deg``, ``settles_s``,
        ``steady_error_deg``.
    gains : dict
        The law's gains under the reading (``{parameter: list}``); PD's rules read them.
    robot : dict
        The robot file (torque limits [N·m]).
    """
    l2 = result.l2_0_5_deg
    miss = (l2 - paper["l2_0_5_deg"]) / paper["l2_0_5_deg"]
    settle = settling_s(result)
    steady = result.steady_error_deg
    printed = np.asarray(paper["steady_error_deg"], dtype=float)
    steady_ok = np.abs(steady - printed) <= np.maximum(STEADY_TOLERANCE * np.abs(printed), STEADY_FLOOR_DEG)
    out = [
        Statement("L2 0-5 s (Table VI)", abs(miss) <= L2_TOLERANCE, l2, paper["l2_0_5_deg"], miss),
        Statement(
            "settles (text)",
            settle is not None and abs(settle - paper["settles_s"]) <= SETTLE_TOLERANCE_S,
            settle,
            paper["settles_s"],
        ),
        Statement("steady errors (text)", bool(steady_ok.all()), [float(v) for v in steady], list(printed)),
    ]
    limit = np.asarray(robot["torque_limit_nm"], dtype=float)
    peak = np.abs(result.tau_raw).max(axis=0)
    out.append(Statement("no saturation (rule)", bool((peak < limit).all()), [float(v) for v in peak], None))
    if law == "pd":
        kp, kv = np.asarray(gains["kp_nm_per_deg"]), np.asarray(gains["kv_nms_per_deg"])
        rule = kp_rule_nm_per_deg(robot, result.target_deg)
        out += [
            Statement("kv << kp (rule)", bool((kv <= KV_KP_MAX * kp).all()), [float(v) for v in kv / kp], None),
            Statement(
                "kp = 80% tau_max / q(0) (rule)",
                bool((np.abs(kp / rule - 1) <= KP_RULE_TOLERANCE).all()),
                [float(v) for v in kp / rule],
                None,
            ),
        ]
    return out


@dataclass
class Scored:
    """One reading of one law, run and scored."""

    law: str
    reading: tuple
    statements: list
    result: object = field(default=None, repr=False)

    @property
    def met(self) -> int:
        return sum(s.ok for s in self.statements)

    @property
    def l2_miss(self) -> float:
        return abs(self.statements[0].miss)

    @property
    def distance(self) -> float:
        """How far the reading lies from the printed one: Σ |log10(read / printed)| over its changes."""
        return float(sum(c.distance for c in self.reading))

    @property
    def ways(self) -> int:
        """How many kinds of misprint give the reading's values (Σ over its changes): a value
        that several slips of the pen give is the likelier one."""
        return sum(len(c.kinds) for c in self.reading)

    def key(self) -> tuple:
        """The ranking: most statements met, then fewest changes, then the nearest to the
        printed values (a factor 10 before a factor 100), then the most ways to misprint
        it, then the smallest L² miss."""
        return (-self.met, len(self.reading), round(self.distance, 9), -self.ways, self.l2_miss)

    def as_dict(self) -> dict:
        return {
            "law": self.law,
            "changes": [c.label() for c in self.reading],
            "met": self.met,
            "distance": self.distance,
            "of": len(self.statements),
            "statements": [
                {"name": s.name, "ok": s.ok, "value": s.value, "paper": s.paper, "miss": s.miss}
                for s in self.statements
            ],
        }


def rank(scored: list) -> list:
    """``scored`` best first (:meth:`Scored.key`)."""
    return sorted(scored, key=Scored.key)


def chosen(ranked: list) -> Scored:
    """The reading a law is corrected to: the best one (``ranked[0]``) when it meets at least
    :data:`MIN_EVIDENCE` statements more than the printed one, else the printed one.

    One more statement met can be one number fitted to one figure; two are independent evidence.
    """
    printed = next(s for s in ranked if not s.reading)
    return ranked[0] if ranked[0].met - printed.met >= MIN_EVIDENCE else printed


# -- the search -----------------------------------------------------------------------------


def search_law(exp, law: str, printed_law: dict, paper: dict, overrides, max_changes: int = 2, keep=False) -> list:
    """Every reading of one law's printed gains, run and scored, best first (:func:`rank`).

    ``exp`` is the target's experiment (its printed gains), ``overrides`` the plant's
    calibration, ``paper`` the law's figures for the target.
    """
    base = exp.with_controller(law=law)
    out = []
    for reading in readings(candidates(printed_law, law), max_changes):
        if not admissible(reading):
            continue
        changed = apply(base.controller, reading)
        r = batch.run_experiment(base.with_controller(**changed) if changed else base, plant_overrides=overrides)
        prefix = f"{law}."
        gains = {k[len(prefix) :]: changed.get(k, v) for k, v in base.controller.items() if k.startswith(prefix)}
        out.append(Scored(law, reading, statements(r, law, paper, gains, exp.robot), r if keep else None))
    return rank(out)


def search(target_deg=(135.0, 70.0, 110.0), laws=None, max_changes: int = 2, calibration="auto", printed=None):
    """The search on one target: ``{law: [Scored, ...] best first}``.

    ``printed`` replaces :data:`PRINTED` of the target (a reduced candidate set, as the
    tests use: ``{law: {parameter: strings}}``).
    """
    target = tuple(float(v) for v in target_deg)
    printed = printed or PRINTED[target]
    exp = load_experiment(EXPERIMENT_OF[target])
    overrides, _ = calibration_for(exp.robot["name"], calibration)
    figures = terneus_target(load_papers(), target)["results"]
    return {law: search_law(exp, law, printed[law], figures[law], overrides, max_changes) for law in (laws or printed)}


# -- the command ----------------------------------------------------------------------------


def report(found: dict, top: int = 5) -> list:
    """The ranking as lines: per law the printed reading, the ``top`` best, the chosen one."""
    lines = []
    for law, ranked in found.items():
        printed = next(s for s in ranked if not s.reading)
        pick = chosen(ranked)
        lines.append(f"{law}: {len(ranked)} readings; printed meets {printed.met}/{len(printed.statements)}")
        for i, s in enumerate(ranked[:top], 1):
            changes = "; ".join(c.label() for c in s.reading) or "as printed"
            missed = ", ".join(st.name for st in s.statements if not st.ok) or "-"
            lines.append(
                f"  {i}. {s.met}/{len(s.statements)}  L2 {s.statements[0].value:6.2f} "
                f"({100 * s.statements[0].miss:+.1f}%)  {changes}  [missed: {missed}]"
            )
        lines.append(f"  chosen: {'; '.join(c.label() for c in pick.reading) or 'as printed'}")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m rig.studies.misprints", description=__doc__.split("\n\n")[0])
    p.add_argument("--target", default="135,70,110", help="target [deg], comma-separated (default 135,70,110)")
    p.add_argument("--laws", default=None, help="comma-separated laws (default: all four)")
    p.add_argument("--max-changes", type=int, default=2, choices=(1, 2))
    p.add_argument("--top", type=int, default=5, help="readings shown per law (default 5)")
    p.add_argument("--json", action="store_true", help="every reading, scored, as JSON")
    args = p.parse_args(argv)
    target = tuple(float(v) for v in args.target.split(","))
    if target not in PRINTED:
        print(f"misprints: no printed gains for target {list(target)} (known: {list(PRINTED)})", file=sys.stderr)
        return 2
    found = search(target, args.laws.split(",") if args.laws else None, args.max_changes)
    if args.json:
        print(json.dumps({law: [s.as_dict() for s in ranked] for law, ranked in found.items()}, default=float))
    else:
        print("\n".join(report(found, args.top)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
