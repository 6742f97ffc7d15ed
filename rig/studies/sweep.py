"""``rig sweep SPEC.yaml``: gain sweeps and Monte Carlo studies on the batch engine.

A spec (YAML, :func:`load_spec`; ``docs/sweeps.md`` documents every key) names the
experiment file(s), the target(s), the law(s), the duration, the plant calibration, the
stochastic influences and their seeds, and the parameters to vary — a full grid, or
``count`` random points drawn with a seeded generator. The sweep expands into runs:

    cases (experiment × target × law)  ×  points (the baseline, then the varied values)  ×  seeds

Every run goes through one function, :func:`_run_one` (a run dict → a table row; the
engine call itself is :func:`_result_of`), and runs are handed to workers in chunks
through :func:`_run_chunk`, so a faster engine (e.g. one that runs a whole chunk at
once) is swapped in at one place. The workers are any ``concurrent.futures.Executor``:
a process pool (default, ``--workers N``), a Dask cluster (``--scheduler
tcp://host:8786``, or ``--scheduler local`` for a LocalCluster on this machine) through
``Client.get_executor()``, or this process (``--workers 0``). One loop drives them all.

Results go to ``OUT/results.parquet`` (and ``results.csv`` with ``--csv``), one row per
run: its identity (``run_key``, a hash of everything that determines the run), the
varied values, L² 0–5 s and 4–5 s, steady errors, peak torques, saturation fractions
and a ``status`` (``ok``; ``diverged``: the arm left its joint travel; ``nan``:
non-finite state; ``error``: the engine raised). Rows are flushed to ``OUT/parts/`` as
they arrive, so an interrupted sweep loses nothing finished; ``--resume`` skips every
run whose ``run_key`` is already in the output.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import copy
import hashlib
import json
import math
import os
import re
import socket
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from rig.base.errors import ConfigError

#: Top-level keys of a spec.
SPEC_KEYS = ("name", "robot", "experiments", "laws", "targets", "duration_s", "calibration", "substeps",
             "influences", "seeds", "baseline", "sample", "count", "seed", "parameters", "objective", "best",
             "plots")
#: How a parameter's values are given: grids (usable by both samplers) and random draws.
GRID_KINDS = ("values", "linspace", "logspace")
RANDOM_KINDS = ("uniform", "loguniform")
#: Parameters that are not gains.
PLANT_PARAMETERS = ("friction_scale",)
INFLUENCE_PARAMETERS = ("q0_dither_counts", "friction_variation", "torque_noise_frac")
#: Columns that may be ranked and plotted.
INDEX_COLUMNS = ("l2_0_5_deg", "l2_4_5_deg")
#: Columns that differ between two executions of the same run (excluded when tables are compared).
TIMING_COLUMNS = ("wall_s", "worker")
STATUSES = ("ok", "diverged", "nan", "error")
RESULTS = "results.parquet"
PARTS = "parts"
_PARAM_RE = re.compile(r"^([a-z_0-9]+)(?:\[(\d+)\])?$")


# -- the spec --------------------------------------------------------------------------------

@dataclass
class Parameter:
    """One varied quantity: ``name`` as written in the spec (``kv_nm[0]``)."""

    name: str
    key: str                 # kv_nm, target_deg, friction_scale, torque_noise_frac, ...
    joint: int | None
    kind: str                # values | linspace | logspace | uniform | loguniform
    args: list

    def grid(self) -> list:
        if self.kind == "values":
            return list(self.args)
        import numpy as np

        lo, hi, num = self.args
        pts = np.linspace(lo, hi, num) if self.kind == "linspace" else np.geomspace(lo, hi, num)
        return [float(v) for v in pts]

    def draw(self, rng):
        if self.kind in GRID_KINDS:
            g = self.grid()
            return g[int(rng.integers(len(g)))]
        lo, hi = self.args
        if self.kind == "uniform":
            return float(rng.uniform(lo, hi))
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


@dataclass
class Spec:
    path: str
    name: str
    robot: dict
    experiments: list            # [(label, Experiment)]
    laws: list | None            # None: each experiment's own law
    targets: list | None         # None: each experiment's own target
    duration_s: float
    calibration: str
    overrides: dict | None
    substeps: int | None
    influences: dict
    seeds: list
    baseline: bool
    sample: str
    count: int
    sample_seed: int
    parameters: list             # [Parameter]
    objective: str
    best: int
    heatmap: list | None         # [x, y] parameter names
    plot_index: list             # the indices drawn as heatmaps
    raw: dict = field(default_factory=dict)


def _err(path, key, problem):
    return ConfigError(path, key, problem)


def _number(path, key, v, lo=None, hi=None, integer=False, positive=False):
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and integer:
        ok = float(v).is_integer()
    if not ok:
        raise _err(path, key, f"expected {'an integer' if integer else 'a finite number'}, got {v!r}")
    if positive and not v > 0:
        raise _err(path, key, f"must be > 0, got {v!r}")
    if lo is not None and v < lo or hi is not None and v > hi:
        raise _err(path, key, f"must lie in [{lo}, {hi}], got {v!r}")
    return int(v) if integer else float(v)


def _list(path, key, v, nonempty=True):
    if not isinstance(v, list) or (nonempty and not v):
        raise _err(path, key, f"expected a {'non-empty ' if nonempty else ''}list, got {v!r}")
    return v


def load_spec(source) -> Spec:
    """Read and validate a sweep spec (a YAML path, or its mapping).

    Raises
    ------
    ConfigError
        One line naming the spec file, the key (``parameters.kv_nm[0]``) and the problem.
    """
    from controller_node.laws import GAIN_KEYS, LAWS

    from rig.engines.batch import Influences
    from rig.engines.experiment import resolve
    from rig.engines.calibration import calibration_for
    from rig.base.robots import read_yaml

    if isinstance(source, dict):
        path, data = "<spec>", copy.deepcopy(source)
    else:
        path = str(source)
        data = read_yaml(source)
    if not isinstance(data, dict):
        raise _err(path, "-", "expected a mapping of spec keys")
    for k in data:
        if k not in SPEC_KEYS:
            raise _err(path, str(k), f"unknown key (known: {', '.join(SPEC_KEYS)})")

    name = data.get("name", Path(path).stem if path != "<spec>" else "sweep")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise _err(path, "name", f"expected a name of letters, digits, '_', '.', '-', got {name!r}")

    # experiments
    if "experiments" not in data:
        raise _err(path, "experiments", "missing: name the experiment file(s), e.g. [buap_45_45_90]")
    exps_raw = data["experiments"]
    if isinstance(exps_raw, str):
        exps_raw = [exps_raw]
    _list(path, "experiments", exps_raw)
    experiments = []
    for i, e in enumerate(exps_raw):
        key = f"experiments[{i}]"
        if not isinstance(e, str):
            raise _err(path, key, f"expected an experiment file name or path, got {e!r}")
        p = resolve(e)
        if not isinstance(source, dict) and not p.is_file():
            p2 = Path(path).parent / e
            p = p2 if p2.is_file() else p
        if not p.is_file():
            raise _err(path, key, f"no experiment file {e!r} (a path, or a name under config/)")
        from rig.engines.experiment import load_experiment

        try:
            exp = load_experiment(p)
        except ConfigError as exc:
            raise _err(path, key, f"{exc}") from None
        experiments.append((Path(e).stem, exp))
    labels = [lab for lab, _ in experiments]
    if len(set(labels)) != len(labels):
        raise _err(path, "experiments", f"an experiment is named twice: {labels}")
    robots = {exp.robot["name"] for _, exp in experiments}
    if len(robots) > 1:
        raise _err(path, "experiments", f"every experiment of a sweep must use one robot, got {sorted(robots)}")
    robot = experiments[0][1].robot
    if "robot" in data and data["robot"] != robot["name"]:
        raise _err(path, "robot", f"the experiments use robot {robot['name']!r}, not {data['robot']!r}")
    n = robot["n"]

    # laws
    laws = None
    if "laws" in data:
        laws = data["laws"]
        if isinstance(laws, str):
            laws = [laws]
        _list(path, "laws", laws)
        for i, law in enumerate(laws):
            if law not in LAWS:
                raise _err(path, f"laws[{i}]", f"unknown law {law!r} (known: {', '.join(LAWS)})")
        if len(set(laws)) != len(laws):
            raise _err(path, "laws", f"a law is named twice: {laws}")
    all_laws = laws or sorted({exp.controller["law"] for _, exp in experiments})

    # targets
    targets = None
    if "targets" in data:
        targets = _list(path, "targets", data["targets"])
        out = []
        for i, t in enumerate(targets):
            key = f"targets[{i}]"
            if not isinstance(t, list) or len(t) != n:
                raise _err(path, key, f"expected a list of {n} angles [deg], got {t!r}")
            t = [_number(path, key, v) for v in t]
            for j, (v, lo, hi) in enumerate(zip(t, robot["position_min_deg"], robot["position_max_deg"])):
                if not lo <= v <= hi:
                    raise _err(path, key, f"{robot['joint_names'][j]} target {v} deg is outside its travel "
                                          f"[{lo}, {hi}] deg")
            out.append(t)
        targets = out

    duration = _number(path, "duration_s", data.get("duration_s", 5.0), positive=True)
    if duration > 600:
        raise _err(path, "duration_s", f"at most 600 s per run, got {duration}")

    calibration = data.get("calibration", "auto")
    if not isinstance(calibration, str):
        raise _err(path, "calibration", f"expected auto, none or a file path, got {calibration!r}")
    cal_choice = calibration
    if calibration not in ("auto", "none"):
        cp = Path(calibration)
        if not cp.is_file() and path != "<spec>" and (Path(path).parent / cp).is_file():
            cp = Path(path).parent / cp
        if not cp.is_file():
            raise _err(path, "calibration", f"no calibration file {calibration!r}")
        cal_choice = str(cp)
    try:
        overrides, cal_path = calibration_for(robot["name"], cal_choice)
    except ConfigError as exc:
        raise _err(path, "calibration", str(exc)) from None
    if cal_choice not in ("auto", "none") and overrides is None:
        raise _err(path, "calibration", f"{calibration} is not a calibration of robot {robot['name']}")
    if overrides is not None:
        overrides = {"friction": overrides["friction"], "gravity_nm": overrides["gravity_nm"]}

    substeps = None
    if "substeps" in data:
        substeps = _number(path, "substeps", data["substeps"], lo=1, hi=1000, integer=True)

    infl = data.get("influences") or {}
    if not isinstance(infl, dict):
        raise _err(path, "influences", f"expected a mapping of influences, got {infl!r}")
    for k, v in infl.items():
        if k not in INFLUENCE_PARAMETERS:
            raise _err(path, f"influences.{k}", f"unknown influence (known: {', '.join(INFLUENCE_PARAMETERS)})")
        _number(path, f"influences.{k}", v, lo=0.0, hi=1.0 if k == "q0_dither_counts" else None)
    infl = {k: float(v) for k, v in infl.items()}
    try:
        Influences.of(infl)
    except ValueError as exc:
        raise _err(path, "influences", str(exc)) from None

    seeds_raw = data.get("seeds", [0])
    if isinstance(seeds_raw, dict):
        unknown = set(seeds_raw) - {"start", "count"}
        if unknown:
            raise _err(path, f"seeds.{min(unknown)}", "unknown key (known: start, count)")
        start = _number(path, "seeds.start", seeds_raw.get("start", 0), lo=0, integer=True)
        if "count" not in seeds_raw:
            raise _err(path, "seeds.count", "missing")
        cnt = _number(path, "seeds.count", seeds_raw["count"], lo=1, hi=100000, integer=True)
        seeds = list(range(start, start + cnt))
    else:
        if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
            seeds_raw = [seeds_raw]
        _list(path, "seeds", seeds_raw)
        seeds = [_number(path, f"seeds[{i}]", s, lo=0, integer=True) for i, s in enumerate(seeds_raw)]
        if len(set(seeds)) != len(seeds):
            raise _err(path, "seeds", f"a seed is named twice: {seeds}")

    baseline = data.get("baseline", True)
    if not isinstance(baseline, bool):
        raise _err(path, "baseline", f"expected true or false, got {baseline!r}")

    sample = data.get("sample", "grid")
    if sample not in ("grid", "random"):
        raise _err(path, "sample", f"expected grid or random, got {sample!r}")
    count = 0
    sample_seed = 0
    if sample == "random":
        if "count" not in data:
            raise _err(path, "count", "missing: how many random points (sample: random)")
        count = _number(path, "count", data["count"], lo=1, hi=10_000_000, integer=True)
        sample_seed = _number(path, "seed", data.get("seed", 0), lo=0, integer=True)
    else:
        for k in ("count", "seed"):
            if k in data:
                raise _err(path, k, "only for sample: random (a grid is every combination)")

    # parameters
    params_raw = data.get("parameters") or {}
    if not isinstance(params_raw, dict):
        raise _err(path, "parameters", f"expected a mapping of parameter names to values, got {params_raw!r}")
    gain_keys = {}
    for law in all_laws:
        gain_keys[law] = set(GAIN_KEYS[law][1])
    known_gains = sorted(set().union(*gain_keys.values()))
    parameters = []
    for pname, body in params_raw.items():
        key = f"parameters.{pname}"
        m = _PARAM_RE.match(str(pname))
        if not m:
            raise _err(path, key, "expected a name like kv_nm[0], target_deg[1], friction_scale")
        base, joint = m.group(1), m.group(2)
        joint = None if joint is None else int(joint)
        if base in PLANT_PARAMETERS or base in INFLUENCE_PARAMETERS:
            if joint is not None:
                raise _err(path, key, f"{base} is one number, not per joint")
        elif base == "target_deg" or any(base in ks for _, ks in GAIN_KEYS.values()):
            if joint is None:
                raise _err(path, key, f"name a joint: {base}[0] .. {base}[{n - 1}]")
            if joint >= n:
                raise _err(path, key, f"joint index {joint} out of range (the robot has {n} joints: 0..{n - 1})")
            missing = [law for law in all_laws if base != "target_deg" and base not in gain_keys[law]]
            if missing:
                raise _err(path, key, f"{base} is not a gain of law {missing[0]} "
                                      f"(its gains: {', '.join(sorted(gain_keys[missing[0]]))})")
        else:
            raise _err(path, key, "unknown parameter (gains of the swept laws: " + ", ".join(known_gains)
                       + "; target_deg[j], friction_scale, " + ", ".join(INFLUENCE_PARAMETERS) + ")")
        if not isinstance(body, dict) or len(body) != 1:
            raise _err(path, key, "expected exactly one of values: [...], linspace: [lo, hi, num], "
                                  "logspace: [lo, hi, num], uniform: [lo, hi], loguniform: [lo, hi]")
        (kind, args), = body.items()
        kkey = f"{key}.{kind}"
        if kind not in GRID_KINDS + RANDOM_KINDS:
            raise _err(path, kkey, "unknown kind (known: " + ", ".join(GRID_KINDS + RANDOM_KINDS) + ")")
        if kind in RANDOM_KINDS and sample != "random":
            raise _err(path, kkey, f"{kind} draws random values: it needs sample: random")
        _list(path, kkey, args)
        if kind == "values":
            args = [_number(path, kkey, v) for v in args]
            if len(set(args)) != len(args):
                raise _err(path, kkey, f"a value is given twice: {args}")
        elif kind in ("linspace", "logspace"):
            if len(args) != 3:
                raise _err(path, kkey, f"expected [lo, hi, num], got {args!r}")
            args = [_number(path, kkey, args[0]), _number(path, kkey, args[1]),
                    _number(path, kkey, args[2], lo=1, hi=100000, integer=True)]
            if args[2] > 1 and args[0] == args[1]:
                raise _err(path, kkey, "lo == hi gives one value num times")
        else:
            if len(args) != 2:
                raise _err(path, kkey, f"expected [lo, hi], got {args!r}")
            args = [_number(path, kkey, args[0]), _number(path, kkey, args[1])]
            if not args[0] < args[1]:
                raise _err(path, kkey, f"expected lo < hi, got {args}")
        if kind in ("logspace", "loguniform") and not min(args[:2]) > 0:
            raise _err(path, kkey, f"a log scale needs values > 0, got {args[:2]}")
        par = Parameter(str(pname), base, joint, kind, args)
        vals = par.grid() if kind in GRID_KINDS else args
        _check_range(path, kkey, par, vals, robot)
        parameters.append(par)
    if sample == "random" and not parameters:
        raise _err(path, "parameters", "sample: random needs at least one parameter to draw")
    if len(seeds) > 1 and not any(v > 0 for v in infl.values()) and not any(
            p.key in INFLUENCE_PARAMETERS for p in parameters):
        raise _err(path, "seeds", "several seeds with every influence off give identical runs: "
                                  "set influences, or one seed")

    objective = data.get("objective", "l2_0_5_deg")
    if objective not in INDEX_COLUMNS:
        raise _err(path, "objective", f"expected one of {', '.join(INDEX_COLUMNS)}, got {objective!r}")
    if objective == "l2_4_5_deg" and duration < 5.0:
        raise _err(path, "objective", f"l2_4_5_deg needs duration_s >= 5 (the 4-5 s window), got {duration}")
    best = _number(path, "best", data.get("best", 5), lo=1, hi=1000, integer=True)

    plots = data.get("plots") or {}
    if not isinstance(plots, dict):
        raise _err(path, "plots", f"expected a mapping (heatmap: [X, Y], index: NAME), got {plots!r}")
    for k in plots:
        if k not in ("heatmap", "index"):
            raise _err(path, f"plots.{k}", "unknown key (known: heatmap, index)")
    heatmap = plots.get("heatmap")
    names = [p.name for p in parameters]
    if heatmap is not None:
        if not isinstance(heatmap, list) or len(heatmap) != 2 or len(set(heatmap)) != 2:
            raise _err(path, "plots.heatmap", f"expected two different varied parameters [X, Y], got {heatmap!r}")
        for i, h in enumerate(heatmap):
            if h not in names:
                raise _err(path, f"plots.heatmap[{i}]", f"{h!r} is not a varied parameter (varied: {names})")
    elif len(names) >= 2:
        heatmap = names[:2]
    plot_index = plots.get("index", objective)
    plot_index = [plot_index] if isinstance(plot_index, str) else plot_index
    if not isinstance(plot_index, list) or not plot_index:
        raise _err(path, "plots.index", f"expected an index or a list of them, got {plot_index!r}")
    for i, pi in enumerate(plot_index):
        if pi not in INDEX_COLUMNS:
            raise _err(path, f"plots.index[{i}]" if len(plot_index) > 1 else "plots.index",
                       f"expected one of {', '.join(INDEX_COLUMNS)}, got {pi!r}")
        if pi == "l2_4_5_deg" and duration < 5.0:
            raise _err(path, "plots.index", f"l2_4_5_deg needs duration_s >= 5 (the 4-5 s window), got {duration}")

    spec = Spec(path=path, name=name, robot=robot, experiments=experiments, laws=laws, targets=targets,
                duration_s=duration, calibration=cal_path or "none", overrides=overrides, substeps=substeps,
                influences=infl, seeds=seeds, baseline=baseline, sample=sample, count=count,
                sample_seed=sample_seed, parameters=parameters, objective=objective, best=best, heatmap=heatmap,
                plot_index=plot_index, raw=data)
    # Every case must be a valid experiment (law, target) before anything runs.
    for label, exp in experiments:
        for law in laws or [exp.controller["law"]]:
            for i, t in enumerate(targets or [exp.controller["target_deg"]]):
                try:
                    exp.with_controller(law=law, target_deg=list(t))
                except ConfigError as exc:
                    raise _err(path, f"targets[{i}]" if targets else "laws", exc.problem) from None
    return spec


def _check_range(path, key, par, values, robot):
    for v in values:
        if par.key == "target_deg":
            lo, hi = robot["position_min_deg"][par.joint], robot["position_max_deg"][par.joint]
            if not lo <= v <= hi:
                raise _err(path, key, f"{robot['joint_names'][par.joint]} target {v} deg is outside its travel "
                                      f"[{lo}, {hi}] deg")
        elif par.key == "friction_scale":
            if not 0.0 <= v <= 100.0:
                raise _err(path, key, f"friction_scale must lie in [0, 100], got {v}")
        elif par.key == "q0_dither_counts":
            if not 0.0 <= v <= 1.0:
                raise _err(path, key, f"q0_dither_counts must lie in [0, 1] (counts), got {v}")
        elif v < 0:
            raise _err(path, key, f"{par.key} must be >= 0, got {v}")


# -- expansion into runs ------------------------------------------------------------------------

def points(spec: Spec) -> list:
    """The varied values of every point, in order: ``[{name: value}, ...]`` (grid or random)."""
    import itertools

    import numpy as np

    if not spec.parameters:
        return [] if spec.baseline else [{}]
    if spec.sample == "grid":
        grids = [p.grid() for p in spec.parameters]
        return [dict(zip((p.name for p in spec.parameters), combo)) for combo in itertools.product(*grids)]
    rng = np.random.default_rng(spec.sample_seed)
    # Point by point: a larger count keeps the first points (and --resume reuses their runs).
    return [{p.name: p.draw(rng) for p in spec.parameters} for _ in range(spec.count)]


def _digest(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def expand(spec: Spec) -> list:
    """Every run of the sweep, in order; each a self-contained dict that :func:`_run_one` takes."""
    from controller_node.laws import GAIN_KEYS

    pts = points(spec)
    runs = []
    for label, exp in spec.experiments:
        exp_digest = _digest({"robot": exp.robot["name"], "controller": exp.controller, "plant": exp.plant})
        for target in spec.targets or [exp.controller["target_deg"]]:
            for law in spec.laws or [exp.controller["law"]]:
                group, keys = GAIN_KEYS[law]
                todo = ([(-1, {})] if spec.baseline else []) + list(enumerate(pts))
                for point, values in todo:
                    controller = {"law": law, "target_deg": [float(v) for v in target]}
                    for k in keys:
                        controller[f"{group}.{k}"] = [float(v) for v in exp.controller[f"{group}.{k}"]]
                    friction_scale = float(exp.plant["friction_scale"])
                    infl = dict(spec.influences)
                    for name, v in values.items():
                        par = next(p for p in spec.parameters if p.name == name)
                        if par.key == "target_deg":
                            controller["target_deg"][par.joint] = float(v)
                        elif par.key == "friction_scale":
                            friction_scale = float(v)
                        elif par.key in INFLUENCE_PARAMETERS:
                            infl[par.key] = float(v)
                        else:
                            controller[f"{group}.{par.key}"][par.joint] = float(v)
                    for seed in spec.seeds:
                        run = {
                            "run_id": len(runs), "point": point, "experiment": label, "law": law,
                            "seed": int(seed), "values": dict(values), "controller": controller,
                            "friction_scale": friction_scale, "influences": infl,
                            "duration_s": spec.duration_s, "substeps": spec.substeps,
                            "overrides": spec.overrides,
                        }
                        ident = {k: run[k] for k in ("law", "seed", "controller", "friction_scale", "influences",
                                                     "duration_s", "substeps", "overrides")}
                        ident["experiment"] = exp_digest
                        ident["values"] = run["values"]  # baseline ({}) and a grid point equal to it stay apart
                        run["run_key"] = _digest(ident)[:20]
                        run["exp"] = exp
                        runs.append(run)
    return runs


# -- one run ----------------------------------------------------------------------------------

def _experiment_of(run):
    """The Experiment a run describes (law, target, gains and friction scale applied)."""
    exp = run["exp"].with_controller(**run["controller"])
    if run["friction_scale"] != exp.plant["friction_scale"]:
        exp = replace(exp, plant={**exp.plant, "friction_scale": run["friction_scale"]})
    return exp


def _result_of(run):
    """The engine call: a run dict → :class:`rig.engines.batch.Result` (used for rows and for bags)."""
    from rig.engines.batch import run_experiment

    return run_experiment(_experiment_of(run), duration_s=run["duration_s"], seed=run["seed"],
                          influences=run["influences"] or None, plant_overrides=run["overrides"],
                          substeps=run["substeps"])


def _row_head(run) -> dict:
    row = {"run_id": run["run_id"], "run_key": run["run_key"], "point": run["point"],
           "experiment": run["experiment"], "law": run["law"], "seed": run["seed"]}
    for j, v in enumerate(run["controller"]["target_deg"]):
        row[f"target_deg[{j}]"] = v
    row.update(run["values"])
    return row


def measure(result, robot) -> dict:
    """Status and indices of one :class:`rig.engines.batch.Result` (a row's measured part)."""
    import numpy as np

    out = {"status": "ok", "message": None}
    arrays = (result.q, result.qd, result.tau_applied, result.q_final, result.qd_final)
    finite = all(np.isfinite(a).all() for a in arrays)
    n = len(robot["joint_names"])
    if not finite:
        bad = ~(np.isfinite(result.q).all(axis=1) & np.isfinite(result.qd).all(axis=1))
        k = int(np.argmax(bad)) if bad.any() else len(result.t)
        out.update(status="nan", message=f"non-finite state from t = {k * result.period_s:.4f} s")
        out.update({"l2_0_5_deg": None, "l2_4_5_deg": None})
        for j in range(n):
            out[f"steady_error_deg[{j}]"] = None
            out[f"peak_tau_nm[{j}]"] = None
            out[f"sat_frac[{j}]"] = None
        return out
    deg = np.degrees(np.vstack([result.q, result.q_final[None, :]]))
    lo, hi = np.asarray(robot["position_min_deg"]), np.asarray(robot["position_max_deg"])
    outside = (deg < lo - 1e-9) | (deg > hi + 1e-9)
    if outside.any():
        k, j = map(int, np.argwhere(outside)[0])
        far = deg[:, j][np.argmax(np.abs(deg[:, j]))]
        out.update(status="diverged",
                   message=f"{robot['joint_names'][j]} left its travel [{lo[j]:g}, {hi[j]:g}] deg at "
                           f"t = {k * result.period_s:.3f} s (reached {far:.1f} deg)")
    idx = result.indices()
    out["l2_0_5_deg"], out["l2_4_5_deg"] = idx["l2_0_5_deg"], idx["l2_4_5_deg"]
    limit = np.asarray(robot["torque_limit_nm"], dtype=float)
    peak = np.abs(result.tau_applied).max(axis=0)
    sat = (np.abs(result.tau_raw) >= limit[None, :]).mean(axis=0)
    for j in range(n):
        out[f"steady_error_deg[{j}]"] = float(idx["steady_error_deg"][j])
        out[f"peak_tau_nm[{j}]"] = float(peak[j])
        out[f"sat_frac[{j}]"] = float(sat[j])
    return out


def _one_line(exc) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{type(exc).__name__}: {text}"[:300]


def _run_one(run) -> dict:
    """One run → one table row. Never raises: an engine failure is a row with status ``error``."""
    t0 = time.perf_counter()
    row = _row_head(run)
    try:
        result = _result_of(run)
        row.update(measure(result, run["exp"].robot))
        row["gains"] = json.dumps(result.gains, separators=(",", ":"))
    except Exception as exc:  # noqa: BLE001 - recorded in the table, not dropped
        row.update(status="error", message=_one_line(exc))
        row["gains"] = None
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _run_chunk(runs) -> list:
    """What a worker executes: a chunk of runs → their rows (the place to swap in a batched engine)."""
    return [_run_one(r) for r in runs]


# -- the table ----------------------------------------------------------------------------------

def columns(spec: Spec) -> list:
    """(name, arrow type name) of every column, in table order."""
    n = spec.robot["n"]
    cols = [("run_id", "int64"), ("run_key", "string"), ("point", "int64"), ("experiment", "string"),
            ("law", "string"), ("seed", "int64")]
    cols += [(f"target_deg[{j}]", "float64") for j in range(n)]
    cols += [(p.name, "float64") for p in spec.parameters if p.name not in {c for c, _ in cols}]
    cols += [("status", "string"), ("message", "string"), ("l2_0_5_deg", "float64"), ("l2_4_5_deg", "float64")]
    for name in ("steady_error_deg", "peak_tau_nm", "sat_frac"):
        cols += [(f"{name}[{j}]", "float64") for j in range(n)]
    cols += [("gains", "string"), ("wall_s", "float64"), ("worker", "string")]
    return cols


def _schema(cols):
    import pyarrow as pa

    return pa.schema([(c, getattr(pa, t)()) for c, t in cols])


def _write_parquet(rows, cols, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = [c for c, _ in cols]
    table = pa.Table.from_pylist([{c: r.get(c) for c in names} for r in rows], schema=_schema(cols))
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def read_table(path) -> list:
    """Rows of a results file (``results.parquet``) or an output folder (table and unmerged parts)."""
    import pyarrow.parquet as pq

    path = Path(path)
    files = []
    if path.is_dir():
        if (path / RESULTS).is_file():
            files.append(path / RESULTS)
        files += sorted((path / PARTS).glob("part-*.parquet")) if (path / PARTS).is_dir() else []
    elif path.is_file():
        files.append(path)
    rows, seen = [], set()
    for f in files:
        for r in pq.read_table(f).to_pylist():
            if r["run_key"] not in seen:
                seen.add(r["run_key"])
                rows.append(r)
    return rows


def write_csv(rows, cols, path: Path) -> None:
    import csv

    names = [c for c, _ in cols]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c])
                        for c in names])


