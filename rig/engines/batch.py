"""The batch engine: one experiment in one process, no DDS, no rclpy.

It builds the very core objects the nodes build and runs their kernels in the order the
graph runs them (:mod:`rig.engines.closed_loop`). At every sample k (t = k·T):

1. the plant's true state is quantised by the encoder board (``quantize``)   — robot_sim_node
2. the counts become angles and backward-difference velocities              — encoder_node
3. the regulator turns them into a saturated command (and its raw value)    — controller_node
4. the plant steps one period T under that command, held constant (ZOH)     — robot_sim_node

which is the lockstep graph's order (the plant steps to k+1 only once the command of
sample k has arrived), so a lockstep run and a batch run of one config give the same
floating-point numbers. Steps 1–3 run once more at k = N on the final state, as the graph
answers the plant's last counts (:attr:`Result.final_sample`), so that the batch bag holds
the lockstep bag's messages. ``python -m rig.engines.batch`` compiles (or loads from the
cache) every kernel entry point once: ``make`` runs it. With every influence off (the default) a run is deterministic
and equal to the graph's; the influences below are the run-to-run variation of a real
rig, each drawn from its own seeded stream.

Stochastic influences (:class:`Influences`, all off by default)
------------------------------------------------------------------
``q0_dither_counts`` a
    The arm rests at home, but its true angle is anywhere inside the encoder count that
    reads 0: q0_i ~ U[0, a) counts (a = 1: within one count).
``friction_variation`` σ
    Friction changes from run to run (temperature, lubrication): each joint's Fv, Fc and
    Fs are multiplied by one factor max(0, 1 + σ·N(0, 1)) drawn per run and per joint.
``torque_noise_frac`` σ
    The drives' torque ripple/noise: white Gaussian noise of standard deviation
    σ × peak torque of the joint, drawn per sample and held over the period, added to
    the command before the drive's own clamp.

The draws are made by :mod:`robot_sim_node.influences`, which the plant node uses too
(parameters ``seed``, ``q0_dither_counts``, ``friction_variation``,
``torque_noise_frac``), so a lockstep run and a batch run with one seed agree bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from controller_node.settings import describe, regulator
from encoder_node.estimator import BackwardDifference
from rig.analysis import metrics
from rig.base import contract
from rig.base.errors import ConfigError
from rig.base.jit import JIT
from rig.base.switches import typed
from rig.engines.closed_loop import run_loop
from rig.engines.experiment import CONTROLLER, TABLES, load_experiment, prepare
from rig.engines.python_loop import run_python_loop
from robot_sim_node.dynamics import build_model
from robot_sim_node.encoder import quantize
from robot_sim_node.friction import Friction
from robot_sim_node.influences import check as check_influences
from robot_sim_node.influences import draw as draw_influences
from robot_sim_node.plant import Plant


@dataclass(frozen=True)
class Influences:
    """Seeded run-to-run variation of a real rig (module docstring). All 0 = off."""

    q0_dither_counts: float = 0.0
    friction_variation: float = 0.0
    torque_noise_frac: float = 0.0

    def __post_init__(self):
        reason = check_influences(self.q0_dither_counts, self.friction_variation, self.torque_noise_frac)
        if reason:
            raise ValueError(reason)

    @classmethod
    def of(cls, value) -> Influences:
        """From None (all off), an Influences, or a dict of some of its fields."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {f.name for f in fields(cls)}
            if unknown:
                raise ValueError(
                    f"unknown influence(s) {sorted(unknown)} (known: {', '.join(f.name for f in fields(cls))})"
                )
            return cls(**value)
        raise TypeError(f"influences must be None, a dict or Influences, got {type(value).__name__}")

    @property
    def any(self) -> bool:
        return any(getattr(self, f.name) > 0 for f in fields(self))

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Sample:
    """What the graph computes from one sample's counts: the controller side of sample k.

    Attributes
    ----------
    counts : ndarray (n,), int64
    q_est, qd_est : ndarray (n,) [rad, rad/s]
    tau_cmd, tau_raw : ndarray (n,) [N·m]
    """

    counts: np.ndarray
    q_est: np.ndarray
    qd_est: np.ndarray
    tau_cmd: np.ndarray
    tau_raw: np.ndarray


