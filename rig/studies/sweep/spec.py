"""The sweep spec: a table of its keys (:data:`KEYS`) and a loader that walks it.

A spec is a YAML mapping (``docs/sweeps.md`` documents every key). Each row of
:data:`KEYS` gives a key's name, type, default, allowed values or range, description, and
its one check: ``check(ctx, key, value) -> parsed value``, where ``value`` is the spec's value,
or the row's default when the key is absent (a :class:`Derived` default: the check derives
it from the keys before). :func:`load_spec` walks the table in order, then the few rules
that span keys (:data:`RULES`). Every problem is one :class:`rig.base.errors.ConfigError`
naming the spec file and the key.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from controller_node import user_law
from rig.base.errors import ConfigError
from rig.base.robots import read_yaml
from rig.engines.batch import Influences
from rig.engines.calibration import calibration_for
from rig.engines.experiment import CONTROLLER, PLANT, load_experiment, resolve
from rig.studies.sweep.checks import listed, number, one_or_list, unique
from rig.studies.sweep.parameters import INFLUENCE_PARAMETERS, node_parameter, parse_parameter, range_problem
from rig.studies.sweep.run import INDEX_COLUMNS


@dataclass
class Spec:
    """A validated sweep spec (``docs/sweeps.md``); what :func:`rig.studies.sweep.expand.expand` expands."""

    path: str
    name: str
    robot: dict
    experiments: list  # [(label, Experiment)]
    laws: list | None  # None: each experiment's own law
    targets: list | None  # None: each experiment's own target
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
    parameters: list  # [Parameter]
    objective: str
    best: int
    heatmap: list | None  # [x, y] parameter names
    plot_index: list  # the indices drawn as heatmaps
    raw: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Derived:
    """The default of a key that is derived when the key is absent (``text`` says how)."""

    text: str


@dataclass(frozen=True)
class Range:
    """The range ``[lo, hi]`` of a numeric key (``(lo, hi]`` with ``open_lo``)."""

    lo: float
    hi: float
    open_lo: bool = False

    def __str__(self) -> str:
        return f"{'(' if self.open_lo else '['}{self.lo}, {self.hi}]"


@dataclass(frozen=True)
class Key:
    """One row of the spec's schema."""

    name: str
    type: str
    default: object  # the value used when the key is absent, or a Derived
    allowed: object  # the values (a tuple) or Range it may take, or a text saying which
    description: str
    check: Callable  # (Context, Key, value) -> parsed value


@dataclass
class Context:
    """What a key's check sees: the spec file, its folder, and the keys parsed before it."""

    path: str
    folder: Path | None  # relative paths in the spec are also looked up here (None: a mapping)
    got: dict = field(default_factory=dict)

    def error(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.path, key, problem)

    def near(self, found: Path, name: str) -> Path:
        """``found``, or ``name`` in the spec's folder when only that is a file."""
        if not found.is_file() and self.folder is not None and (self.folder / name).is_file():
            return self.folder / name
        return found

    def laws(self) -> list:
        """Every law the sweep runs (the spec's, else the experiments')."""
        return self.got["laws"] or sorted({exp.controller["law"] for _, exp in self.got["experiments"]})

    def plant(self, name: str):
        return node_parameter(PLANT, name, self.got["robot"])


def absent(value) -> bool:
    """True when a check got a :class:`Derived` default (the key is not in the spec)."""
    return isinstance(value, Derived)


# -- the checks, one per key ------------------------------------------------------------------


