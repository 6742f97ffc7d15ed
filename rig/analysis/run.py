"""A run's time series and settings history, read from its bag alone.

Any rosbag2 MCAP bag (or bare ``.mcap``) holding the rig's topics will do — ours, one
of ``ros2 bag record -s mcap`` or of rosbags' Writer — found by name and type:

- ``/sim/joint_states`` (sensor_msgs/JointState): true q, q̇ and the applied torque
  (effort). **Required.**
- a controller's ``…/status`` (std_msgs/String, JSON ``{law, target_deg, gains}``): the
  target q_d and the law in force, and every change of them. **Required**.
- ``/joint_states`` (the estimate): for the estimated-vs-true velocity error (optional).
- every topic's message count, and the log times of the main topics.

Time
----
The time axis is the ``header.stamp`` of ``/sim/joint_states`` (the plant's clock when
it published the sample: simulated time in lockstep, wall time in realtime), or the log
time when the stamps do not increase (e.g. all zero). **t = 0** is the last sample at
rest before the first sample in which a torque acts (effort ≠ 0) or the arm has moved:
until its first command the plant holds the arm still and publishes zero effort, so
that sample is the initial state q(0) of the paper's experiment. If the bag starts with
the arm already moving, t = 0 is its first sample. A bag that holds exactly the run
(``rig run``: the truth stamped 0 once, then T, 2T, …; :func:`exact_run`) starts at its
sample 0 whatever the torque: a first command that arrives late is part of the run.

Controller switches: a status message applies to the truth samples received (log time)
at or after it; the first status also applies to the samples before it (it is latched
and may reach the recorder after the first samples). A status that carries ``stamp_ns``
(the stamp of the first state the settings act on: the rig's controller and the batch
engine write it) applies from the truth sample of that stamp when there is one (lockstep,
batch: the estimate is stamped k·T), else (realtime: the estimate has a wall stamp) from
the last truth sample received before the status, the reading the controller had just
acted on. A segment is a stretch with the same law, target and gains.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from rig.bags import open_bag
from rig.base import contract
from rig.base.errors import AnalysisError
from rig.base.robots import ROBOTS, load_robot

#: The robot file assumed for a bag of n joints whose joint names match no robot file.
ROBOT_BY_JOINT_COUNT = {2: "sanchez_2dof", 3: "buap_3dof"}
#: An estimate is matched to a truth sample received within this many samples of it ...
MATCH_SPAN = 5
#: ... whose position it reads to within this [deg] (an encoder count is ~1e-4 deg).
MATCH_TOL_DEG = 0.01
#: Targets closer than this [deg] are the same setting.
SAME_TARGET_TOL_DEG = 1e-12


@dataclass
class Run:
    """The arrays of one run, from a bag. Times in seconds from t = 0 (module docstring).

    N truth samples, n joints, M estimates.
    """

    path: str
    robot: dict
    joint_names: list
    t: np.ndarray  # (N,) truth sample times [s]
    log_ns: np.ndarray  # (N,) truth log times [ns]
    q_deg: np.ndarray  # (N, n) true position [deg]
    v_deg: np.ndarray  # (N, n) true velocity [deg/s]
    tau: np.ndarray  # (N, n) applied torque [N·m] (NaN where the bag has no effort)
    qd_deg: np.ndarray  # (N, n) target in force at each sample [deg]
    segment: np.ndarray  # (N,) segment index of each sample
    settings: list  # per segment: {law, target_deg, gains}
    controller: str | None
    time_source: str
    t0_stamp_ns: int
    topics: dict  # topic → message count
    est_log_ns: np.ndarray | None = None  # (M,) estimate log times [ns]
    est_q_deg: np.ndarray | None = None  # (M, n) estimated position [deg]
    est_v_deg: np.ndarray | None = None  # (M, n) estimated velocity [deg/s]
    log_times: dict = field(default_factory=dict)  # topic → log times [ns] (main topics)

    @property
    def error_deg(self) -> np.ndarray:
        """q̃ = q_d − q of the true state, shape (N, n) [deg]."""
        return self.qd_deg - self.q_deg


@dataclass
class _Messages:
    """What one pass over the bag collects (rows as read, before any array is made)."""

    names: list | None = None
    truth: list = field(default_factory=list)  # (log_ns, stamp_ns, *q, *v, *effort)
    estimates: list = field(default_factory=list)  # (log_ns, *q, *v)
    events: list = field(default_factory=list)  # (log_ns, settings)
    log_times: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------
# Which topics
# --------------------------------------------------------------------------------------


def _controller_topics(bag, suffix: str) -> list[str]:
    """The non-empty topics ``/<ns>/<node>/<suffix>`` of the contract's type for ``suffix``."""
    tail = "/" + suffix.removeprefix("~/")
    return [
        t
        for t in bag.topics_of_type(contract.CONTROLLER_TYPES[suffix])
        if t.endswith(tail) and t.count("/") >= 2 and bag.topics[t].count > 0
    ]