@dataclass
class Result:
    """One run: per-sample arrays (sample k at ``t[k]`` = k·T) and the paper's indices.

    Arrays of shape (N,) or (N, n), N = duration / T:

    ``q``, ``qd``            true state at sample k (before the step) [rad, rad/s]
    ``counts``               encoder counts of sample k (int64)
    ``q_est``, ``qd_est``    the estimator's output of sample k [rad, rad/s]
    ``tau_cmd``, ``tau_raw`` the controller's saturated command and its raw value [N·m]
    ``tau_applied``          torque the drives applied over [t_k, t_k+1) [N·m] (the command,
                             plus torque noise if on, clamped by the drive)

    ``q_final``, ``qd_final`` are the state at t = N·T; ``final_sample`` the counts, estimate
    and command of that state (sample N, never applied; None where an engine did not keep it).
    The indices read the N samples 0 … N−1 only.
    """

    config: str
    robot: str
    joint_names: list
    law: str
    target_deg: np.ndarray
    gains: dict
    period_s: float
    duration_s: float
    substeps: int
    seed: int
    influences: dict
    plant: dict  # friction actually used, true gravity, friction factors, q0
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    counts: np.ndarray
    q_est: np.ndarray
    qd_est: np.ndarray
    tau_cmd: np.ndarray
    tau_raw: np.ndarray
    tau_applied: np.ndarray
    q_final: np.ndarray
    qd_final: np.ndarray
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)
    final_sample: Sample | None = None

    @property
    def n_samples(self) -> int:
        return len(self.t)

    @property
    def error_deg(self) -> np.ndarray:
        """q̃ = q_d − q of the true state, shape (N, n) [deg]."""
        return self.target_deg[None, :] - np.degrees(self.q)

    def l2_deg(self, t0_s: float, t1_s: float) -> float:
        """L²[q̃] over [t0, t1) [deg] (:func:`rig.analysis.metrics.l2_deg`)."""
        return metrics.l2_deg(self.error_deg, self.period_s, t0_s, t1_s)

    @property
    def l2_0_5_deg(self) -> float:
        return self.l2_deg(*metrics.TRANSIENT_WINDOW_S)

    @property
    def l2_4_5_deg(self) -> float:
        return self.l2_deg(*metrics.STATIONARY_WINDOW_S)

    @property
    def steady_error_deg(self) -> np.ndarray:
        """Mean q̃ over the last 0.1 s, shape (n,) [deg]."""
        return metrics.steady_error_deg(self.error_deg, self.period_s)

    def indices(self) -> dict:
        return metrics.indices(self.error_deg, self.period_s)

    def summary(self) -> dict:
        """JSON-ready description and indices (no per-sample arrays)."""
        out = {
            "config": self.config,
            "robot": self.robot,
            "law": self.law,
            "target_deg": [float(v) for v in self.target_deg],
            "gains": self.gains,
            "duration_s": self.duration_s,
            "period_s": self.period_s,
            "substeps": self.substeps,
            "seed": self.seed,
            "influences": self.influences,
            "final_error_deg": [float(v) for v in self.target_deg - np.degrees(self.q_final)],
            "peak_tau_nm": [float(v) for v in metrics.peak_torque_nm(self.tau_applied)],
        }
        out.update(self.indices())
        return out

    def to_bag(self, path) -> str:
        """Write the run as the bag a lockstep graph run records (:func:`rig.engines.batch_bag.write_result`)."""
        from rig.engines.batch_bag import write_result

        return write_result(self, path)


def run_experiment(
    config,
    law=None,
    target_deg=None,
    duration_s: float = 5.0,
    seed: int = 0,
    influences=None,
    plant_overrides=None,
    substeps=None,
    switches=(),
) -> Result:
    """Run one experiment in-process and return its :class:`Result`.

    Parameters
    ----------
    config : str, Path, dict or rig.engines.experiment.Experiment
        An experiment file (path or name under ``config/``), its mapping, or a loaded one.
    law : str, optional
        Overrides the file's ``controller_node.law``.
    target_deg : sequence of n floats, optional
        Overrides the file's ``controller_node.target_deg``.
    duration_s : float
        Length of the run; N = round(duration / T) samples.
    seed : int
        Seed of the stochastic influences (unused when they are all off).
    influences : None, dict or Influences
        See the module docstring; default all off (deterministic).
    plant_overrides : dict, optional
        ``friction`` (a robot-file friction section) and/or ``gravity_nm`` (true gravity
        coefficients) replacing the experiment's, e.g. from a calibration file
        (:func:`rig.engines.experiment.load_plant_overrides`).
    substeps : int, optional
        Overrides the plant's RK4 substeps per sample.
    switches : sequence of rig.base.switches.Switch
        A checked schedule of controller entries (:func:`rig.engines.switches.schedule`):
        entry i's settings act from its sample on, as the controller node applies them.

    Raises
    ------
    ConfigError
        For a bad file or bad law/target (one line naming file and key).
    """
    exp = prepare(config, law, target_deg)
    infl = Influences.of(influences)
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    robot = exp.robot
    steps = int(exp.plant["substeps"] if substeps is None else substeps)
    draws = draw_influences(int(seed), robot["counts_per_rev"], robot["torque_limit_nm"], **infl.as_dict())
    plant = _plant(exp, plant_overrides or {}, draws, steps)
    N = round(duration_s / robot["sample_period_s"])
    estimator = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])  # as encoder_node
    segments = _segments(exp, switches)
    logs, final, wall = _closed_loop(plant, estimator, [(k, reg) for k, reg, _ in segments], draws, N)
    header = run_header(exp, N, steps, seed, infl)
    extra = {"switch_statuses": [(k, status) for k, _, status in segments[1:]]} if switches else {}
    return Result(**header, plant=_plant_record(plant, draws), wall_s=wall, extra=extra, **logs, **final)