class Writer:
    """Rows as they arrive → ``OUT/parts/part-NNNNN.parquet`` (every ``every_rows`` or ``every_s``)."""

    def __init__(self, out: Path, cols, every_rows=200, every_s=15.0):
        self.dir = out / PARTS
        self.dir.mkdir(parents=True, exist_ok=True)
        self.cols = cols
        self.every_rows, self.every_s = every_rows, every_s
        self.buf, self.t = [], time.monotonic()
        existing = [int(p.stem.split("-")[1]) for p in self.dir.glob("part-*.parquet")]
        self.next = max(existing, default=0) + 1

    def add(self, rows) -> None:
        self.buf.extend(rows)
        if len(self.buf) >= self.every_rows or time.monotonic() - self.t >= self.every_s:
            self.flush()

    def flush(self) -> None:
        if self.buf:
            _write_parquet(self.buf, self.cols, self.dir / f"part-{self.next:05d}.parquet")
            self.next += 1
            self.buf = []
        self.t = time.monotonic()


def consolidate(out: Path, spec: Spec, runs) -> list:
    """Merge the table and its parts into ``results.parquet`` (rows in run order); returns the rows.

    Rows of runs that are not in this spec (an earlier, different spec in the same folder)
    are kept after the others, with ``run_id`` null.
    """
    cols = columns(spec)
    order = {r["run_key"]: r["run_id"] for r in runs}
    rows = read_table(out)
    for r in rows:
        r["run_id"] = order.get(r["run_key"])
    rows.sort(key=lambda r: (r["run_id"] is None, r["run_id"] if r["run_id"] is not None else 0))
    _write_parquet(rows, cols, out / RESULTS)
    parts = out / PARTS
    if parts.is_dir():
        for p in parts.glob("part-*.parquet"):
            p.unlink()
        try:
            parts.rmdir()
        except OSError:
            pass
    return rows


