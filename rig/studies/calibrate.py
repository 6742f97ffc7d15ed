"""``rig calibrate``: fit the 3-DOF plant to the PD steady-state errors of paper 003.

The paper's PD (Table V gains, gravity compensated with the printed g) stops far from its
targets: [0.81, 11.97, 27.19] deg on [45, 45, 90] and [18, 39, 54] deg on [135, 70, 110].
At such a rest the PD's torque kp·q̃ is held by something the controller does not know:
friction, or gravity the controller under-compensates. Two readings (docs/model.md §1.8):

``friction``
    Coulomb = static friction per joint (Fs = Fc, so no stick band), gravity as printed.
    Free: Fc of base, shoulder, elbow.
``gravity``
    The arm is not counterbalanced: the plant's true gravity [a, b] (g2 = a s2 + b s23,
    g3 = b s23) is larger than the printed [1.02, 0.20]; the base (no gravity) keeps a
    Coulomb friction; shoulder and elbow are viscous only. Free: a, b, Fc of the base.

Viscous friction Fv and the Stribeck velocity stay as the robot file has them (ASSUMED;
the steady errors do not determine them). Each reading is fitted with
``scipy.optimize.least_squares`` (bounded, trust-region reflective) to six residuals,
relative errors of the steady errors:

* [45, 45, 90]: the emulated PD run (batch engine, 5 s) against the paper — weight 1;
* [135, 70, 110]: the paper's printed Table V kv (4, 10, 0.2 N·m·s/deg) make the PD so
  slow that no plant reaches the reported rest in 5 s (the base moves at most
  kp·q̃/kv ≈ 3 deg/s), so this target enters through its *static* rest condition: the
  plant must hold the arm where the paper says it stopped, with the PD creeping in from
  below, kp q̃ + ĝ(q) − g(q) = Fc — weight ``--target2-weight`` (default 0.25).

Bounds (ASSUMED plausible): Fc ≤ [3.0, 15.0, 2.56] N·m (20 %, 30 % of the base's and
shoulder's peak torque; the elbow's at most 0.8·kp3 of the HE, so that HE still settles),
a ∈ [1.02, 24.3] N·m (up to (m2·0.25 m + m3·l2)·g0 with the nominal masses),
b ∈ [0.20, 4.66] N·m (up to m3·l3·g0).

The readings are then compared on what they were *not* fitted to: the L² 0–5 s of HE1,
HE2, HE3 and PD on [45, 45, 90] (relative to Tables VI), and the reading with the smaller
RMS error is written to ``config/calibration/<robot>.yaml`` (``--reading`` forces one).
The fit runs the plant with one RK4 substep per sample (the indices agree with five
substeps to ~1e-8 deg) and the written predictions are recomputed with the experiment's
own substeps.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import yaml

from rig.analysis.metrics import relative_pct
from rig.base.gravity import Gravity
from rig.base.robots import config_dir, read_yaml
from rig.engines.batch import run_experiment
from rig.engines.calibration import uncalibrated_overrides
from rig.engines.experiment import load_experiment
from rig.studies.papers import load_papers, terneus_target

T1, T2 = "buap_45_45_90", "buap_135_70_110"
ROBOT = "buap_3dof"
FC_MAX = [3.0, 15.0, 2.56]
A_BOUNDS = (1.02, 24.3)
B_BOUNDS = (0.20, 4.66)
READINGS = ("friction", "gravity")


def default_output() -> Path:
    return config_dir() / "calibration" / f"{ROBOT}.yaml"


# -- the model of a reading -------------------------------------------------------------


def plant_overrides(reading: str, x, base_friction: dict) -> dict:
    """Plant overrides (friction section, true gravity) of a reading's parameter vector."""
    f = {k: [float(v) for v in vals] for k, vals in base_friction.items()}
    if reading == "friction":
        fc = [float(v) for v in x]
        f["coulomb_nm"], f["static_nm"] = list(fc), list(fc)
        return {"friction": f, "gravity_nm": None}
    a, b, fc1 = (float(v) for v in x)
    f["coulomb_nm"] = [fc1, 0.0, 0.0]
    f["static_nm"] = [fc1, 0.0, 0.0]
    return {"friction": f, "gravity_nm": [a, b]}


