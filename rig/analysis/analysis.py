"""A run's numbers and plots from its bag alone (``rig analyze``, ``rig compare``).

Any rosbag2 MCAP bag (or bare ``.mcap``) holding the rig's topics will do — ours, one
of ``ros2 bag record -s mcap`` or of rosbags' Writer — found by name and type:

- ``/sim/joint_states`` (sensor_msgs/JointState): true q, q̇ and the applied torque
  (effort). **Required.**
- a controller's ``…/status`` (std_msgs/String, JSON ``{law, target_deg, gains}``): the
  target q_d and the law in force, and every change of them. **Required** (or, failing
  it, a controller's ``…/reference`` JointState, q_d in rad; the law is then unknown).
- ``/joint_states`` (the estimate): for the estimated-vs-true velocity error (optional).
- every topic's message count.

Time
----
The time axis is the ``header.stamp`` of ``/sim/joint_states`` (the plant's clock when
it published the sample: simulated time in lockstep, wall time in realtime), or the log
time when the stamps do not increase (e.g. all zero). **t = 0** is the last sample at
rest before the first sample in which a torque acts (effort ≠ 0) or the arm has moved:
until its first command the plant holds the arm still and publishes zero effort, so
that sample is the initial state q(0) of the paper's experiment. If the bag starts with
the arm already moving, t = 0 is its first sample. Times in the output are seconds from
t = 0; ``--window T0 T1`` restricts every index to those times.

Controller switches: a status message applies to the truth samples received (log time)
at or after it; the first status also applies to the samples before it (it is latched
and may reach the recorder after the first samples). A segment is a stretch with the
same law, target and gains; a switch is a boundary between segments, placed at the first
sample of the new segment.

Indices (per run, i.e. the window, and per segment)
----------------------------------------------------
- ``l2_deg``: L²[q̃] = sqrt( (1/(t1 − t0)) ∫ ‖q̃‖² dt ) in degrees (MODEL.md §2), q̃ =
  q_d − q of the true state, integrated with the trapezoidal rule over the samples (the
  piecewise-linear interpolant of ‖q̃‖², cut exactly at the window's ends).
  ``rule="riemann"`` gives instead the mean of ‖q̃_k‖² over the samples with t0 ≤ t_k
  < t1 (a left Riemann sum, as :mod:`rig.analysis.metrics` computes from a batch run).
- ``l2_last_1s_deg``: the same over the last second.
- ``steady_error_deg``: the time mean of q̃ over the last 0.1 s, per joint.
- ``settling_time_s``: per joint, the time from the start after which q stays within
  ±2 % of the step (from q at the start to its final value, the mean over the last
  0.1 s; at least ±0.01 deg); ``null`` if it has not settled before the end.
- ``overshoot_pct``: per joint, how far q goes past its final value before the last
  0.1 s (which defines that value), in % of the step;
  ``overshoot_deg``: how far past the target q_d, in degrees (0 when it does not).
- ``peak_torque_nm``: max |applied torque| per joint; ``saturation_fraction``: the
  fraction of samples with |applied| ≥ limit·(1 − 1e-9), the limits of the robot file
  (``--robot``, else a ``robot`` key of the status JSON if it has one, else the robot
  whose joint names match, else ``buap_3dof`` for 3 joints and ``sanchez_2dof`` for 2).
- ``sample_period``: statistics of the actual period (ms) of the truth stamps and of
  the log times of the main topics.
- ``velocity_error``: the estimate (``/joint_states``) against the truth, each estimate
  matched to the truth sample of the same encoder reading (:func:`match_estimates`), in
  deg/s; ``matched`` of ``estimates`` (an estimate after a stall of the estimator, which
  divides several samples' motion by one period, is part of the error it measures).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from rig.base import contract
from rig.bags import open_bag
from rig.base.errors import BagError

SETTLING_BAND = 0.02
SETTLING_FLOOR_DEG = 0.01
STEADY_TAIL_S = 0.1
LAST_S = 1.0
SATURATION_TOL = 1e-9
RULES = ("trapezoid", "riemann")
#: An estimate is matched to a truth sample received within this many samples of it ...
MATCH_SPAN = 5
#: ... whose position it reads to within this [deg] (an encoder count is ~1e-4 deg).
MATCH_TOL_DEG = 0.01


class _LazyNumpy:
    """numpy on first use, so that ``rig --help`` does not import it (the CLI registers from here)."""

    def __getattr__(self, name):
        import numpy

        globals()["np"] = numpy
        return getattr(numpy, name)


np = _LazyNumpy()


class AnalysisError(BagError):
    """The bag lacks what an index needs; one line naming the topic."""


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------

@dataclass
class Run:
    """The arrays of one run, from a bag. Times in seconds from t = 0 (see module docstring)."""

    path: str
    robot: dict
    joint_names: list
    t: np.ndarray                # (N,) truth sample times [s]
    log_ns: np.ndarray           # (N,) truth log times [ns]
    q_deg: np.ndarray            # (N, n)
    v_deg: np.ndarray            # (N, n) true velocity [deg/s]
    tau: np.ndarray              # (N, n) applied torque [N m]
    qd_deg: np.ndarray           # (N, n) target in force at each sample
    segment: np.ndarray          # (N,) segment index of each sample
    settings: list               # per segment: {law, target_deg, gains}
    controller: str | None
    time_source: str
    t0_stamp_ns: int
    topics: dict
    est_log_ns: np.ndarray | None = None
    est_q_deg: np.ndarray | None = None
    est_v_deg: np.ndarray | None = None
    log_times: dict = field(default_factory=dict)   # topic → log times [ns] (main topics)


def _status_topics(bag) -> list[str]:
    suffix = "/" + contract.CONTROLLER_STATUS.removeprefix("~/")
    return [t for t in bag.topics_of_type(contract.CONTROLLER_TYPES[contract.CONTROLLER_STATUS])
            if t.endswith(suffix) and t.count("/") >= 2 and bag.topics[t].count > 0]


def _reference_topics(bag) -> list[str]:
    suffix = "/" + contract.CONTROLLER_REFERENCE.removeprefix("~/")
    return [t for t in bag.topics_of_type(contract.CONTROLLER_TYPES[contract.CONTROLLER_REFERENCE])
            if t.endswith(suffix) and t.count("/") >= 2 and bag.topics[t].count > 0]


def _choose_controller(bag, controller: str | None) -> tuple[str, str]:
    """(kind, topic): the status (or reference) topic of the controller to analyse."""
    if controller:
        node = controller if controller.startswith("/") else "/" + controller
        for kind, suffix in (("status", contract.CONTROLLER_STATUS), ("reference", contract.CONTROLLER_REFERENCE)):
            topic = node.rstrip("/") + "/" + suffix.removeprefix("~/")
            if topic in bag.topics and bag.topics[topic].count:
                return kind, topic
        raise AnalysisError(f"{bag.path}: no messages on {node}/status (std_msgs/msg/String): "
                            f"the target q_d of controller {node} is needed for L²")
    for kind, found in (("status", _status_topics(bag)), ("reference", _reference_topics(bag))):
        if not found:
            continue
        default = contract.controller_topic(contract.CONTROLLER_STATUS if kind == "status"
                                            else contract.CONTROLLER_REFERENCE)
        if default in found:
            return kind, default
        if len(found) == 1:
            return kind, found[0]
        raise AnalysisError(f"{bag.path}: several controllers ({', '.join(found)}); choose one with --controller")
    raise AnalysisError(f"{bag.path}: no messages on {contract.controller_topic(contract.CONTROLLER_STATUS)} "
                        f"(std_msgs/msg/String, the controller status): the target q_d is needed for L²")


def _robot_for(joint_names: list, name: str | None):
    from rig.base.robots import ROBOTS, load_robot

    if name:
        return load_robot(name)
    robots = [load_robot(r) for r in ROBOTS]
    for r in robots:
        if list(r["joint_names"]) == list(joint_names):
            return r
    by_n = {2: "sanchez_2dof", 3: "buap_3dof"}
    if len(joint_names) in by_n:
        return load_robot(by_n[len(joint_names)])
    raise AnalysisError(f"no robot file has {len(joint_names)} joints ({joint_names}); pass --robot")


def _same_settings(a: dict, b: dict) -> bool:
    ta, tb = a.get("target_deg", []), b.get("target_deg", [])
    return (a.get("law") == b.get("law") and a.get("gains") == b.get("gains") and len(ta) == len(tb)
            and np.allclose(ta, tb, rtol=0, atol=1e-12))


def load_run(path, controller: str | None = None, robot: str | None = None) -> Run:
    """Read the arrays of a run from its bag (raises BagError / AnalysisError)."""
    bag = open_bag(path)
    truth_topic = contract.TRUE_JOINT_STATES
    if truth_topic not in bag.topics or bag.topics[truth_topic].count == 0:
        raise AnalysisError(f"{bag.path}: no messages on {truth_topic} "
                            f"({contract.TYPES[truth_topic]}, the true state): needed for every index")
    kind, ctrl_topic = _choose_controller(bag, controller)
    est_topic = contract.JOINT_STATES if bag.topics.get(contract.JOINT_STATES, None) and \
        bag.topics[contract.JOINT_STATES].count else None
    main_topics = [contract.ENCODER_COUNTS, contract.JOINT_STATES,
                   contract.controller_topic(contract.CONTROLLER_TORQUE, ctrl_topic.rsplit("/", 2)[1],
                                             "/" + "/".join(ctrl_topic.strip("/").split("/")[:-2]))]
    log_times = {t: [] for t in main_topics if t in bag.topics}
    decode_topics = [truth_topic, ctrl_topic] + ([est_topic] if est_topic else [])

    truth, est, events = [], [], []
    names = None
    for m in bag.messages(decode_topics + list(log_times), decode=True):
        if m.topic in log_times:
            log_times[m.topic].append(m.log_time_ns)
        if m.topic == truth_topic:
            d = m.data
            if names is None:
                names = list(d.name)
            n = len(names)
            if len(d.position) != n or len(d.velocity) != n:
                continue
            eff = list(d.effort) if len(d.effort) == n else [math.nan] * n
            stamp = int(d.header.stamp.sec) * 1_000_000_000 + int(d.header.stamp.nanosec)
            truth.append((m.log_time_ns, stamp, *d.position, *d.velocity, *eff))
        elif m.topic == est_topic:
            d = m.data
            if len(d.position) and len(d.position) == len(d.velocity):
                est.append((m.log_time_ns, *d.position, *d.velocity))
        elif m.topic == ctrl_topic:
            if kind == "status":
                try:
                    s = json.loads(m.data.data)
                    target = [float(v) for v in s["target_deg"]]
                except (ValueError, KeyError, TypeError):
                    continue
                events.append((m.log_time_ns, {"law": str(s.get("law", "unknown")), "target_deg": target,
                                               "gains": s.get("gains", {}),
                                               **({"robot": s["robot"]} if isinstance(s.get("robot"), str) else {})}))
            else:
                events.append((m.log_time_ns, {"law": "unknown",
                                               "target_deg": [math.degrees(v) for v in m.data.position],
                                               "gains": {}}))
    if not truth:
        raise AnalysisError(f"{bag.path}: no usable message on {truth_topic} (position and velocity per joint)")
    if not events:
        raise AnalysisError(f"{bag.path}: no usable message on {ctrl_topic} (JSON with target_deg)")
    n = len(names)
    arr = np.array(truth, dtype=object)
    log_ns = np.array([r[0] for r in truth], dtype=np.int64)
    stamp_ns = np.array([r[1] for r in truth], dtype=np.int64)
    vals = np.array([r[2:] for r in truth], dtype=float)
    del arr
    q, v, tau = vals[:, :n], vals[:, n:2 * n], vals[:, 2 * n:]
    if len(stamp_ns) > 1 and np.all(np.diff(stamp_ns) >= 0) and stamp_ns[-1] > stamp_ns[0]:
        time_ns, time_source = stamp_ns, "header.stamp"
    else:
        time_ns, time_source = log_ns, "log_time"
    # t = 0: the last sample at rest before the first active one.
    tau0 = np.nan_to_num(tau)
    active = np.flatnonzero(np.any(tau0 != 0.0, axis=1) | np.any(q != q[0], axis=1))
    i0 = max(0, int(active[0]) - 1) if len(active) else 0
    t0_ns = int(time_ns[i0])
    keep = slice(i0, None)
    log_ns, time_ns, q, v, tau = log_ns[keep], time_ns[keep], q[keep], v[keep], tau[keep]
    t = (time_ns - t0_ns) / 1e9

    # Settings in force at each sample (by log time), then segments of equal settings.
    events.sort(key=lambda e: e[0])
    ev_t = np.array([e[0] for e in events], dtype=np.int64)
    which = np.searchsorted(ev_t, log_ns, side="right") - 1
    which[which < 0] = 0
    settings, seg_of_event = [], []
    for _, s in events:
        if not settings or not _same_settings(settings[-1], s):
            settings.append(s)
        seg_of_event.append(len(settings) - 1)
    segment = np.asarray(seg_of_event)[which]
    # Renumber to the segments that hold samples.
    used = np.unique(segment)
    remap = {int(s): k for k, s in enumerate(used)}
    segment = np.array([remap[int(s)] for s in segment])
    settings = [settings[int(s)] for s in used]
    for s in settings:
        if len(s["target_deg"]) != n:
            raise AnalysisError(f"{bag.path}: {ctrl_topic} has a target of {len(s['target_deg'])} joints, "
                                f"{truth_topic} has {n}")
    qd_deg = np.array([settings[k]["target_deg"] for k in segment], dtype=float)

    est_log = est_q = est_v = None
    if est:
        e = np.array([r[1:] for r in est if len(r) == 1 + 2 * n], dtype=float)
        if len(e):
            est_log = np.array([r[0] for r in est if len(r) == 1 + 2 * n], dtype=np.int64)
            est_q, est_v = np.degrees(e[:, :n]), np.degrees(e[:, n:])
    rob = _robot_for(names, robot or next((e[1].get("robot") for e in events if e[1].get("robot")), None))
    if rob["n"] != n:
        raise AnalysisError(f"robot {rob['name']} has {rob['n']} joints, {truth_topic} has {n}")
    return Run(
        path=str(bag.path), robot=rob, joint_names=names, t=t, log_ns=log_ns,
        q_deg=np.degrees(q), v_deg=np.degrees(v), tau=tau, qd_deg=qd_deg, segment=segment,
        settings=settings, controller=ctrl_topic.rsplit("/", 1)[0], time_source=time_source,
        t0_stamp_ns=t0_ns, topics={k: v.count for k, v in bag.topics.items()},
        est_log_ns=est_log, est_q_deg=est_q, est_v_deg=est_v,
        log_times={k: np.asarray(v, dtype=np.int64) for k, v in log_times.items()},
    )


# --------------------------------------------------------------------------------------
# Indices
# --------------------------------------------------------------------------------------

def window_integral(t, y, a: float, b: float) -> np.ndarray:
    """∫_a^b of the piecewise-linear interpolant of samples ``y`` (N,) or (N, k) at times ``t``."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    a, b = max(a, t[0]), min(b, t[-1])
    if not b > a:
        return np.zeros(y.shape[1:])
    i0 = np.searchsorted(t, a, side="right")
    i1 = np.searchsorted(t, b, side="left")
    y2 = y.reshape(len(t), -1)
    ya = np.array([np.interp(a, t, c) for c in y2.T])
    yb = np.array([np.interp(b, t, c) for c in y2.T])
    tt = np.concatenate([[a], t[i0:i1], [b]])
    yy = np.vstack([ya, y2[i0:i1], yb])
    dt = np.diff(tt)[:, None]
    out = np.sum(dt * (yy[1:] + yy[:-1]) / 2.0, axis=0)
    return out.reshape(y.shape[1:])