def _named_controller(bag, controller: str) -> str:
    node = controller if controller.startswith("/") else "/" + controller
    topic = node.rstrip("/") + "/" + contract.CONTROLLER_STATUS.removeprefix("~/")
    if topic in bag.topics and bag.topics[topic].count:
        return topic
    raise AnalysisError(
        f"{bag.path}: no messages on {node}/status (std_msgs/msg/String): "
        f"the target q_d of controller {node} is needed for L²"
    )


def choose_controller(bag, controller: str | None) -> str:
    """The status topic of the controller to analyse.

    Named (``controller``), else the default controller's, else the only one; several
    controllers and no name is an :class:`AnalysisError`.
    """
    if controller:
        return _named_controller(bag, controller)
    found = _controller_topics(bag, contract.CONTROLLER_STATUS)
    default = contract.controller_topic(contract.CONTROLLER_STATUS)
    if default in found:
        return default
    if len(found) == 1:
        return found[0]
    if found:
        raise AnalysisError(f"{bag.path}: several controllers ({', '.join(found)}); choose one with --controller")
    raise AnalysisError(
        f"{bag.path}: no messages on {contract.controller_topic(contract.CONTROLLER_STATUS)} "
        f"(std_msgs/msg/String, the controller status): the target q_d is needed for L²"
    )


def _torque_topic(ctrl_topic: str) -> str:
    """The torque command topic of the controller that publishes ``ctrl_topic``."""
    parts = ctrl_topic.strip("/").split("/")
    return contract.controller_topic(contract.CONTROLLER_TORQUE, parts[-2], "/" + "/".join(parts[:-2]))


def robot_for(joint_names: list, name: str | None) -> dict:
    """The robot file ``name``, else the one whose joint names match, else by joint count."""
    if name:
        return load_robot(name)
    for robot in (load_robot(r) for r in ROBOTS):
        if list(robot["joint_names"]) == list(joint_names):
            return robot
    if len(joint_names) in ROBOT_BY_JOINT_COUNT:
        return load_robot(ROBOT_BY_JOINT_COUNT[len(joint_names)])
    raise AnalysisError(f"no robot file has {len(joint_names)} joints ({joint_names}); pass --robot")


# --------------------------------------------------------------------------------------
# One pass over the bag
# --------------------------------------------------------------------------------------


def _truth_row(msg, data, names: list) -> tuple | None:
    n = len(names)
    if len(data.position) != n or len(data.velocity) != n:
        return None
    effort = list(data.effort) if len(data.effort) == n else [math.nan] * n
    return (msg.log_time_ns, contract.stamp_to_ns(data.header.stamp), *data.position, *data.velocity, *effort)


def _status_settings(data) -> dict | None:
    """{law, target_deg, gains[, robot]} of a status message, None if it is not one."""
    try:
        s = json.loads(data.data)
        target = [float(v) for v in s["target_deg"]]
    except (ValueError, KeyError, TypeError):
        return None
    out = {"law": str(s.get("law", "unknown")), "target_deg": target, "gains": s.get("gains", {})}
    if isinstance(s.get("robot"), str):
        out["robot"] = s["robot"]
    if isinstance(s.get("stamp_ns"), int):
        out["stamp_ns"] = s["stamp_ns"]
    return out


def _read(bag, ctrl_topic: str, est_topic: str | None) -> _Messages:
    """Collect the truth, estimate and settings rows and the main topics' log times."""
    main = [contract.ENCODER_COUNTS, contract.JOINT_STATES, _torque_topic(ctrl_topic)]
    out = _Messages(log_times={t: [] for t in main if t in bag.topics})
    decode = [contract.TRUE_JOINT_STATES, ctrl_topic] + ([est_topic] if est_topic else [])
    for m in bag.messages(decode + list(out.log_times), decode=True):
        if m.topic in out.log_times:
            out.log_times[m.topic].append(m.log_time_ns)
        d = m.data
        if m.topic == contract.TRUE_JOINT_STATES:
            out.names = list(d.name) if out.names is None else out.names
            row = _truth_row(m, d, out.names)
            if row is not None:
                out.truth.append(row)
        elif m.topic == est_topic:
            if len(d.position) and len(d.position) == len(d.velocity):
                out.estimates.append((m.log_time_ns, *d.position, *d.velocity))
        elif m.topic == ctrl_topic:
            settings = _status_settings(d)
            if settings is not None:
                out.events.append((m.log_time_ns, settings))
    if not out.truth:
        raise AnalysisError(
            f"{bag.path}: no usable message on {contract.TRUE_JOINT_STATES} (position and velocity per joint)"
        )
    if not out.events:
        raise AnalysisError(f"{bag.path}: no usable message on {ctrl_topic} (JSON with target_deg)")
    return out