def bounds(reading: str):
    if reading == "friction":
        return [0.0, 0.0, 0.0], list(FC_MAX)
    return [A_BOUNDS[0], B_BOUNDS[0], 0.0], [A_BOUNDS[1], B_BOUNDS[1], FC_MAX[0]]


def static_rest_error(exp, overrides: dict, guess_deg) -> list:
    """Rest error q̃ [deg] of a PD creeping in from below: kp q̃ + ĝ(q) − g(q) = Fc·sign(q̃).

    Solved with ``scipy.optimize.fsolve`` from ``guess_deg``; g is the plant's true gravity.
    """
    from scipy.optimize import fsolve

    robot = exp.robot
    qd = np.radians(exp.controller["target_deg"])
    kp = np.asarray(exp.controller["pd.kp_nm_per_deg"])
    nominal = robot["nominal_gravity_nm"]
    true = overrides.get("gravity_nm") or nominal
    fc = np.asarray(overrides["friction"]["coulomb_nm"])
    ghat, g = Gravity.of(robot["model"], nominal), Gravity.of(robot["model"], true)

    def f(e_deg):
        q = qd - np.radians(e_deg)
        hold = kp * e_deg + ghat.torque_nm(q) - g.torque_nm(q)
        return hold - fc * np.sign(np.asarray(guess_deg))

    sol, _info, _ok, _ = fsolve(f, np.asarray(guess_deg, dtype=float), full_output=True)
    return [float(v) for v in sol]


class Problem:
    """Residuals of one reading, with the runs cached."""

    def __init__(self, reading, target2_weight, substeps=1, progress=None):
        self.reading = reading
        self.w2 = float(target2_weight)
        self.substeps = substeps
        self.progress = progress
        self.t1 = load_experiment(T1).with_controller(law="pd")
        self.t2 = load_experiment(T2).with_controller(law="pd")
        papers = load_papers()
        self.paper = {
            T1: terneus_target(papers, self.t1.controller["target_deg"]),
            T2: terneus_target(papers, self.t2.controller["target_deg"]),
        }
        self.e1 = self.paper[T1]["results"]["pd"]["steady_error_deg"]
        self.e2 = self.paper[T2]["results"]["pd"]["steady_error_deg"]
        # The fit starts from the uncalibrated MODEL plant (the calibration file's own section).
        self.uncalibrated = uncalibrated_overrides(default_output())
        self.base_friction = self.uncalibrated["friction"]
        self.runs = 0
        self._cache = {}

    def overrides(self, x):
        ov = plant_overrides(self.reading, x, self.base_friction)
        if ov["gravity_nm"] is None:  # the printed gravity, not the experiment file's calibrated one
            ov["gravity_nm"] = self.uncalibrated["gravity_nm"]
        return ov

    def simulate(self, x, exp=None, law="pd", substeps=None):
        key = (tuple(float(v) for v in x), law, (exp or self.t1).path, substeps or self.substeps)
        if key not in self._cache:
            self.runs += 1
            if self.progress:
                self.progress(self.reading, self.runs)
            self._cache[key] = run_experiment(
                exp or self.t1, law=law, plant_overrides=self.overrides(x), substeps=substeps or self.substeps
            )
        return self._cache[key]

    def parts(self, x):
        sim = self.simulate(x).steady_error_deg
        r1 = [(s - p) / abs(p) for s, p in zip(sim, self.e1)]
        st = static_rest_error(self.t2, self.overrides(x), self.e2)
        r2 = [(s - p) / abs(p) for s, p in zip(st, self.e2)]
        return [float(v) for v in sim], r1, st, r2

    def residuals(self, x):
        _, r1, _, r2 = self.parts(x)
        return r1 + [math.sqrt(self.w2) * r for r in r2]

    def start(self):
        """Initial guess from the static rest conditions of [45, 45, 90]."""
        kp = self.t1.controller["pd.kp_nm_per_deg"]
        hold = [k * e for k, e in zip(kp, self.e1)]
        if self.reading == "friction":
            return [min(h, m * 0.99) for h, m in zip(hold, FC_MAX)]
        qd = [math.radians(v) for v in self.t1.controller["target_deg"]]
        q = [t - math.radians(e) for t, e in zip(qd, self.e1)]
        db = hold[2] / math.sin(q[1] + q[2])
        da = (hold[1] - db * math.sin(q[1] + q[2])) / math.sin(q[1])
        nom = self.t1.robot["nominal_gravity_nm"]
        lo, hi = bounds("gravity")
        x = [nom[0] + da, nom[1] + db, hold[0]]
        return [min(max(v, l + 1e-6), h - 1e-6) for v, l, h in zip(x, lo, hi)]