def window_mean(t, y, a: float, b: float, rule: str = "trapezoid") -> np.ndarray:
    """Time mean of ``y`` over [a, b] (``trapezoid``) or sample mean over a ≤ t < b (``riemann``)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if rule == "riemann":
        sel = (t >= a - 1e-12) & (t < b - 1e-12)
        if not sel.any():
            sel = (t >= a - 1e-12) & (t <= b + 1e-12)
        return y[sel].mean(axis=0)
    a, b = max(a, t[0]), min(b, t[-1])
    if not b > a:
        return y[np.argmin(np.abs(t - a))]
    return window_integral(t, y, a, b) / (b - a)


def l2_deg(t, err_deg, a: float, b: float, rule: str = "trapezoid") -> float:
    """L²[q̃] over [a, b] [deg]: sqrt of the time mean of ‖q̃‖²."""
    sq = np.sum(np.asarray(err_deg, dtype=float) ** 2, axis=1)
    return float(np.sqrt(window_mean(t, sq, a, b, rule)))


def _settling(t, q, q_final, a: float) -> list:
    out = []
    q_start = q[0]
    for j in range(q.shape[1]):
        step = q_final[j] - q_start[j]
        band = max(SETTLING_BAND * abs(step), SETTLING_FLOOR_DEG)
        outside = np.flatnonzero(np.abs(q[:, j] - q_final[j]) > band)
        if not len(outside):
            out.append(0.0)
        elif outside[-1] == len(t) - 1:
            out.append(None)
        else:
            out.append(float(t[outside[-1] + 1] - a))
    return out


def _overshoot(q, q_final, qd, before_tail) -> tuple[list, list]:
    pct, deg = [], []
    q_start = q[0]
    head = q[before_tail] if before_tail.any() else q
    for j in range(q.shape[1]):
        step = q_final[j] - q_start[j]
        s = 1.0 if step >= 0 else -1.0
        past_final = float(np.max(s * (head[:, j] - q_final[j])))
        pct.append(max(0.0, past_final) / abs(step) * 100.0 if abs(step) > 1e-9 else 0.0)
        sd = 1.0 if qd[j] - q_start[j] >= 0 else -1.0
        deg.append(max(0.0, float(np.max(sd * (q[:, j] - qd[j])))))
    return pct, deg


def _stats_ms(times_ns) -> dict | None:
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if len(times_ns) < 2:
        return None
    d = np.diff(times_ns) / 1e6
    return {"mean_ms": float(d.mean()), "std_ms": float(d.std()), "min_ms": float(d.min()),
            "max_ms": float(d.max()), "p50_ms": float(np.percentile(d, 50)),
            "p99_ms": float(np.percentile(d, 99)), "count": int(len(d))}


def _floats(a) -> list:
    return [None if v is None or not np.isfinite(v) else float(v) for v in a]


def window_indices(run: Run, sel: np.ndarray, rule: str = "trapezoid") -> dict:
    """The indices over the samples ``sel`` (a boolean mask, contiguous in time)."""
    t = run.t[sel]
    q = run.q_deg[sel]
    qd = run.qd_deg[sel]
    e = qd - q
    tau = run.tau[sel]
    a, b = float(t[0]), float(t[-1])
    last_a = max(a, b - LAST_S)
    tail_a = max(a, b - STEADY_TAIL_S)
    q_final = window_mean(t, q, tail_a, b)
    limits = np.asarray(run.robot["torque_limit_nm"], dtype=float)
    finite = np.isfinite(tau)
    pct, deg = _overshoot(q, q_final, qd[-1], t < tail_a - 1e-12)
    sat = np.where(finite, np.abs(tau) >= limits * (1 - SATURATION_TOL), False)
    return {
        "t_start_s": a, "t_end_s": b, "samples": int(len(t)),
        "l2_deg": l2_deg(t, e, a, b, rule),
        "l2_last_1s_deg": l2_deg(t, e, last_a, b, rule) if rule == "trapezoid" or b - a > 0 else None,
        "steady_error_deg": _floats(window_mean(t, e, tail_a, b, rule)),
        "settling_time_s": _settling(t, q, q_final, a),
        "overshoot_pct": _floats(pct),
        "overshoot_deg": _floats(deg),
        "peak_torque_nm": _floats(np.nanmax(np.abs(np.where(finite, tau, np.nan)), axis=0))
        if finite.any() else [None] * tau.shape[1],
        "saturation_fraction": _floats(sat.mean(axis=0)),
    }


def match_estimates(run: Run):
    """Pairs (estimate index, truth index): each estimate with the truth sample of the same
    encoder reading — among the truth samples received within ±MATCH_SPAN of it (log time),
    the one whose position is closest, if within MATCH_TOL_DEG; one estimate per sample."""
    if run.est_log_ns is None or not len(run.est_log_ns):
        return np.array([], dtype=int), np.array([], dtype=int)
    j = np.searchsorted(run.log_ns, run.est_log_ns, side="right") - 1
    N = len(run.log_ns)
    best = np.full(len(j), -1)
    best_err = np.full(len(j), np.inf)
    for off in range(-MATCH_SPAN, MATCH_SPAN + 1):
        c = j + off
        ok = (c >= 0) & (c < N)
        err = np.full(len(j), np.inf)
        err[ok] = np.max(np.abs(run.est_q_deg[ok] - run.q_deg[c[ok]]), axis=1)
        better = err < best_err
        best[better], best_err[better] = c[better], err[better]
    # Estimates received before the first analysed truth sample are not matched.
    ok = (best >= 0) & (j >= 0) & (best_err <= MATCH_TOL_DEG)
    _, first = np.unique(np.where(ok, best, -1), return_index=True)
    once = np.zeros(len(best), dtype=bool)
    once[first] = True
    ok &= once
    return np.flatnonzero(ok), best[ok]


def _velocity_error(run: Run, a: float, b: float) -> dict | None:
    idx_est, idx_true = match_estimates(run)
    if not len(idx_est):
        return None
    t_true = run.t[idx_true]
    inwin = (t_true >= a - 1e-12) & (t_true <= b + 1e-12)
    idx_est, idx_true = idx_est[inwin], idx_true[inwin]
    if not len(idx_est):
        return None
    win = (run.t >= a - 1e-12) & (run.t <= b + 1e-12)
    lo, hi = run.log_ns[win][0], run.log_ns[win][-1]
    est_in = run.est_log_ns[(run.est_log_ns >= lo) & (run.est_log_ns <= hi)]
    dv = run.est_v_deg[idx_est] - run.v_deg[idx_true]
    dq = run.est_q_deg[idx_est] - run.q_deg[idx_true]
    return {"matched": int(len(idx_est)),
            "estimates": int(len(est_in)),
            "rms_deg_s": _floats(np.sqrt(np.mean(dv ** 2, axis=0))),
            "max_abs_deg_s": _floats(np.max(np.abs(dv), axis=0)), "mean_deg_s": _floats(dv.mean(axis=0)),
            "position_max_abs_deg": _floats(np.max(np.abs(dq), axis=0))}


def _law_label(settings: list) -> str:
    laws = []
    for s in settings:
        if not laws or laws[-1] != s["law"]:
            laws.append(s["law"])
    return "→".join(laws)


def analyze_run(run: Run, window=None, rule: str = "trapezoid") -> dict:
    """The JSON-ready analysis of a loaded run (module docstring lists the keys)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}")
    a, b = float(run.t[0]), float(run.t[-1])
    if window is not None:
        w0, w1 = float(window[0]), float(window[1])
        if not w1 > w0:
            raise AnalysisError(f"empty window [{w0:g}, {w1:g}] s: the end must be after the start")
        sel = (run.t >= w0 - 1e-12) & (run.t <= w1 + 1e-12)
        if sel.sum() < 2:
            raise AnalysisError(f"window [{w0:g}, {w1:g}] s holds {int(sel.sum())} samples "
                                f"(the run spans {a:g} to {b:g} s)")
    else:
        sel = np.ones(len(run.t), dtype=bool)
    if sel.sum() < 2:
        raise AnalysisError(f"{run.path}: {contract.TRUE_JOINT_STATES} holds fewer than 2 samples after t = 0")
    out = {"bag": run.path, "robot": run.robot["name"], "joints": run.joint_names,
           "controller": run.controller, "time_source": run.time_source, "rule": rule,
           "t0_stamp_ns": run.t0_stamp_ns}
    tw = run.t[sel]
    segs_in = run.segment[sel]
    seg_ids = list(dict.fromkeys(int(s) for s in segs_in))
    settings = [run.settings[k] for k in seg_ids]
    out["law"] = _law_label(settings)
    out["target_deg"] = _floats(settings[-1]["target_deg"])
    out["window_s"] = [float(tw[0]), float(tw[-1])]
    out["duration_s"] = float(tw[-1] - tw[0])
    out.update(window_indices(run, sel, rule))
    out["torque_limit_nm"] = _floats(run.robot["torque_limit_nm"])
    # Sample periods.
    sp = {f"{contract.TRUE_JOINT_STATES} ({run.time_source})": _stats_ms(
        np.round(tw * 1e9).astype(np.int64) + run.t0_stamp_ns)}
    lo_ns, hi_ns = run.log_ns[sel][0], run.log_ns[sel][-1]
    for topic, times in run.log_times.items():
        tt = times[(times >= lo_ns) & (times <= hi_ns)]
        sp[f"{topic} (log_time)"] = _stats_ms(tt)
    sp["nominal_ms"] = run.robot["sample_period_s"] * 1e3
    out["sample_period"] = sp
    out["velocity_error"] = _velocity_error(run, float(tw[0]), float(tw[-1]))
    # Segments and switches.
    segments, switches = [], []
    idx = np.flatnonzero(sel)
    for k, sid in enumerate(seg_ids):
        m = np.zeros(len(run.t), dtype=bool)
        m[idx[segs_in == sid]] = True
        s = run.settings[sid]
        entry = {"index": k, "law": s["law"], "target_deg": _floats(s["target_deg"]), "gains": s["gains"]}
        if m.sum() >= 2:
            entry.update(window_indices(run, m, rule))
        else:
            t1 = float(run.t[m][0])
            entry.update({"t_start_s": t1, "t_end_s": t1, "samples": int(m.sum())})
        segments.append(entry)
        if k:
            prev = run.settings[seg_ids[k - 1]]
            changed = [key for key in ("law", "target_deg", "gains")
                       if (prev[key] != s[key] if key != "target_deg"
                           else len(prev[key]) != len(s[key])
                           or not np.allclose(prev[key], s[key], rtol=0, atol=1e-12))]
            switches.append({"t_s": entry["t_start_s"], "from": prev["law"], "to": s["law"], "changed": changed})
    out["switches"] = switches
    out["segments"] = segments
    out["topics"] = dict(sorted(run.topics.items()))
    return out