# --------------------------------------------------------------------------------------
# From rows to arrays
# --------------------------------------------------------------------------------------


def _time_axis(log_ns: np.ndarray, stamp_ns: np.ndarray) -> tuple[np.ndarray, str]:
    """The header stamps [ns] if they increase over the run, else the log times."""
    if len(stamp_ns) > 1 and np.all(np.diff(stamp_ns) >= 0) and stamp_ns[-1] > stamp_ns[0]:
        return stamp_ns, "header.stamp"
    return log_ns, "log_time"


def exact_run(stamp_ns: np.ndarray, time_source: str) -> bool:
    """Whether the truth starts at the run's sample 0: stamped 0 once (no braked copies), then increasing."""
    return time_source == "header.stamp" and len(stamp_ns) > 1 and stamp_ns[0] == 0 and stamp_ns[1] > 0


def start_index(q_rad: np.ndarray, tau_nm: np.ndarray) -> int:
    """Index of t = 0: the last sample at rest before the first with a torque or a motion.

    ``q_rad``, ``tau_nm`` shape (N, n); NaN torques count as zero.
    """
    active = np.flatnonzero(np.any(np.nan_to_num(tau_nm) != 0.0, axis=1) | np.any(q_rad != q_rad[0], axis=1))
    return max(0, int(active[0]) - 1) if len(active) else 0


def same_settings(a: dict, b: dict) -> bool:
    """Whether two settings {law, target_deg, gains} are the same (targets to 1e-12 deg)."""
    ta, tb = a.get("target_deg", []), b.get("target_deg", [])
    return (
        a.get("law") == b.get("law")
        and a.get("gains") == b.get("gains")
        and len(ta) == len(tb)
        and np.allclose(ta, tb, rtol=0, atol=SAME_TARGET_TOL_DEG)
    )


def _segments(events: list, log_ns: np.ndarray) -> tuple[np.ndarray, list]:
    """(segment index per sample (N,), settings per segment) from the settings events.

    ``events`` are (position, settings) and ``log_ns`` the samples' positions on the same
    axis (``load_run`` passes truth indices). Each sample takes the last event at or
    before it (the first event also covers the samples before it); consecutive equal
    settings are one segment, and only the segments that hold samples are kept,
    renumbered from 0.
    """
    events = sorted(events, key=lambda e: e[0])
    ev_ns = np.array([e[0] for e in events], dtype=np.int64)
    which = np.maximum(np.searchsorted(ev_ns, log_ns, side="right") - 1, 0)
    settings, seg_of_event = [], []
    for _, s in events:
        if not settings or not same_settings(settings[-1], s):
            settings.append(s)
        seg_of_event.append(len(settings) - 1)
    segment = np.asarray(seg_of_event)[which]
    used, segment = np.unique(segment, return_inverse=True)
    return segment.reshape(-1), [settings[int(s)] for s in used]


def _event_samples(events: list, log_ns: np.ndarray, stamp_ns: np.ndarray) -> list:
    """(index of the first truth sample it acts on, settings) of every settings event (module docstring).

    By index, not log time: a lockstep recorder stamps many messages with one /clock time.
    """
    out = []
    for t_ns, s in events:
        at = np.flatnonzero(stamp_ns == s["stamp_ns"]) if "stamp_ns" in s else []
        if len(at):
            i = int(at[0])
        elif "stamp_ns" in s:
            i = max(int(np.searchsorted(log_ns, t_ns, side="right")) - 1, 0)
        else:
            i = int(np.searchsorted(log_ns, t_ns, side="left"))
        out.append((i, s))
    return out


def _estimates(rows: list, n: int):
    """(log times [ns] (M,), q [deg] (M, n), v [deg/s] (M, n)) of the n-joint estimates, or Nones."""
    rows = [r for r in rows if len(r) == 1 + 2 * n]
    if not rows:
        return None, None, None
    e = np.array([r[1:] for r in rows], dtype=float)
    return np.array([r[0] for r in rows], dtype=np.int64), np.degrees(e[:, :n]), np.degrees(e[:, n:])