def fit(reading, target2_weight, max_evals=40, progress=None):
    """Least-squares fit of one reading; returns (problem, x, scipy result)."""
    from scipy.optimize import least_squares

    prob = Problem(reading, target2_weight, progress=progress)
    lo, hi = bounds(reading)
    res = least_squares(
        prob.residuals, prob.start(), bounds=(lo, hi), method="trf", diff_step=1e-3, x_scale="jac", max_nfev=max_evals
    )
    return prob, [float(v) for v in res.x], res


def _sig(x, digits=5):
    return float(f"{x:.{digits}g}")


def validate(prob, x, substeps=None) -> dict:
    """L² 0–5 s and steady errors of HE1–3 and PD on [45, 45, 90] against Table VI."""
    out = {}
    res = prob.paper[T1]["results"]
    for law in ("he1", "he2", "he3", "pd"):
        r = prob.simulate(x, law=law, substeps=substeps)
        out[law] = {
            "l2_0_5_deg": r.l2_0_5_deg,
            "paper_l2_0_5_deg": res[law]["l2_0_5_deg"],
            "l2_0_5_rel_pct": relative_pct(r.l2_0_5_deg, res[law]["l2_0_5_deg"]),
            "steady_error_deg": [float(v) for v in r.steady_error_deg],
            "paper_steady_error_deg": list(res[law]["steady_error_deg"]),
        }
    out["score_rms_pct"] = math.sqrt(sum(out[k]["l2_0_5_rel_pct"] ** 2 for k in ("he1", "he2", "he3", "pd")) / 4)
    return out


def report_reading(prob, x, res, elapsed) -> dict:
    sim, r1, st, r2 = prob.parts(x)
    names = {
        "friction": ["coulomb_base_nm", "coulomb_shoulder_nm", "coulomb_elbow_nm"],
        "gravity": ["gravity_a_nm", "gravity_b_nm", "coulomb_base_nm"],
    }[prob.reading]
    return {
        "reading": prob.reading,
        "parameters": dict(zip(names, x)),
        "overrides": prob.overrides(x),
        "pd_45_45_90": {
            "emulated_steady_error_deg": sim,
            "paper_steady_error_deg": list(prob.e1),
            "residual_pct": [100 * v for v in r1],
        },
        "pd_135_70_110_static": {
            "rest_error_deg": st,
            "paper_steady_error_deg": list(prob.e2),
            "residual_pct": [100 * v for v in r2],
        },
        "cost": float(res.cost),
        "nfev": int(res.nfev),
        "status": int(res.status),
        "plant_runs": prob.runs,
        "seconds": elapsed,
    }


