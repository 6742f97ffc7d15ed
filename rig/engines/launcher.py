"""``rig run``'s engine: one run, from its settings to its summary and bag, in one pass down.

1. :class:`RunSettings` — what the command line says, typed (rig/cli/run.py builds it).
2. :func:`resolve_run` — the experiment file read and checked (a bad one stops here, a
   :class:`rig.base.errors.ConfigError`), the law and target in force, the plant
   calibration, the bag folder, the domain id: a :class:`ResolvedRun`.
3. :func:`execute` — the engine: the node graph in realtime or lockstep
   (:mod:`rig.engines.graph`: each node its own process, or composed in one; a recorder
   process writes the bag) or the batch engine in this process
   (:mod:`rig.engines.batch`, which writes the same kind of bag).
4. The summary — final error per joint [deg], peak torque [N·m], samples — with the
   analysis of the bag (:func:`rig.analysis.analyze`) when one was recorded.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from controller_node import user_law
from rig.analysis import analyze
from rig.bags import default_output
from rig.base import contract
from rig.base import switches as sw
from rig.base.errors import ConfigError
from rig.base.processes import check_domain_id, pick_domain_id
from rig.engines import batch, calibration, switches
from rig.engines.experiment import Experiment, prepare, resolve
from rig.engines.graph import GraphPlan, run_graph

DEFAULT_CONFIG = "buap_45_45_90.yaml"
MODES = ("realtime", "lockstep", "batch")


@dataclass(frozen=True)
class RunSettings:
    """One ``rig run``, as the user asked for it.

    Attributes
    ----------
    config : str
        Experiment parameter file: a path, or a name in ``config/``.
    law : str or None
        Control law (None: the experiment's).
    target_deg : tuple of float or None
        Target q_d [deg], shape (n,) (None: the experiment's).
    duration_s : float
        Simulated time [s]; the run has round(duration_s / T) samples.
    mode : str
        ``realtime``, ``lockstep`` or ``batch``.
    rate_factor : float
        Lockstep pacing: at most this many simulated s per wall s (0: unpaced).
    composed : bool
        All nodes in one process under one executor.
    calibration : str
        ``none``, ``auto`` or a calibration file (:func:`rig.engines.calibration.calibration_for`).
    bag : Path or None
        Record into this folder (None: ``bags/<UTC stamp>_<law>/``).
    record : bool
        Record a bag at all.
    domain_id : int or None
        ROS_DOMAIN_ID of every process (None: a free one in 100–199).
    log_dir : Path or None
        Where the nodes' logs go (None: a new temporary folder, kept).
    switches : tuple of str
        ``T:NAME=VALUE`` entries (``--switch``), added to the experiment file's schedule.
    live_port : int or None
        Serve the run's topics to Foxglove on this localhost port while it runs
        (:mod:`rig.engines.live`; realtime and lockstep), or not.
    strict : bool
        The plant's ``strict_command_source`` from its start (graph modes): commands only
        from the command topic's owner node, the writer pinned first (docs/reliability.md).
    rt_priority : int or None
        Realtime: the nodes' SCHED_FIFO priority (0: no real-time request; None: the nodes'
        default, rig.base.realtime.NODE_RT_PRIORITY); lockstep and batch request nothing.
    laws : tuple of str
        User laws to load at start-up besides ``law`` (``--load-law``; docs/your_controller.md).
    """

    config: str = DEFAULT_CONFIG
    law: str | None = None
    target_deg: tuple | None = None
    duration_s: float = 5.0
    mode: str = "realtime"
    rate_factor: float = 0.0
    composed: bool = False
    calibration: str = "auto"
    bag: Path | None = None
    record: bool = True
    domain_id: int | None = None
    log_dir: Path | None = None
    switches: tuple = ()
    live_port: int | None = None
    strict: bool = False
    rt_priority: int | None = None
    laws: tuple = ()

    def __post_init__(self):
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError("--duration", "-", "must be a positive number of seconds")
        if self.mode not in MODES:
            raise ConfigError("--mode", "-", f"expected one of {', '.join(MODES)}, got {self.mode!r}")
        if self.live_port is not None and (self.mode == "batch" or not 0 < self.live_port < 65536):
            problem = "batch runs have no DDS graph to watch" if self.mode == "batch" else "not a TCP port"
            raise ConfigError("--live", "-", f"{problem} ({self.live_port})")
        if self.rt_priority is not None and not 0 <= self.rt_priority <= 99:
            raise ConfigError("--rt-priority", "-", f"expected an integer in [0, 99], got {self.rt_priority}")


@dataclass(frozen=True)
class ResolvedRun:
    """A run with nothing left to look up: what :func:`execute` needs."""

    settings: RunSettings
    cfg_path: Path
    experiment: Experiment
    plant_overrides: dict | None
    calibration_file: str | None
    bag_dir: Path | None
    domain_id: int | None
    domain_id_picked: bool
    switches: list = ()

    @property
    def n_samples(self) -> int:
        return round(self.settings.duration_s / self.experiment.robot["sample_period_s"])


def resolve_run(settings: RunSettings) -> ResolvedRun:
    """Read and check the experiment, its calibration and bag folder; pick the domain id.

    Raises
    ------
    ConfigError
        A bad experiment file, law, target or calibration, a bag folder that is not empty,
        or a domain id outside what ROS allows (checked first: nothing has started yet).
    """
    if settings.domain_id is not None:
        check_domain_id(settings.domain_id)
    cfg_path = resolve(settings.config)
    target = list(settings.target_deg) if settings.target_deg else None
    exp = prepare(cfg_path, settings.law or None, target, laws=settings.laws)
    overrides, cal_file = calibration.resolve_calibration(exp.robot, settings.calibration)
    bag_dir = None
    if settings.record:
        bag_dir = Path(settings.bag) if settings.bag else default_output(user_law.label(exp.controller["law"]))
        if bag_dir.exists() and any(bag_dir.iterdir()):
            raise ConfigError("--bag", "-", f"{bag_dir} exists and is not empty")
    entries = switches.schedule(exp, settings.switches, settings.duration_s, settings.mode)
    picked = settings.domain_id is None and settings.mode != "batch"
    domain_id = pick_domain_id() if picked else settings.domain_id
    return ResolvedRun(settings, cfg_path, exp, overrides, cal_file, bag_dir, domain_id, picked, entries)


def execute(run: ResolvedRun) -> dict:
    """Run it with its engine; the summary (``{"error": …, "bag_kept": …}`` if the graph failed).

    The summary holds law, target_deg, final_error_deg, peak_torque_nm, samples, mode,
    robot, joints, calibration (the file or None), domain_id (graph modes), and with a
    bag its path (``bag``) and its analysis (``analysis``).
    """
    summary = _run_batch(run) if run.settings.mode == "batch" else _run_graph(run)
    if summary.get("error"):
        summary.update(kept_bag(run.bag_dir))
        return summary
    summary["calibration"] = run.calibration_file
    if run.bag_dir is not None:
        summary["bag"] = str(run.bag_dir)
        summary["analysis"] = analyze(run.bag_dir)
    if run.switches:
        period_s = run.experiment.robot["sample_period_s"]
        summary["switches"] = switches.landed(run.switches, summary.get("analysis"), period_s)
    return summary


def kept_bag(bag: Path | None) -> dict:
    """What is left of a failed run's bag: ``bag_kept`` (the folder, or None) and
    ``bag_recover`` (the command that rebuilds it when its recorder was killed before it
    finished the file, i.e. there is an ``.mcap`` but no ``metadata.yaml``; else None)."""
    if bag is None or not bag.is_dir():
        return {"bag_kept": None, "bag_recover": None}
    if (bag / "metadata.yaml").exists():
        return {"bag_kept": str(bag), "bag_recover": None}
    if any(bag.glob("*.mcap")):
        return {"bag_kept": str(bag), "bag_recover": f"rig recover {bag}"}
    return {"bag_kept": None, "bag_recover": None}


def _run_batch(run: ResolvedRun) -> dict:
    exp = run.experiment
    result = batch.run_experiment(
        exp, duration_s=run.settings.duration_s, plant_overrides=run.plant_overrides, switches=run.switches
    )
    s = result.summary()
    if run.bag_dir is not None:
        result.to_bag(run.bag_dir)
    return {
        "law": s["law"],
        "target_deg": s["target_deg"],
        "final_error_deg": s["final_error_deg"],
        "peak_torque_nm": s["peak_tau_nm"],
        "samples": result.n_samples,
        "mode": "batch",
        "robot": exp.robot["name"],
        "joints": exp.robot["joint_names"],
    }


def _run_graph(run: ResolvedRun) -> dict:
    settings, robot = run.settings, run.experiment.robot
    log_dir = Path(settings.log_dir) if settings.log_dir else Path(tempfile.mkdtemp(prefix="rig_run_"))
    # The calibrated robot file lives as long as the run (the nodes read it at start).
    with tempfile.TemporaryDirectory(prefix="rig_calibration_") as folder:
        extra = {}
        if run.plant_overrides:
            extra = calibration.node_parameters(
                robot, run.plant_overrides, run.plant_overrides.get("gravity_nm"), Path(folder)
            )
        for node, params in strict_parameters(settings).items():
            extra[node] = {**extra.get(node, {}), **params}
        plan = GraphPlan(
            cfg_path=run.cfg_path,
            robot=robot,
            controller=run.experiment.controller,
            n_samples=run.n_samples,
            mode=settings.mode,
            domain_id=run.domain_id,
            log_dir=log_dir,
            bag_dir=run.bag_dir,
            composed=settings.composed,
            rate_factor=settings.rate_factor,
            extra=extra,
            switches=sw.join(run.switches),
            live_port=settings.live_port,
            rt_priority=settings.rt_priority,
        )
        summary = run_graph(plan)
    summary["domain_id"] = run.domain_id
    if settings.live_port is not None and not summary.get("error"):
        summary["live"] = f"ws://127.0.0.1:{settings.live_port}"
    return summary


def strict_parameters(settings: RunSettings) -> dict:
    """The plant's parameters for ``settings.strict`` (none without it), merged into the run's overrides."""
    if not settings.strict:
        return {}
    return {contract.PLANT_NODE: {"strict_command_source": True}}


def launch(settings: RunSettings) -> dict:
    """:func:`execute` of :func:`resolve_run`: one run from its settings to its summary."""
    return execute(resolve_run(settings))