def _run_robot(msgs: _Messages, robot: str | None, n: int) -> dict:
    named = robot or next((s["robot"] for _, s in msgs.events if s.get("robot")), None)
    rob = robot_for(msgs.names, named)
    if rob["n"] != n:
        raise AnalysisError(f"robot {rob['name']} has {rob['n']} joints, {contract.TRUE_JOINT_STATES} has {n}")
    return rob


def load_run(path, controller: str | None = None, robot: str | None = None) -> Run:
    """Read the arrays of a run from its bag (module docstring); raises BagError / AnalysisError."""
    bag = open_bag(path)
    truth_topic = contract.TRUE_JOINT_STATES
    if truth_topic not in bag.topics or bag.topics[truth_topic].count == 0:
        raise AnalysisError(
            f"{bag.path}: no messages on {truth_topic} "
            f"({contract.TYPES[truth_topic]}, the true state): needed for every index"
        )
    ctrl_topic = choose_controller(bag, controller)
    est = bag.topics.get(contract.JOINT_STATES)
    msgs = _read(bag, ctrl_topic, contract.JOINT_STATES if est and est.count else None)
    n = len(msgs.names)
    log_ns = np.array([r[0] for r in msgs.truth], dtype=np.int64)
    stamp_ns = np.array([r[1] for r in msgs.truth], dtype=np.int64)
    values = np.array([r[2:] for r in msgs.truth], dtype=float)
    time_ns, time_source = _time_axis(log_ns, stamp_ns)
    i0 = 0 if exact_run(stamp_ns, time_source) else start_index(values[:, :n], values[:, 2 * n :])
    events = [(i - i0, s) for i, s in _event_samples(msgs.events, log_ns, stamp_ns)]
    log_ns, time_ns, values = log_ns[i0:], time_ns[i0:], values[i0:]
    segment, settings = _segments(events, np.arange(len(log_ns)))
    for s in settings:
        if len(s["target_deg"]) != n:
            raise AnalysisError(
                f"{bag.path}: {ctrl_topic} has a target of {len(s['target_deg'])} joints, {truth_topic} has {n}"
            )
    est_log, est_q, est_v = _estimates(msgs.estimates, n)
    return Run(
        path=str(bag.path),
        robot=_run_robot(msgs, robot, n),
        joint_names=msgs.names,
        t=(time_ns - time_ns[0]) / 1e9,
        log_ns=log_ns,
        q_deg=np.degrees(values[:, :n]),
        v_deg=np.degrees(values[:, n : 2 * n]),
        tau=values[:, 2 * n :],
        qd_deg=np.array([settings[k]["target_deg"] for k in segment], dtype=float),
        segment=segment,
        settings=settings,
        controller=ctrl_topic.rsplit("/", 1)[0],
        time_source=time_source,
        t0_stamp_ns=int(time_ns[0]),
        topics={k: v.count for k, v in bag.topics.items()},
        est_log_ns=est_log,
        est_q_deg=est_q,
        est_v_deg=est_v,
        log_times={k: np.asarray(v, dtype=np.int64) for k, v in msgs.log_times.items()},
    )


# --------------------------------------------------------------------------------------
# Estimates against the truth
# --------------------------------------------------------------------------------------


def match_estimates(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (estimate index, truth index), each an int array (P,).

    Each estimate goes with the truth sample of the same encoder reading: among the
    truth samples received within ±MATCH_SPAN of it (log time), the one whose position
    is closest, if within MATCH_TOL_DEG; one estimate per truth sample. Estimates
    received before the first analysed truth sample are not matched.
    """
    if run.est_log_ns is None or not len(run.est_log_ns):
        return np.array([], dtype=int), np.array([], dtype=int)
    j = np.searchsorted(run.log_ns, run.est_log_ns, side="right") - 1
    n_truth = len(run.log_ns)
    best = np.full(len(j), -1)
    best_err = np.full(len(j), np.inf)
    for off in range(-MATCH_SPAN, MATCH_SPAN + 1):
        c = j + off
        ok = (c >= 0) & (c < n_truth)
        err = np.full(len(j), np.inf)
        err[ok] = np.max(np.abs(run.est_q_deg[ok] - run.q_deg[c[ok]]), axis=1)
        better = err < best_err
        best[better], best_err[better] = c[better], err[better]
    ok = (best >= 0) & (j >= 0) & (best_err <= MATCH_TOL_DEG)
    _, first = np.unique(np.where(ok, best, -1), return_index=True)
    once = np.zeros(len(best), dtype=bool)
    once[first] = True
    ok &= once
    return np.flatnonzero(ok), best[ok]