def analyze(path, window=None, controller=None, robot=None, rule: str = "trapezoid") -> dict:
    """:func:`load_run` + :func:`analyze_run`."""
    return analyze_run(load_run(path, controller, robot), window, rule)


# --------------------------------------------------------------------------------------
# Output: text, CSV, plots
# --------------------------------------------------------------------------------------

def _fmt(values, spec="{:.4g}") -> str:
    return "[" + ", ".join("—" if v is None else spec.format(v) for v in values) + "]"


def format_report(r: dict) -> str:
    lines = [
        f"bag:               {r['bag']}",
        f"robot:             {r['robot']} ({', '.join(r['joints'])}), controller {r['controller']}",
        f"law:               {r['law']}   target {_fmt(r['target_deg'], '{:g}')} deg",
        f"window:            {r['window_s'][0]:.4f} – {r['window_s'][1]:.4f} s ({r['samples']} samples, "
        f"time from {r['time_source']})",
        f"L²[q̃]:             {r['l2_deg']:.4f} deg (run), {r['l2_last_1s_deg']:.4f} deg (last 1 s)",
        f"steady error:      {_fmt(r['steady_error_deg'])} deg (mean over the last 0.1 s)",
        f"settling time:     {_fmt(r['settling_time_s'])} s (±2 %)",
        f"overshoot:         {_fmt(r['overshoot_pct'])} % of the step, {_fmt(r['overshoot_deg'])} deg past q_d",
        f"peak torque:       {_fmt(r['peak_torque_nm'])} N·m (limits {_fmt(r['torque_limit_nm'], '{:g}')})",
        f"saturated:         {_fmt([100 * v for v in r['saturation_fraction']], '{:.1f}')} % of samples",
    ]
    sp = r["sample_period"]
    for key, st in sp.items():
        if isinstance(st, dict):
            lines.append(f"period {key}: mean {st['mean_ms']:.4f} ms, std {st['std_ms']:.4f}, "
                         f"min {st['min_ms']:.3f}, max {st['max_ms']:.3f}, p99 {st['p99_ms']:.3f}")
    ve = r["velocity_error"]
    if ve:
        lines.append(f"velocity error:    rms {_fmt(ve['rms_deg_s'])} deg/s, max {_fmt(ve['max_abs_deg_s'])} "
                     f"({ve['matched']} estimates matched)")
    else:
        lines.append(f"velocity error:    — (no {contract.JOINT_STATES} in the bag)")
    if r["switches"]:
        lines.append("switches:")
        for s in r["switches"]:
            lines.append(f"  t = {s['t_s']:.4f} s  {s['from']} → {s['to']} ({', '.join(s['changed'])})")
    if len(r["segments"]) > 1:
        lines.append("segments:")
        for s in r["segments"]:
            if "l2_deg" in s:
                lines.append(f"  {s['index']}: {s['law']:<6} {s['t_start_s']:8.4f} – {s['t_end_s']:8.4f} s  "
                             f"L² {s['l2_deg']:.4f} deg, last 1 s {s['l2_last_1s_deg']:.4f} deg, "
                             f"steady {_fmt(s['steady_error_deg'])} deg")
    return "\n".join(lines)