def _plant_record(plant: Plant, draws) -> dict:
    """What the plant of a run was: friction, true gravity, the drawn friction factors and q0 [rad]."""
    q0 = np.zeros(plant.q.shape[0]) if draws.q0_rad is None else draws.q0_rad
    return {
        "friction": {k: [float(x) for x in v] for k, v in asdict(plant.friction).items()},
        "gravity_nm": [float(v) for v in plant.model.gravity_nm],
        "friction_factors": [float(v) for v in draws.friction_factors],
        "q0_rad": [float(v) for v in q0],
    }


def run_header(exp, n_samples: int, substeps: int, seed: int, influences: Influences) -> dict:
    """The fields of a :class:`Result` that say what was run, the same for every engine.

    ``exp`` is the prepared experiment (:func:`rig.engines.experiment.prepare`), ``n_samples``
    the run's N; ``t`` [s] is k·T for k = 0 … N − 1.
    """
    robot, period_s = exp.robot, exp.robot["sample_period_s"]
    return {
        "config": exp.path,
        "robot": robot["name"],
        "joint_names": list(robot["joint_names"]),
        "law": exp.controller["law"],
        "target_deg": np.asarray(exp.controller["target_deg"], dtype=float),
        "gains": describe(exp.controller)["gains"],
        "period_s": period_s,
        "duration_s": n_samples * period_s,
        "substeps": substeps,
        "seed": int(seed),
        "influences": influences.as_dict(),
        "t": np.arange(n_samples) * period_s,
    }


def _segments(exp, switches) -> list:
    """[(first sample, Regulator, status)] of the run: the experiment's from 0, then one per
    switch entry; the status is the one the controller node publishes with that sample's command."""
    robot, period_s = exp.robot, exp.robot["sample_period_s"]
    values, out = dict(exp.controller), [(0, regulator(exp.controller, robot), None)]
    for e in switches:
        values[e.name] = typed(e.value, TABLES[CONTROLLER][e.name].type)
        k = e.sample(period_s)
        status = {**describe(values), "stamp_ns": contract.sample_time_ns(k, period_s)}
        out.append((k, regulator(values, robot), status))
    return out


def _segment_arrays(segments: list) -> tuple:
    """The kernel's per-segment arguments (seg_start, law, λ, K, target) and the shared rest."""
    args = [r.kernel_args for _, r in segments]
    return (
        np.array([k for k, _ in segments], dtype=np.int64),
        np.array([a[0] for a in args], dtype=np.int64),
        np.array([a[1] for a in args], dtype=np.float64),
        np.ascontiguousarray(np.stack([a[2] for a in args])),
        np.ascontiguousarray(np.stack([a[3] for a in args])),
        *args[0][4:],
    )