# -- running ------------------------------------------------------------------------------------

class InlineExecutor(cf.Executor):
    """Runs each submission at once in this process (``--workers 0``)."""

    def submit(self, fn, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            fut.set_exception(exc)
        return fut


class Pool:
    """The workers: a ``concurrent.futures.Executor`` and how many runs it takes at once."""

    def __init__(self, workers=None, scheduler=None):
        self.kind, self.client, self.cluster = "inline", None, None
        self.description = ""
        if scheduler:
            try:
                from distributed import Client, LocalCluster
            except ImportError:
                raise RuntimeError("--scheduler needs Dask: pip install 'dask[distributed]'") from None
            if scheduler == "local":
                nw = workers or os.cpu_count() or 1
                self.cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                            dashboard_address=None)
                self.client = Client(self.cluster)
                self.kind = "dask-local"
            else:
                try:
                    self.client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise RuntimeError(f"cannot reach the Dask scheduler {scheduler}: {_one_line(exc)}") from None
                self.kind = "dask"
            self.slots = max(1, sum(self.client.nthreads().values()))
            self.executor = self.client.get_executor(pure=False)
            self.description = f"Dask cluster {self.client.scheduler.address} ({self.slots} worker threads)"
        elif workers == 0:
            self.executor, self.slots = InlineExecutor(), 1
            self.description = "this process"
        else:
            nw = workers or os.cpu_count() or 1
            self.executor = cf.ProcessPoolExecutor(max_workers=nw)
            self.slots, self.kind = nw, "processes"
            self.description = f"process pool of {nw}"

    def close(self, cancel=False) -> None:
        if self.client is not None:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        else:
            self.executor.shutdown(wait=True, cancel_futures=cancel)


