"""The batch engine: one experiment in one process, no DDS, no rclpy.

It drives the very core objects the nodes drive, in the order the graph runs them.
At every sample k (t = k·T):

1. the plant's true state is quantised by the encoder board (``quantize``)   — robot_sim_node
2. the counts become angles and backward-difference velocities              — encoder_node
3. the regulator turns them into a saturated command (and its raw value)    — controller_node
4. the plant steps one period T under that command, held constant (ZOH)     — robot_sim_node

which is the lockstep graph's order (the plant steps to k+1 only once the command of
sample k has arrived), so a lockstep run and a batch run of one config give the same
floating-point numbers. With every influence off (the default) a run is deterministic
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

from dataclasses import asdict, dataclass, field, fields

import numpy as np

from rig.analysis import metrics


@dataclass(frozen=True)
class Influences:
    """Seeded run-to-run variation of a real rig (module docstring). All 0 = off."""

    q0_dither_counts: float = 0.0
    friction_variation: float = 0.0
    torque_noise_frac: float = 0.0

    def __post_init__(self):
        from robot_sim_node.influences import check

        reason = check(self.q0_dither_counts, self.friction_variation, self.torque_noise_frac)
        if reason:
            raise ValueError(reason)

    @classmethod
    def of(cls, value) -> "Influences":
        """From None (all off), an Influences, or a dict of some of its fields."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {f.name for f in fields(cls)}
            if unknown:
                raise ValueError(f"unknown influence(s) {sorted(unknown)} (known: "
                                 f"{', '.join(f.name for f in fields(cls))})")
            return cls(**value)
        raise TypeError(f"influences must be None, a dict or Influences, got {type(value).__name__}")

    @property
    def any(self) -> bool:
        return any(getattr(self, f.name) > 0 for f in fields(self))

    def as_dict(self) -> dict:
        return asdict(self)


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

    ``q_final``, ``qd_final`` are the state at t = N·T.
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
    plant: dict                      # friction actually used, true gravity, friction factors, q0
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
            "config": self.config, "robot": self.robot, "law": self.law,
            "target_deg": [float(v) for v in self.target_deg], "gains": self.gains,
            "duration_s": self.duration_s, "period_s": self.period_s, "substeps": self.substeps,
            "seed": self.seed, "influences": self.influences,
            "final_error_deg": [float(v) for v in self.target_deg - np.degrees(self.q_final)],
            "peak_tau_nm": [float(v) for v in np.abs(self.tau_applied).max(axis=0)],
        }
        out.update(self.indices())
        return out

    def to_bag(self, path) -> str:
        """Write the run as a rosbag2/MCAP bag of the graph's topics (via :mod:`rig.bags.bag`)."""
        from rig.engines.batch_bag import write_result

        return write_result(self, path)


def run_experiment(config, law=None, target_deg=None, duration_s: float = 5.0, seed: int = 0,
                   influences=None, plant_overrides=None, substeps=None) -> Result:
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

    Raises
    ------
    ConfigError
        For a bad file or bad law/target (one line naming file and key).
    """
    import time

    from controller_node.settings import regulator
    from encoder_node.estimator import BackwardDifference
    from robot_sim_node.dynamics import build_model
    from robot_sim_node.friction import Friction
    from robot_sim_node.influences import draw as draw_influences
    from robot_sim_node.plant import Plant

    from rig.base import kernel
    from rig.engines.experiment import prepare

    exp = prepare(config, law, target_deg)
    infl = Influences.of(influences)
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")

    robot = exp.robot
    n, T = robot["n"], robot["sample_period_s"]
    cpr = robot["counts_per_rev"]
    steps = int(exp.plant["substeps"] if substeps is None else substeps)
    overrides = plant_overrides or {}
    friction_dict = overrides.get("friction") or exp.plant["friction"]
    gravity_nm = overrides.get("gravity_nm") if overrides.get("gravity_nm") is not None else exp.plant["gravity_nm"]

    # The plant, exactly as robot_sim_node builds it (influences drawn by the same core).
    draws = draw_influences(int(seed), cpr, robot["torque_limit_nm"], **infl.as_dict())
    model = build_model(robot)
    if gravity_nm is not None:
        model.gravity_nm = np.asarray(gravity_nm, dtype=float)
    friction = draws.friction(Friction.from_dict(friction_dict, exp.plant["friction_scale"]))
    factors, q0 = draws.friction_factors, draws.q0_rad
    plant = Plant(model, friction, robot["torque_limit_nm"], T, steps, q0_rad=q0)
    estimator = BackwardDifference(cpr, T)  # as encoder_node
    reg = regulator(exp.controller, robot)  # as controller_node

    N = int(round(duration_s / T))
    arr = {k: np.empty((N, n)) for k in ("q", "qd", "q_est", "qd_est", "tau_cmd", "tau_raw", "tau_applied")}
    counts_log = np.empty((N, n), dtype=np.int64)
    # The drive noise of every sample, drawn up front from the stream the plant node draws
    # from one sample at a time (the same numbers: one stream, read in order).
    noise = (draws.noise_rng.standard_normal((N, n)) * draws.noise_sd_nm) if draws.noisy else np.zeros((0, n))
    q_final, qd_final = np.empty(n), np.empty(n)
    t0 = time.perf_counter()
    kernel.run_loop(model.kind, model.kernel_constants(), plant.friction_rows, plant.torque_limit_nm, T, steps,
                    plant.q, estimator.cpr.astype(np.float64), estimator.rad_per_count,
                    reg._law_id, reg._lam, reg._K, reg.target_rad, reg.torque_limit_nm, reg._gkind, reg._gcoef,
                    noise, N, arr["q"], arr["qd"], counts_log, arr["q_est"], arr["qd_est"], arr["tau_cmd"],
                    arr["tau_raw"], arr["tau_applied"], q_final, qd_final)
    wall = time.perf_counter() - t0

    from controller_node.laws import GAIN_KEYS
    group, keys = GAIN_KEYS[exp.controller["law"]]
    return Result(
        config=exp.path, robot=robot["name"], joint_names=list(robot["joint_names"]),
        law=exp.controller["law"], target_deg=np.asarray(exp.controller["target_deg"], dtype=float),
        gains={k: list(exp.controller[f"{group}.{k}"]) for k in keys},
        period_s=T, duration_s=N * T, substeps=steps, seed=int(seed), influences=infl.as_dict(),
        plant={"friction": {k: [float(x) for x in v] for k, v in asdict(friction).items()},
               "gravity_nm": [float(v) for v in model.gravity_nm],
               "friction_factors": [float(v) for v in factors],
               "q0_rad": [float(v) for v in (np.zeros(n) if q0 is None else q0)]},
        t=np.arange(N) * T, counts=counts_log, q_final=q_final, qd_final=qd_final,
        wall_s=wall, **arr,
    )