def _closed_loop(plant: Plant, estimator: BackwardDifference, segments: list, draws, n_samples: int):
    """Run the compiled closed loop (:func:`rig.engines.closed_loop.run_loop`) for ``n_samples``.

    Returns ``(logs, final, wall_s)``: the per-sample logs of shape (N, n) — q, q̇, applied τ and
    what the graph senses and commands (counts, estimate, τ, τ_raw) — and, in ``final``, the state
    at t = N·T with the final sample the graph senses and answers but does not apply.
    """
    N, n, T = n_samples, plant.q.shape[0], plant.dt_s
    arr = {k: np.empty((N, n)) for k in ("q", "qd", "tau_applied")}
    sensed = {k: np.empty((N + 1, n)) for k in ("q_est", "qd_est", "tau_cmd", "tau_raw")}
    sensed["counts"] = np.empty((N + 1, n), dtype=np.int64)
    # The drive noise of every sample, drawn up front from the stream the plant node draws
    # from one sample at a time (the same numbers: one stream, read in order).
    noise = (draws.noise_rng.standard_normal((N, n)) * draws.noise_sd_nm) if draws.noisy else np.zeros((0, n))
    q_final, qd_final = np.empty(n), np.empty(n)
    t0 = time.perf_counter()
    user = [r for _, r in segments if r.kernel_args is None]
    if user and len(segments) > 1:
        raise ConfigError("--switch", "-", "the batch engine runs a user law without switches: use --mode lockstep")
    if user:  # a user law in Python: the same kernels, the law between them
        reg = user[0]
        plant_args = (plant.model.kind, plant.model.kernel_constants(), plant.friction_rows, plant.torque_limit_nm)
        plant_args += (T, plant.substeps)
        cpr = estimator.cpr.astype(np.float64)
        run_python_loop(
            plant_args, plant.q, cpr, estimator.rad_per_count, reg, noise, N, {**arr, **sensed}, q_final, qd_final
        )
    else:
        _compiled_loop(plant, estimator, segments, noise, N, arr, sensed, q_final, qd_final)
    wall = time.perf_counter() - t0
    final = {"q_final": q_final, "qd_final": qd_final, "final_sample": Sample(**{k: v[N] for k, v in sensed.items()})}
    return {**arr, **{k: v[:N] for k, v in sensed.items()}}, final, wall


def _compiled_loop(plant, estimator, segments, noise, N, arr, sensed, q_final, qd_final):
    """The compiled closed loop of a built-in law (:func:`rig.engines.closed_loop.run_loop`)."""
    T = plant.dt_s
    run_loop(
        plant.model.kind,
        plant.model.kernel_constants(),
        plant.friction_rows,
        plant.torque_limit_nm,
        T,
        plant.substeps,
        plant.q,
        estimator.cpr.astype(np.float64),
        estimator.rad_per_count,
        *_segment_arrays(segments),
        noise,
        N,
        arr["q"],
        arr["qd"],
        sensed["counts"],
        sensed["q_est"],
        sensed["qd_est"],
        sensed["tau_cmd"],
        sensed["tau_raw"],
        arr["tau_applied"],
        q_final,
        qd_final,
    )


def _plant(exp, overrides: dict, draws, substeps: int) -> Plant:
    """The plant exactly as robot_sim_node builds it: the experiment's friction and gravity (or
    the overrides'), the influences' friction factors and initial angle."""
    robot = exp.robot
    friction_dict = overrides.get("friction") or exp.plant["friction"]
    gravity_nm = overrides.get("gravity_nm") if overrides.get("gravity_nm") is not None else exp.plant["gravity_nm"]
    model = build_model(robot)
    if gravity_nm is not None:
        model.gravity_nm = np.asarray(gravity_nm, dtype=float)
    friction = draws.friction(Friction.from_dict(friction_dict, exp.plant["friction_scale"]))
    return Plant(model, friction, robot["torque_limit_nm"], robot["sample_period_s"], substeps, q0_rad=draws.q0_rad)


#: What :func:`warm` compiles: (experiment, laws) per robot.
WARM_RUNS = (("buap_45_45_90", ("pd", "he1", "psi")), ("sanchez_2dof", ("psi",)))


def warm() -> float:
    """Compile (or load from the cache) every kernel entry point with the argument types the
    nodes and the batch engine pass: each robot's dynamics, plant, encoder and estimator,
    the laws (every law id), and a short batch run with and without drive noise. Returns
    the seconds it took; ``make`` calls it once after installing, so that no node compiles
    while a run waits for it."""
    t0 = time.perf_counter()
    for config, laws in WARM_RUNS:
        exp = load_experiment(config)
        robot = exp.robot
        n, T = robot["n"], robot["sample_period_s"]
        model = build_model(robot)
        model.forward_dynamics(np.zeros(n), np.zeros(n), np.zeros(n))
        model.constrained_dynamics(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool))
        model.mass_and_bias(np.zeros(n), np.zeros(n))
        Plant(model, Friction.from_dict(robot["friction"]), robot["torque_limit_nm"], T).warm()
        quantize(np.zeros(n), robot["counts_per_rev"])
        BackwardDifference(robot["counts_per_rev"], T).warm()
        for law in laws:
            regulator(dict(exp.controller, law=law), robot).warm()
        for influences in (None, {"torque_noise_frac": 0.01}):
            run_experiment(config, duration_s=4 * T, influences=influences)
    return time.perf_counter() - t0


if __name__ == "__main__":  # python -m rig.engines.batch: compile and cache every kernel (make does)
    print(
        f"rig.engines.batch: {'compiled' if JIT else 'interpreted (no numba)'} kernel entry points "
        f"ready in {warm():.1f} s"
    )