def write_csv(run: Run, path, window=None) -> int:
    """A tidy time series (one row per sample and joint); returns the number of rows."""
    import csv

    sel = np.ones(len(run.t), dtype=bool)
    if window is not None:
        sel = (run.t >= window[0] - 1e-12) & (run.t <= window[1] + 1e-12)
    est_v = np.full_like(run.v_deg, np.nan)
    idx_est, idx_true = match_estimates(run)
    est_v[idx_true] = run.est_v_deg[idx_est]
    rows = 0
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "segment", "law", "joint", "q_deg", "q_d_deg", "error_deg", "velocity_deg_s",
                    "velocity_est_deg_s", "torque_nm"])
        for i in np.flatnonzero(sel):
            law = run.settings[run.segment[i]]["law"]
            for j, name in enumerate(run.joint_names):
                w.writerow([f"{run.t[i]:.6f}", int(run.segment[i]), law, name, f"{run.q_deg[i, j]:.9g}",
                            f"{run.qd_deg[i, j]:.9g}", f"{run.qd_deg[i, j] - run.q_deg[i, j]:.9g}",
                            f"{run.v_deg[i, j]:.9g}",
                            "" if not np.isfinite(est_v[i, j]) else f"{est_v[i, j]:.9g}",
                            "" if not np.isfinite(run.tau[i, j]) else f"{run.tau[i, j]:.9g}"])
                rows += 1
    return rows


