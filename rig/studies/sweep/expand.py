"""A spec expanded into its runs, in order:

    cases (experiment × target × law)  ×  points (the baseline, then the varied values)  ×  seeds

Each run is a self-contained dict (what :func:`rig.studies.sweep.run.run_one` takes) with
its identity ``run_key``: a hash of everything that determines the run.
"""

from __future__ import annotations

import hashlib
import itertools
import json

import numpy as np

from controller_node.settings import with_law_defaults
from rig.engines.experiment import CONTROLLER
from rig.studies.sweep.parameters import gain_parameters
from rig.studies.sweep.spec import Spec

#: What determines a run (with the experiment's digest and the varied values): its ``run_key``.
IDENTITY = ("law", "seed", "controller", "friction_scale", "influences", "duration_s", "substeps", "overrides")


def points(spec: Spec) -> list:
    """The varied values of every point, in order: ``[{name: value}, ...]`` (grid or random)."""
    if not spec.parameters:
        return [] if spec.baseline else [{}]
    if spec.sample == "grid":
        grids = [p.grid() for p in spec.parameters]
        return [dict(zip((p.name for p in spec.parameters), combo, strict=True)) for combo in itertools.product(*grids)]
    rng = np.random.default_rng(spec.sample_seed)
    # Point by point: a larger count keeps the first points (and --resume reuses their runs).
    return [{p.name: p.draw(rng) for p in spec.parameters} for _ in range(spec.count)]


def digest(obj) -> str:
    """SHA-1 (hex) of ``obj`` as canonical JSON (sorted keys, no spaces)."""
    return hashlib.sha1(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def expand(spec: Spec) -> list:
    """Every run of the sweep, in order; each a self-contained dict that ``run_one`` takes."""
    pts = points(spec)
    todo = ([(-1, {})] if spec.baseline else []) + list(enumerate(pts))
    runs = []
    for label, exp in spec.experiments:
        exp_digest = digest({"robot": exp.robot["name"], "controller": exp.controller, "plant": exp.plant})
        for target in spec.targets or [exp.controller["target_deg"]]:
            for law in spec.laws or [exp.controller["law"]]:
                for point, values in todo:
                    settings = _settings(spec, exp, target, law, values)
                    for seed in spec.seeds:
                        run = {
                            "run_id": len(runs),
                            "point": point,
                            "experiment": label,
                            "law": law,
                            "seed": int(seed),
                            "values": dict(values),
                            **settings,
                            "duration_s": spec.duration_s,
                            "substeps": spec.substeps,
                            "overrides": spec.overrides,
                        }
                        ident = {k: run[k] for k in IDENTITY}
                        ident["experiment"] = exp_digest
                        ident["values"] = run["values"]  # baseline ({}) and a grid point equal to it stay apart
                        run["run_key"] = digest(ident)[:20]
                        run["exp"] = exp
                        runs.append(run)
    return runs


def _settings(spec: Spec, exp, target, law: str, values: dict) -> dict:
    """A point's ``controller`` (law, target, the law's gains), ``friction_scale`` and ``influences``."""
    controller = {"law": law, "target_deg": [float(v) for v in target]}
    given = with_law_defaults(exp.controller, exp.robot)  # a user law's parameters: its defaults unless the file's
    for name in gain_parameters(law).values():
        controller[name] = [float(v) for v in given[name]]
    out = {
        "controller": controller,
        "friction_scale": float(exp.plant["friction_scale"]),
        "influences": dict(spec.influences),
    }
    pars = {p.name: p for p in spec.parameters}
    for pname, v in values.items():
        node, name = pars[pname].node_name(law)
        if node == CONTROLLER:
            controller[name][pars[pname].joint] = float(v)
        elif name == "friction_scale":
            out["friction_scale"] = float(v)
        else:
            out["influences"][name] = float(v)
    return out