class Progress:
    """A progress bar with an ETA on stderr (redrawn in place on a terminal, a line every 10 % else)."""

    def __init__(self, total: int, enabled=True, stream=None):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0
        self.tty = self.enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = self.last = time.monotonic()
        self.counts = {s: 0 for s in STATUSES}
        self.next_line = 0.1

    def add(self, rows) -> None:
        self.done += len(rows)
        for r in rows:
            self.counts[r["status"]] = self.counts.get(r["status"], 0) + 1
        self.draw()

    def text(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        width = 30
        filled = int(width * self.done / max(1, self.total))
        bad = sum(v for k, v in self.counts.items() if k != "ok")
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, {el:.0f} s, "
                f"{rate:.2f} runs/s, ETA {_duration(eta)}" + (f", {bad} not ok" if bad else ""))

    def draw(self, force=False) -> None:
        if not self.enabled:
            return
        if self.tty:
            now = time.monotonic()
            if force or now - self.last > 0.2 or self.done == self.total:
                self.last = now
                print("\r" + self.text() + "   ", end="", file=self.stream, flush=True)
        elif self.done / self.total >= self.next_line or self.done == self.total:
            self.next_line = (int(10 * self.done / self.total) + 1) / 10
            print("sweep: " + self.text(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)
            self.tty = self.enabled = False


def _duration(s) -> str:
    if not math.isfinite(s):
        return "?"
    s = round(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


@dataclass
class Outcome:
    rows: list           # the whole table, in run order
    ran: int             # runs executed by this call
    skipped: int         # runs found in the output (--resume)
    total: int           # runs of the spec
    wall_s: float
    pool: str
    interrupted: bool = False


def sweep(spec: Spec, out, workers=None, scheduler=None, resume=False, limit=None, chunk=None,
          progress=True, stream=None) -> Outcome:
    """Run a sweep into the folder ``out``; see the module docstring.

    Parameters
    ----------
    workers : int, optional
        Process-pool size (default: every core); 0 runs in this process. With
        ``scheduler="local"`` the LocalCluster's worker count.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``) or ``"local"``.
    resume : bool
        Skip the runs whose ``run_key`` is in ``out`` already. Without it, an ``out``
        holding results is refused.
    limit : int, optional
        Run at most this many (new) runs, then stop (the rest: ``resume``).
    chunk : int, optional
        Runs per task (default: adaptive, ~2 s of work per task).
    """
    import yaml

    out = Path(out)
    runs = expand(spec)
    have = read_table(out) if out.exists() else []
    if have and not resume:
        raise RuntimeError(f"{out} already holds results of a sweep ({len(have)} runs): "
                           "--resume to continue it, or choose another --out")
    done = {r["run_key"] for r in have}
    todo = [r for r in runs if r["run_key"] not in done]
    skipped = len(runs) - len(todo)
    if limit is not None:
        todo = todo[:max(0, int(limit))]
    t0 = time.monotonic()
    pool = Pool(workers, scheduler) if todo else None   # before anything is written: it may fail
    out.mkdir(parents=True, exist_ok=True)
    if spec.raw:
        (out / "spec.yaml").write_text(yaml.safe_dump(spec.raw, sort_keys=False))
    bar = Progress(len(todo), enabled=progress, stream=stream)
    writer = Writer(out, columns(spec))
    ran, interrupted = [0], False
    try:
        if todo:
            _drive(pool, todo, writer, bar, chunk, ran)
    except KeyboardInterrupt:
        interrupted = True
    except Exception as exc:  # a lost worker, a scheduler gone: keep what finished, say how to go on
        writer.flush()
        bar.close()
        if pool is not None:
            pool.close(cancel=True)
        pool = None
        rows = consolidate(out, spec, runs)
        raise RuntimeError(f"the sweep stopped: {_one_line(exc)}; {len(rows)} of {len(runs)} runs are in "
                           f"{out}: --resume continues") from exc
    finally:
        writer.flush()
        bar.close()
        if pool is not None:
            pool.close(cancel=True)
    rows = consolidate(out, spec, runs)
    return Outcome(rows=rows, ran=ran[0], skipped=skipped,
                   total=len(runs), wall_s=time.monotonic() - t0, pool=pool.description if pool else "-",
                   interrupted=interrupted)


def _drive(pool: Pool, todo, writer: Writer, bar: Progress, chunk=None, done=None) -> int:
    """The one loop for every executor: keep 2 chunks per worker in flight, collect as they finish.

    ``done`` (a list) receives the count of runs collected, also when the loop is left by an
    exception (Ctrl-C, a lost worker): every chunk that had finished by then is collected first.
    """
    done = [0] if done is None else done
    pending = {}            # future -> its submission number (chunks are collected in that order)
    pos = 0
    per_run_s = None        # measured wall time of one run on a worker
    target_task_s = 2.0

    def size():
        if chunk:
            return int(chunk)
        if per_run_s is None:
            return 1
        left = len(todo) - pos
        by_time = int(target_task_s / max(per_run_s, 1e-6))
        by_share = math.ceil(left / (2 * pool.slots))   # never starve a worker at the end
        return max(1, min(256, by_time, by_share))

    def collect(fut):
        nonlocal per_run_s
        pending.pop(fut)
        rows = fut.result()   # _run_one never raises: an exception here is a lost worker or Ctrl-C
        done[0] += len(rows)
        walls = [r["wall_s"] for r in rows if r.get("wall_s")]
        if walls:
            m = sum(walls) / len(walls)
            per_run_s = m if per_run_s is None else 0.7 * per_run_s + 0.3 * m
        writer.add(rows)
        bar.add(rows)

    submitted = 0
    try:
        while pos < len(todo) or pending:
            while pos < len(todo) and len(pending) < 2 * pool.slots:
                part = todo[pos:pos + size()]
                pos += len(part)
                pending[pool.executor.submit(_run_chunk, part)] = submitted
                submitted += 1
            finished, _ = cf.wait(list(pending), timeout=1.0, return_when=cf.FIRST_COMPLETED)
            for fut in sorted(finished, key=pending.get):
                collect(fut)
            if not finished:
                bar.draw(force=True)
    except BaseException:
        for fut in sorted(pending, key=pending.get):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                collect(fut)
        raise
    return done[0]


# -- what a sweep found -------------------------------------------------------------------------

def group_label(row) -> str:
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
        entry = {"group": label, "law": law, "point": point, "runs": len(rs), "ok": len(ok),
                 "values": {p.name: rs[0].get(p.name) for p in spec.parameters}, "gains": rs[0].get("gains")}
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


def _fmt_values(values) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in values.items() if v is not None) or "-"


def report(outcome: Outcome, spec: Spec, file=None) -> None:
    file = file or sys.stdout
    rows = outcome.rows
    counts = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    rate = outcome.ran / outcome.wall_s if outcome.wall_s > 0 and outcome.ran else 0.0
    print(f"{spec.name}: {outcome.total} runs in the spec; {outcome.ran} run now on {outcome.pool} "
          f"in {outcome.wall_s:.1f} s ({rate:.2f} runs/s), {outcome.skipped} found in the output; "
          + ", ".join(f"{v} {k}" for k, v in counts.items()), file=file)
    if outcome.interrupted or len([r for r in rows if r.get("run_id") is not None]) < outcome.total:
        print(f"{outcome.total - len([r for r in rows if r.get('run_id') is not None])} runs not done yet: "
              "rig sweep ... --resume continues", file=file)
    stats = point_stats(rows, spec)
    obj = spec.objective
    for label, g in best(stats, obj, spec.best).items():
        print(f"\n{label}: best {len(g['best'])} by {obj} (mean over {len(spec.seeds)} seed(s))", file=file)
        for s in g["baseline"]:
            print(f"  baseline {s['law']:4s}  L2 0-5 s {_opt(s['l2_0_5_deg'])}  L2 4-5 s {_opt(s['l2_4_5_deg'])}"
                  f"  (the experiment file's gains)", file=file)
        for i, s in enumerate(g["best"], 1):
            base = next((b for b in g["baseline"] if b["law"] == s["law"]), None)
            rel = ""
            if base and base[obj]:
                rel = f"  ({100 * (s[obj] / base[obj] - 1):+.1f}% vs baseline {s['law']})"
            mark = "*" if base and dominates(s, base) else " "
            print(f"  {i:2d}.{mark}{s['law']:4s}  L2 0-5 s {_opt(s['l2_0_5_deg'])}  L2 4-5 s {_opt(s['l2_4_5_deg'])}"
                  f"  point {s['point']}: {_fmt_values(s['values'])}{rel}", file=file)
        for b in g["baseline"]:
            pts = [s for s in stats if s["group"] == label and s["law"] == b["law"] and s["point"] >= 0]
            if pts and b["l2_4_5_deg"] is not None:
                k = sum(dominates(s, b) for s in pts)
                print(f"  {k} of {len(pts)} {b['law']} points (*) beat its baseline on both L2 0-5 s and "
                      f"L2 4-5 s", file=file)
    bad = [r for r in rows if r["status"] != "ok"][:5]
    for r in bad:
        print(f"  run {r['run_id']} ({r['law']}, point {r['point']}, seed {r['seed']}): {r['status']}: "
              f"{r['message']}", file=file)


def _opt(v, d=3):
    return "   -   " if v is None else f"{v:7.{d}f}"


# -- plots and bags -----------------------------------------------------------------------------

def write_plots(out: Path, rows, spec: Spec) -> list:
    """``heatmap_<index>.png`` (an index over two varied parameters, best over the others) and
    ``pareto.png`` (transient vs stationary L², the front drawn) in ``out``; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    out.mkdir(parents=True, exist_ok=True)
    stats = point_stats(rows, spec)
    files = []
    groups = list(dict.fromkeys(s["group"] for s in stats))      # in run order
    laws = list(dict.fromkeys(s["law"] for s in stats))
    for idx in spec.plot_index:
        if spec.heatmap and groups:
            x, y = spec.heatmap
            pars = {p.name: p for p in spec.parameters}
            fig, axes = plt.subplots(len(groups), len(laws), figsize=(5.0 * len(laws), 4.2 * len(groups)),
                                     squeeze=False)
            for ax, (group, law) in zip(axes.flat, ((g, law) for g in groups for law in laws)):
                pts = [s for s in stats if s["group"] == group and s["law"] == law and s["point"] >= 0]
                ok = [s for s in pts if s[idx] is not None]
                base = next((s for s in stats if s["group"] == group and s["law"] == law and s["point"] < 0), None)
                title = f"{group} {law.upper()}"
                if spec.sample == "grid":
                    xs, ys = pars[x].grid(), pars[y].grid()
                    grid = np.full((len(ys), len(xs)), np.nan)
                    for s in ok:
                        i, j = ys.index(s["values"][y]), xs.index(s["values"][x])
                        grid[i, j] = s[idx] if np.isnan(grid[i, j]) else min(grid[i, j], s[idx])
                    finite = grid[np.isfinite(grid)]
                    norm = _norm(finite)
                    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r", norm=norm)
                    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], rotation=45)
                    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys])
                    if grid.size <= 64:
                        for i in range(len(ys)):
                            for j in range(len(xs)):
                                if np.isfinite(grid[i, j]):
                                    light = im.norm(grid[i, j]) > 0.5   # viridis_r: high values are dark
                                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                                            color="w" if light else "k")
                    if any(len(p.grid()) > 1 for p in spec.parameters if p.name not in (x, y)):
                        title += " (best over the others)"
                    if len(spec.seeds) > 1:
                        title += f", mean of {len(spec.seeds)} seeds"
                else:
                    vals = np.array([s[idx] for s in ok])
                    norm = _norm(vals)
                    im = ax.scatter([s["values"][x] for s in ok], [s["values"][y] for s in ok], c=vals, s=14,
                                    cmap="viridis_r", norm=norm)
                    for p, setter in ((pars[x], ax.set_xscale), (pars[y], ax.set_yscale)):
                        if p.kind in ("logspace", "loguniform"):
                            setter("log")
                if base and base[idx] is not None:
                    title += f"\nbaseline {base[idx]:.3g}"
                fig.colorbar(im, ax=ax, label=idx.replace("_deg", " [deg]").replace("l2_", "L2 ").replace("_", "-"))
                ax.set_xlabel(x)
                ax.set_ylabel(y)
                ax.set_title(title, fontsize=9)
            fig.tight_layout()
            f = out / f"heatmap_{idx}.png"
            fig.savefig(f, dpi=110)
            plt.close(fig)
            files.append(f)
    have_both = any(s["l2_4_5_deg"] is not None for s in stats)
    if groups and have_both:
        fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4.4), squeeze=False)
        for ax, group in zip(axes[0], groups):
            for i, law in enumerate(laws):
                color = f"C{i}"
                pts = [s for s in stats if s["group"] == group and s["law"] == law and s["point"] >= 0
                       and s["l2_4_5_deg"] is not None and s["l2_0_5_deg"] is not None]
                if pts:
                    ax.scatter([s["l2_0_5_deg"] for s in pts], [s["l2_4_5_deg"] for s in pts], s=10,
                               alpha=0.45, color=color, label=law.upper())
                    front = pareto(pts)
                    ax.plot([s["l2_0_5_deg"] for s in front], [s["l2_4_5_deg"] for s in front], "-o", ms=4,
                            color=color, label=f"{law.upper()} Pareto front")
                for b in (s for s in stats if s["group"] == group and s["law"] == law and s["point"] < 0):
                    if b["l2_4_5_deg"] is not None:
                        ax.scatter([b["l2_0_5_deg"]], [b["l2_4_5_deg"]], marker="*", s=180, color=color,
                                   edgecolor="k", label=f"{law.upper()} baseline (the file's gains)", zorder=5)
            ax.set_yscale("log")
            ax.set_xlabel("L2 0-5 s [deg] (transient)")
            ax.set_ylabel("L2 4-5 s [deg] (stationary)")
            ax.set_title(f"{group}: transient vs stationary", fontsize=9)
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=7)
        fig.tight_layout()
        f = out / "pareto.png"
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    return files


def _norm(values):
    """A log colour scale where the values span more than a decade, else linear."""
    from matplotlib.colors import LogNorm, Normalize

    if not len(values):
        return None
    lo, hi = float(min(values)), float(max(values))
    if lo > 0 and hi / lo > 10:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1e-12)


def save_bags(out: Path, rows, spec: Spec, k: int, file=None) -> list:
    """Bags of the best ``k`` points of each group (their first seed), re-run in this process."""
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
            result = _result_of(run)
            again = measure(result, spec.robot)
            if again["l2_0_5_deg"] != row["l2_0_5_deg"]:
                print(f"note: run {row['run_id']} re-ran to L2 0-5 s {again['l2_0_5_deg']} (table: "
                      f"{row['l2_0_5_deg']})", file=file)
            name = f"best{rank}_{row['experiment']}_{row['law']}_p{row['point']}_s{row['seed']}"
            path = out / "bags" / name
            if path.exists():
                import shutil

                shutil.rmtree(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            written.append(result.to_bag(path))
    return written


# -- the command --------------------------------------------------------------------------------

def _save_bags_arg(text):
    m = re.fullmatch(r"best:(\d+)", text)
    if not m or int(m.group(1)) < 1:
        raise argparse.ArgumentTypeError(f"expected best:K with K >= 1, got {text!r}")
    return int(m.group(1))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="gain sweeps and Monte Carlo studies: many batch runs in parallel, a table, the best",
        description="Expand SPEC.yaml (experiments x targets x laws x varied parameters x seeds; "
                    "docs/sweeps.md) into batch-engine runs, run them on every local core, a local Dask "
                    "cluster or an existing one, and write OUT/results.parquet with one row per run.")
    p.add_argument("spec", type=Path, metavar="SPEC.yaml")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: sweeps/<spec name>)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (default: every core; 0: run in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler to submit the runs to (tcp://host:8786), or 'local' for a LocalCluster "
                        "of --workers processes")
    p.add_argument("--resume", action="store_true", help="skip the runs already in the output")
    p.add_argument("--limit", type=int, metavar="N", help="run at most N new runs, then stop (--resume goes on)")
    p.add_argument("--chunk", type=int, metavar="N", help="runs per task (default: adaptive, ~2 s per task)")
    p.add_argument("--csv", action="store_true", help="also write OUT/results.csv")
    p.add_argument("--plots", action="store_true", help="write OUT/heatmap_<index>.png and OUT/pareto.png")
    p.add_argument("--save-bags", type=_save_bags_arg, metavar="best:K",
                   help="write bags of the best K points of each target into OUT/bags/")
    p.add_argument("--best", type=int, metavar="K", help="how many of the best to print (default: the spec's, 5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    spec = load_spec(args.spec)
    if args.best is not None:
        if args.best < 1:
            print("rig: error: --best must be >= 1", file=sys.stderr)
            return 2
        spec.best = args.best
    if args.workers is not None and args.workers < 0:
        print("rig: error: --workers must be >= 0", file=sys.stderr)
        return 2
    if args.scheduler and args.workers == 0:
        print("rig: error: --workers 0 (this process) and --scheduler exclude each other", file=sys.stderr)
        return 2
    out = args.out or Path("sweeps") / spec.name
    try:
        outcome = sweep(spec, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                        limit=args.limit, chunk=args.chunk, progress=not args.quiet)
    except RuntimeError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    cols = columns(spec)
    written = [out / RESULTS]
    if args.csv:
        write_csv(outcome.rows, cols, out / "results.csv")
        written.append(out / "results.csv")
    report(outcome, spec)
    if args.plots:
        written += write_plots(out, outcome.rows, spec)
    if args.save_bags:
        written += [Path(b) for b in save_bags(out, outcome.rows, spec, args.save_bags)]
    print("\nwrote " + ", ".join(str(w) for w in written))
    return 130 if outcome.interrupted else 0