def write_plots(run: Run, result: dict, out_dir) -> list[str]:
    """PNGs like the paper's figures: per segment the position errors and the applied torques of
    each joint (and of the whole run, with the switches marked, when there are several
    segments); a bar chart of the performance index. Returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    n = len(run.joint_names)
    limits = run.robot["torque_limit_nm"]
    w0, w1 = result["window_s"]
    inwin = (run.t >= w0 - 1e-12) & (run.t <= w1 + 1e-12)
    seg_ids = list(dict.fromkeys(int(s) for s in run.segment[inwin]))

    def figure(m, info, title, stem, switches=()):
        t = run.t[m]
        e = run.qd_deg[m] - run.q_deg[m]
        for kind in ("errors", "torques"):
            fig, axes = plt.subplots(n, 1, sharex=True, figsize=(8, 2.2 * n + 0.6), squeeze=False)
            for j in range(n):
                ax = axes[j, 0]
                if kind == "errors":
                    ax.plot(t, e[:, j], lw=1.2)
                    ax.axhline(0.0, color="0.6", lw=0.8)
                    ax.set_ylabel(f"q̃{j + 1} [deg]")
                    ax.text(0.99, 0.92, f"{run.joint_names[j]}: steady {info['steady_error_deg'][j]:.4g} deg",
                            transform=ax.transAxes, ha="right", va="top", fontsize=8)
                else:
                    ax.plot(t, run.tau[m][:, j], lw=1.0, color="C3")
                    for sign in (1, -1):
                        ax.axhline(sign * limits[j], color="0.5", lw=0.8, ls="--")
                    ax.set_ylabel(f"τ{j + 1} [N·m]")
                    ax.text(0.99, 0.92, f"{run.joint_names[j]}: peak {info['peak_torque_nm'][j]:.3g} N·m, "
                            f"saturated {100 * info['saturation_fraction'][j]:.1f} %",
                            transform=ax.transAxes, ha="right", va="top", fontsize=8)
                for sw in switches:
                    ax.axvline(sw["t_s"], color="C2", lw=0.9, ls=":")
                ax.grid(alpha=0.3)
            for sw in switches:
                axes[0, 0].annotate(f"{sw['from']}→{sw['to']}", (sw["t_s"], 1.0), xycoords=("data", "axes fraction"),
                                    ha="left", va="bottom", fontsize=7, color="C2")
            axes[-1, 0].set_xlabel("t [s]")
            fig.suptitle(("Position errors" if kind == "errors" else "Applied torques") + "\n" + title, fontsize=9)
            fig.tight_layout()
            path = out_dir / f"{stem}_{kind}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            files.append(str(path))

    if len(seg_ids) > 1:
        figure(inwin, result, f"{Path(run.path).name} — whole run: {result['law']}", "run", result["switches"])
    for seg in result["segments"]:
        if seg.get("samples", 0) < 2:
            continue
        k = seg["index"]
        m = (run.segment == seg_ids[k]) & inwin
        figure(m, seg, f"{Path(run.path).name} — segment {k}: {seg['law']}, q_d = "
               f"{_fmt(seg['target_deg'], '{:g}')} deg", f"segment{k}_{seg['law']}")
    # Performance index bars: the run and each segment, L² over all of it and over its last second.
    segs = [s for s in result["segments"] if "l2_deg" in s]
    labels = ["run"] + ([f"{s['index']}: {s['law']}" for s in segs] if len(segs) > 1 else [])
    panels = [("l2_deg", "L²[q̃] over the run/segment"), ("l2_last_1s_deg", "L²[q̃] over its last 1 s")]
    fig, axes = plt.subplots(1, 2, figsize=(max(6.5, 1.6 * len(labels) + 4), 3.6))
    x = np.arange(len(labels))
    for ax, (key, title) in zip(axes, panels):
        vals = [result[key]] + ([s[key] for s in segs] if len(segs) > 1 else [])
        bars = ax.bar(x, vals, 0.6, color=["C0"] + ["C1"] * (len(vals) - 1))
        for bar in bars:
            ax.annotate(f"{bar.get_height():.4g}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, labels)
        ax.set_ylabel("[deg]")
        ax.set_title(title, fontsize=9)
        ax.margins(y=0.15)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"Performance index — {Path(run.path).name} ({result['law']})", fontsize=9)
    fig.tight_layout()
    path = out_dir / "performance_index.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(str(path))
    return files


# --------------------------------------------------------------------------------------
# Compare
# --------------------------------------------------------------------------------------

def compare(paths, baseline=None, rule: str = "trapezoid", controller=None) -> dict:
    """A Table-VI-style comparison: one row per bag, improvement in % over the baseline."""
    paths = list(paths)
    if baseline is not None and str(baseline) not in [str(p) for p in paths]:
        paths = [baseline] + paths
    base_key = str(baseline) if baseline is not None else str(paths[0])
    results = {str(p): analyze(p, controller=controller, rule=rule) for p in paths}
    base = results[base_key]

    def impr(x, b):
        return None if not b else 100.0 * (b - x) / b

    rows = []
    for p in paths:
        r = results[str(p)]
        rows.append({"bag": str(p), "law": r["law"], "target_deg": r["target_deg"], "l2_deg": r["l2_deg"],
                     "l2_last_1s_deg": r["l2_last_1s_deg"], "improvement_pct": impr(r["l2_deg"], base["l2_deg"]),
                     "improvement_last_1s_pct": impr(r["l2_last_1s_deg"], base["l2_last_1s_deg"]),
                     "steady_error_deg": r["steady_error_deg"], "duration_s": r["duration_s"],
                     "baseline": str(p) == base_key})
    return {"baseline": base_key, "rule": rule, "rows": rows}


def format_compare(table: dict) -> str:
    rows = table["rows"]
    head = ["bag", "law", "target [deg]", "L² run [deg]", "L² last 1 s [deg]", "Δ run [%]", "Δ last 1 s [%]"]
    body = []
    for r in rows:
        def pct(v, base):
            return "baseline" if base else ("—" if v is None else f"{v:+.1f}")
        body.append([Path(r["bag"]).name, r["law"], _fmt(r["target_deg"], "{:g}"), f"{r['l2_deg']:.4f}",
                     f"{r['l2_last_1s_deg']:.4f}", pct(r["improvement_pct"], r["baseline"]),
                     pct(r["improvement_last_1s_pct"], r["baseline"])])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    fmt = "  ".join("{:<%d}" % w for w in widths)
    lines = [fmt.format(*head), fmt.format(*["-" * w for w in widths])]
    lines += [fmt.format(*row) for row in body]
    lines.append("Δ: improvement over the baseline, 100·(L²_baseline − L²)/L²_baseline")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------

def _json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _error(exc) -> int:
    print(f"rig: error: {exc}", file=sys.stderr)
    return 2


def cmd_analyze(args) -> int:
    from rig.base.errors import ConfigError

    try:
        run = load_run(args.bag, args.controller, args.robot)
        result = analyze_run(run, args.window, args.rule)
        files = []
        if args.csv:
            write_csv(run, args.csv, args.window)
            files.append(str(args.csv))
        if args.plots:
            files += write_plots(run, result, args.plots)
    except (BagError, ConfigError, OSError) as exc:
        return _error(exc)
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        print(format_report(result))
        for f in files:
            print(f"wrote {f}")
    return 0


def cmd_compare(args) -> int:
    from rig.base.errors import ConfigError

    try:
        table = compare(args.bags, args.baseline, args.rule, args.controller)
    except (BagError, ConfigError, OSError) as exc:
        return _error(exc)
    print(json.dumps(table, default=_json_default) if args.json else format_compare(table))
    return 0


def _common(p) -> None:
    p.add_argument("--controller", metavar="NODE", help="the controller to analyse (default: the only one, "
                   f"or /{contract.CONTROLLER_NODE})")
    p.add_argument("--rule", choices=RULES, default="trapezoid",
                   help="integration of L²: trapezoid (default) or riemann (sample mean, as rig.analysis.metrics)")


def register(subparsers) -> None:
    p = subparsers.add_parser("analyze", help="the paper's indices and plots of a run, from its bag",
                              description="L²[q̃], steady error, settling, overshoot, torques, saturation, "
                                          "sample periods, velocity error and controller switches of a run, "
                                          "from its bag alone.")
    p.add_argument("bag", help="bag directory (rosbag2, MCAP storage) or .mcap file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--csv", metavar="FILE", help="write a tidy time series (one row per sample and joint)")
    p.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"), help="analyse only T0 ≤ t ≤ T1 [s]")
    p.add_argument("--robot", help="robot file name (default: from the joint names)")
    _common(p)
    p.set_defaults(func=cmd_analyze)

    c = subparsers.add_parser("compare", help="a Table-VI-style comparison of runs",
                              description="One row per bag: law, target, L² of the run and of its last second, "
                                          "improvement in % over the baseline (default: the first bag).")
    c.add_argument("bags", nargs="+", metavar="BAG")
    c.add_argument("--baseline", metavar="BAG", help="the bag the others are compared with (default: the first)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    _common(c)
    c.set_defaults(func=cmd_compare)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m rig.analysis.analysis")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