def _name(ctx, key, v):
    if absent(v):
        v = Path(ctx.path).stem if ctx.folder is not None else "sweep"
    if not isinstance(v, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", v):
        raise ctx.error("name", f"expected a name of letters, digits, '_', '.', '-', got {v!r}")
    return v


def _experiments(ctx, key, v):
    if absent(v):
        raise ctx.error("experiments", "missing: name the experiment file(s), e.g. [buap_45_45_90]")
    out = []
    for i, e in enumerate(one_or_list(ctx.path, "experiments", v, str)):
        exp = _experiment(ctx, f"experiments[{i}]", e)
        out.append((Path(e).stem, exp))
    unique(ctx.path, "experiments", [label for label, _ in out], "an experiment")
    robots = {exp.robot["name"] for _, exp in out}
    if len(robots) > 1:
        raise ctx.error("experiments", f"every experiment of a sweep must use one robot, got {sorted(robots)}")
    return out


def _experiment(ctx, name, e):
    if not isinstance(e, str):
        raise ctx.error(name, f"expected an experiment file name or path, got {e!r}")
    p = ctx.near(resolve(e), e)
    if not p.is_file():
        raise ctx.error(name, f"no experiment file {e!r} (a path, or a name under config/)")
    try:
        return load_experiment(p)
    except ConfigError as exc:
        raise ctx.error(name, f"{exc}") from None


def _robot(ctx, key, v):
    robot = ctx.got["experiments"][0][1].robot
    if not absent(v) and v != robot["name"]:
        raise ctx.error("robot", f"the experiments use robot {robot['name']!r}, not {v!r}")
    return robot


def _laws(ctx, key, v):
    if absent(v):
        return None
    laws = one_or_list(ctx.path, key.name, v, str)
    for i, law in enumerate(laws):
        user_law.load_named({"law": law}, ctx.path, lambda name, i=i: f"laws[{i}]")  # a user law the spec names
        if law not in key.allowed and not user_law.known(law):
            raise ctx.error(f"laws[{i}]", f"unknown law {law!r} (known: {', '.join(key.allowed)})")
    unique(ctx.path, "laws", laws, "a law")
    return laws


def _targets(ctx, key, v):
    if absent(v):
        return None
    robot = ctx.got["robot"]
    n = robot["n"]
    travel = node_parameter(CONTROLLER, "target_deg", robot)
    out = []
    for i, t in enumerate(listed(ctx.path, "targets", v)):
        key = f"targets[{i}]"
        if not isinstance(t, list) or len(t) != n:
            raise ctx.error(key, f"expected a list of {n} angles [deg], got {t!r}")
        t = [number(ctx.path, key, a) for a in t]
        for j, a in enumerate(t):
            problem = range_problem("target_deg", travel, a, robot, j)
            if problem:
                raise ctx.error(key, problem)
        out.append(t)
    return out


def _duration(ctx, key, v):
    duration = number(ctx.path, key.name, v, positive=key.allowed.open_lo)
    if duration > key.allowed.hi:
        raise ctx.error(key.name, f"at most {key.allowed.hi:g} s per run, got {duration}")
    return duration


def _calibration(ctx, key, v):
    """(the calibration file used or None, the plant overrides or None)."""
    robot = ctx.got["robot"]
    if not isinstance(v, str):
        raise ctx.error("calibration", f"expected auto, none or a file path, got {v!r}")
    choice = v
    if v not in ("auto", "none"):
        found = ctx.near(Path(v), v)
        if not found.is_file():
            raise ctx.error("calibration", f"no calibration file {v!r}")
        choice = str(found)
    try:
        overrides, used = calibration_for(robot["name"], choice)
    except ConfigError as exc:
        raise ctx.error("calibration", str(exc)) from None
    if choice not in ("auto", "none") and overrides is None:
        raise ctx.error("calibration", f"{v} is not a calibration of robot {robot['name']}")
    if overrides is not None:
        overrides = {"friction": overrides["friction"], "gravity_nm": overrides["gravity_nm"]}
    return used, overrides


def _substeps(ctx, key, v):
    if absent(v):
        return None
    return number(ctx.path, key.name, v, lo=key.allowed.lo, hi=key.allowed.hi, integer=True)


def _influences(ctx, key, v):
    v = v or {}
    if not isinstance(v, dict):
        raise ctx.error("influences", f"expected a mapping of influences, got {v!r}")
    for k, size in v.items():
        if k not in INFLUENCE_PARAMETERS:
            raise ctx.error(f"influences.{k}", f"unknown influence (known: {', '.join(INFLUENCE_PARAMETERS)})")
        p = ctx.plant(k)
        number(ctx.path, f"influences.{k}", size, lo=p.lo, hi=p.hi)
    v = {k: float(size) for k, size in v.items()}
    try:
        Influences.of(v)
    except ValueError as exc:
        raise ctx.error("influences", str(exc)) from None
    return v


def _seeds(ctx, key, v):
    if isinstance(v, dict):
        unknown = set(v) - {"start", "count"}
        if unknown:
            raise ctx.error(f"seeds.{min(unknown)}", "unknown key (known: start, count)")
        start = number(ctx.path, "seeds.start", v.get("start", 0), lo=0, integer=True)
        if "count" not in v:
            raise ctx.error("seeds.count", "missing")
        return list(range(start, start + number(ctx.path, "seeds.count", v["count"], lo=1, hi=100000, integer=True)))
    seeds = [
        number(ctx.path, f"seeds[{i}]", s, lo=0, integer=True)
        for i, s in enumerate(one_or_list(ctx.path, "seeds", v, int))
    ]
    unique(ctx.path, "seeds", seeds, "a seed")
    return seeds


def _baseline(ctx, key, v):
    if not isinstance(v, bool):
        raise ctx.error("baseline", f"expected true or false, got {v!r}")
    return v


def _sample(ctx, key, v):
    if v not in key.allowed:
        raise ctx.error(key.name, f"expected {' or '.join(key.allowed)}, got {v!r}")
    return v


def _grid_refuses(ctx, name, v) -> bool:
    """True for a grid (``count`` and ``seed`` are for sample: random only; given with a grid: refused)."""
    if ctx.got["sample"] == "random":
        return False
    if not absent(v):
        raise ctx.error(name, "only for sample: random (a grid is every combination)")
    return True


def _count(ctx, key, v):
    if _grid_refuses(ctx, "count", v):
        return 0
    if absent(v):
        raise ctx.error(key.name, "missing: how many random points (sample: random)")
    return number(ctx.path, key.name, v, lo=key.allowed.lo, hi=key.allowed.hi, integer=True)


def _seed(ctx, key, v):
    if _grid_refuses(ctx, "seed", v):
        return 0
    return number(ctx.path, "seed", 0 if absent(v) else v, lo=0, integer=True)


def _parameters(ctx, key, v):
    v = v or {}
    if not isinstance(v, dict):
        raise ctx.error("parameters", f"expected a mapping of parameter names to values, got {v!r}")
    laws = ctx.laws()
    return [
        parse_parameter(ctx.path, name, body, ctx.got["robot"], laws, ctx.got["sample"]) for name, body in v.items()
    ]


def _index(ctx, name, v):
    """One index name (``objective``, ``plots.index``), which the runs' duration must cover."""
    if v not in INDEX_COLUMNS:
        raise ctx.error(name, f"expected one of {', '.join(INDEX_COLUMNS)}, got {v!r}")
    duration = ctx.got["duration_s"]
    if v == "l2_4_5_deg" and duration < 5.0:
        raise ctx.error(name.split("[")[0], f"l2_4_5_deg needs duration_s >= 5 (the 4-5 s window), got {duration}")
    return v


def _objective(ctx, key, v):
    return _index(ctx, key.name, v)


def _best(ctx, key, v):
    return number(ctx.path, key.name, v, lo=key.allowed.lo, hi=key.allowed.hi, integer=True)


def _plots(ctx, key, v):
    """(heatmap [X, Y] or None, the indices drawn)."""
    v = v or {}
    if not isinstance(v, dict):
        raise ctx.error("plots", f"expected a mapping (heatmap: [X, Y], index: NAME), got {v!r}")
    for k in v:
        if k not in ("heatmap", "index"):
            raise ctx.error(f"plots.{k}", "unknown key (known: heatmap, index)")
    names = [p.name for p in ctx.got["parameters"]]
    heatmap = v.get("heatmap")
    if heatmap is None:
        heatmap = names[:2] if len(names) >= 2 else None
    elif not isinstance(heatmap, list) or len(heatmap) != 2 or len(set(heatmap)) != 2:
        raise ctx.error("plots.heatmap", f"expected two different varied parameters [X, Y], got {heatmap!r}")
    else:
        for i, h in enumerate(heatmap):
            if h not in names:
                raise ctx.error(f"plots.heatmap[{i}]", f"{h!r} is not a varied parameter (varied: {names})")
    index = v.get("index", ctx.got["objective"])
    index = [index] if isinstance(index, str) else index
    if not isinstance(index, list) or not index:
        raise ctx.error("plots.index", f"expected an index or a list of them, got {index!r}")
    return heatmap, [
        _index(ctx, f"plots.index[{i}]" if len(index) > 1 else "plots.index", pi) for i, pi in enumerate(index)
    ]


#: The schema: every key of a spec, in the order the loader checks them.
KEYS = (
    Key(
        "name",
        "str",
        Derived("the spec file's name"),
        "letters, digits, '_', '.', '-'",
        "the sweep's name (default --out: sweeps/<name>)",
        _name,
    ),
    Key(
        "experiments",
        "list[str]",
        Derived("required"),
        "experiment files under config/ or paths",
        "each brings its robot, target, law and gains (the baseline)",
        _experiments,
    ),
    Key(
        "robot",
        "str",
        Derived("the experiments' robot"),
        "the experiments' robot",
        "checked against the experiments (one robot per sweep)",
        _robot,
    ),
    Key(
        "laws",
        "list[str]",
        Derived("each experiment's law"),
        node_parameter(CONTROLLER, "law", {}).choices,
        "laws to run",
        _laws,
    ),
    Key(
        "targets",
        "list[list[float]]",
        Derived("each experiment's target"),
        "n angles inside the joint travel",
        "q_d [deg] to run",
        _targets,
    ),
    Key("duration_s", "float", 5.0, Range(0, 600, open_lo=True), "length of each run [s]", _duration),
    Key(
        "calibration",
        "str",
        "auto",
        "auto, none or a calibration file",
        "plant calibration (as rig reproduce)",
        _calibration,
    ),
    Key(
        "substeps",
        "int",
        Derived("the experiment's"),
        Range(*node_parameter(PLANT, "substeps", {}).bounds()),
        "RK4 substeps per sample",
        _substeps,
    ),
    Key(
        "influences",
        "dict[str, float]",
        {},
        ", ".join(INFLUENCE_PARAMETERS) + " (the plant's ranges)",
        "run-to-run influences of the batch engine",
        _influences,
    ),
    Key("seeds", "list[int] | {start, count}", [0], "integers >= 0, each once", "seeds of the influences", _seeds),
    Key("baseline", "bool", True, (True, False), "also run each case with the file's own gains (point -1)", _baseline),
    Key("sample", "str", "grid", ("grid", "random"), "every combination, or count random points", _sample),
    Key("count", "int", Derived("required for sample: random"), Range(1, 10_000_000), "random points to draw", _count),
    Key("seed", "int", Derived("0 for sample: random"), "integers >= 0", "seed of the random points", _seed),
    Key(
        "parameters",
        "dict[str, {kind: args}]",
        {},
        "gains, target_deg[j], friction_scale, influences",
        "what to vary",
        _parameters,
    ),
    Key("objective", "str", "l2_0_5_deg", INDEX_COLUMNS, "what the best points are ranked by", _objective),
    Key("best", "int", 5, Range(1, 1000), "how many best points to print per target", _best),
    Key(
        "plots",
        "{heatmap: [X, Y], index: NAME | [NAME]}",
        {},
        "varied parameters, indices",
        "what --plots draws (default: the first two parameters, the objective)",
        _plots,
    ),
)


def _random_needs_parameters(ctx):
    if ctx.got["sample"] == "random" and not ctx.got["parameters"]:
        raise ctx.error("parameters", "sample: random needs at least one parameter to draw")


def _seeds_must_differ(ctx):
    if (
        len(ctx.got["seeds"]) > 1
        and not any(v > 0 for v in ctx.got["influences"].values())
        and not any(p.key in INFLUENCE_PARAMETERS for p in ctx.got["parameters"])
    ):
        raise ctx.error(
            "seeds", "several seeds with every influence off give identical runs: set influences, or one seed"
        )


#: Rules that span keys, run after the key they follow in :data:`KEYS`.
RULES = {"parameters": (_random_needs_parameters, _seeds_must_differ)}


def load_spec(source) -> Spec:
    """Read and validate a sweep spec (a YAML path, or its mapping).

    Raises
    ------
    ConfigError
        One line naming the spec file, the key (``parameters.kv_nm[0]``) and the problem.
    """
    if isinstance(source, dict):
        ctx, data = Context("<spec>", None), copy.deepcopy(source)
    else:
        ctx, data = Context(str(source), Path(source).parent), read_yaml(source)
    if not isinstance(data, dict):
        raise ctx.error("-", "expected a mapping of spec keys")
    known = [k.name for k in KEYS]
    for k in data:
        if k not in known:
            raise ctx.error(str(k), f"unknown key (known: {', '.join(known)})")
    for key in KEYS:
        ctx.got[key.name] = key.check(ctx, key, data.get(key.name, key.default))
        for rule in RULES.get(key.name, ()):
            rule(ctx)
    spec = _spec_of(ctx, data)
    _check_cases(ctx, spec)
    return spec


def _spec_of(ctx, data) -> Spec:
    g = ctx.got
    (cal_path, overrides), (heatmap, plot_index) = g["calibration"], g["plots"]
    return Spec(
        path=ctx.path,
        name=g["name"],
        robot=g["robot"],
        experiments=g["experiments"],
        laws=g["laws"],
        targets=g["targets"],
        duration_s=g["duration_s"],
        calibration=cal_path or "none",
        overrides=overrides,
        substeps=g["substeps"],
        influences=g["influences"],
        seeds=g["seeds"],
        baseline=g["baseline"],
        sample=g["sample"],
        count=g["count"],
        sample_seed=g["seed"],
        parameters=g["parameters"],
        objective=g["objective"],
        best=g["best"],
        heatmap=heatmap,
        plot_index=plot_index,
        raw=data,
    )


def _check_cases(ctx, spec: Spec) -> None:
    """Every case (experiment × law × target) must be a valid experiment before anything runs."""
    for _, exp in spec.experiments:
        for law in spec.laws or [exp.controller["law"]]:
            for i, t in enumerate(spec.targets or [exp.controller["target_deg"]]):
                try:
                    exp.with_controller(law=law, target_deg=list(t))
                except ConfigError as exc:
                    raise ctx.error(f"targets[{i}]" if spec.targets else "laws", exc.problem) from None