def calibrate(
    reading: str = "auto",
    target2_weight: float = 0.25,
    max_evals: int = 40,
    out=None,
    write: bool = True,
    progress=None,
) -> dict:
    """Fit the readings, compare them on the HE indices, write the chosen one; the report.

    ``reading``: ``auto`` (fit both, keep the one with the smaller validation RMS) or one
    of :data:`READINGS`; ``out``: the calibration file (default :func:`default_output`);
    ``progress(reading, plant_runs)`` is called at every plant run.
    """
    fits = {}
    for name in READINGS if reading == "auto" else (reading,):
        t0 = time.perf_counter()
        prob, x, res = fit(name, target2_weight, max_evals, progress)
        x = [_sig(v) for v in x]  # what gets written is what gets reported
        rep = report_reading(prob, x, res, 0.0)
        rep["validation"] = validate(prob, x)
        rep["seconds"] = round(time.perf_counter() - t0, 1)
        fits[name] = (prob, x, rep)
    chosen = min(fits, key=lambda k: fits[k][2]["validation"]["score_rms_pct"]) if reading == "auto" else reading
    prob, x, rep = fits[chosen]
    # The predictions stored with the calibration, at the experiment's own substeps.
    final = prob.simulate(x, substeps=prob.t1.plant["substeps"])
    rep["stored_prediction"] = {
        "config": T1,
        "law": "pd",
        "substeps": prob.t1.plant["substeps"],
        "steady_error_deg": [float(v) for v in final.steady_error_deg],
        "l2_0_5_deg": final.l2_0_5_deg,
        "l2_4_5_deg": final.l2_4_5_deg,
    }
    report = {"chosen": chosen, "target2_weight": target2_weight, "readings": {k: v[2] for k, v in fits.items()}}
    if write:
        out = out or default_output()
        write_calibration(out, report)
        report["written"] = str(out)
    return report


def write_calibration(path, report) -> None:
    rep = report["readings"][report["chosen"]]
    ov = rep["overrides"]
    doc = {
        "robot": ROBOT,
        "reading": report["chosen"],
        "friction": ov["friction"],
        "gravity_nm": ov["gravity_nm"],
        "fit": {
            "method": "scipy.optimize.least_squares (trf, bounded), relative residuals of PD steady errors",
            "free_parameters": rep["parameters"],
            "bounds": {"coulomb_nm_max": FC_MAX, "gravity_a_nm": list(A_BOUNDS), "gravity_b_nm": list(B_BOUNDS)},
            "target2_weight": report["target2_weight"],
            "pd_45_45_90": rep["pd_45_45_90"],
            "pd_135_70_110_static": rep["pd_135_70_110_static"],
            "validation_45_45_90": {k: v for k, v in rep["validation"].items()},
            "stored_prediction": rep["stored_prediction"],
        },
        "uncalibrated": _uncalibrated_section(),
        "alternatives": {
            k: {
                "parameters": v["parameters"],
                "pd_45_45_90_residual_pct": v["pd_45_45_90"]["residual_pct"],
                "pd_135_70_110_static_residual_pct": v["pd_135_70_110_static"]["residual_pct"],
                "validation_score_rms_pct": v["validation"]["score_rms_pct"],
            }
            for k, v in report["readings"].items()
            if k != report["chosen"]
        },
    }
    header = (
        f"# Plant calibration of {ROBOT}, written by `rig calibrate` (rig/studies/calibrate.py); do not edit by hand.\n"
        "# friction: the robot file's friction section to use; gravity_nm: the plant's TRUE gravity\n"
        "# coefficients [a, b] of g2 = a sin q2 + b sin(q2+q3), g3 = b sin(q2+q3) (robot_sim_node's\n"
        "# gravity_nm parameter; null = the printed one). The controller keeps compensating the\n"
        "# printed [1.02, 0.20]. The robot file's friction and the experiment files' gravity_nm hold these\n"
        "# values (the calibrated rig is the default); uncalibrated: the MODEL plant (docs/model.md §1.8)\n"
        "# that --calibration none runs (gravity_nm null: the printed one).\n"
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump(_plain(doc), sort_keys=False, default_flow_style=None, width=110))


def _uncalibrated_section() -> dict:
    """The stored calibration's ``uncalibrated`` section, as it is (the MODEL plant, kept on rewrite)."""
    return read_yaml(default_output())["uncalibrated"]


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float):
        return float(obj)
    if hasattr(obj, "item"):
        return obj.item()
    return obj
