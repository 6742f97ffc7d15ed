"""The graph runner: the three nodes (and a recorder) as processes, one run followed to its end.

What ``rig run`` (realtime and lockstep), the lockstep graph engine
(:mod:`rig.engines.lockstep`) and ``rig bench`` share:

1. the run's second parameter file (:func:`run_overrides`: law, target, mode, sample
   budget, and the caller's per-node extras), which wins over the experiment file;
2. :func:`started_graph`: start the recorder (if any) and robot_sim_node,
   encoder_node and controller_node — the executables ``ros2 run dd_rig <node>``
   starts, or the composed process — and stop them all at the end, pass or fail;
3. :func:`run_graph`: follow the run with the :class:`rig.engines.monitor.GraphMonitor`:
   wait for the graph, enable the plant's drives (it starts braked, ``enabled:=false``,
   and publishes only its counts, ``publish_braked:=false``; the recorder leaves out what
   came before the truth's sample 0: the bag is samples 0…N and nothing else),
   spin until the truth stamped N·T, and summarise it.
"""

from __future__ import annotations

import json
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig.bags import recorder_process as rec
from rig.base import contract, realtime
from rig.base.processes import Child, executable, ros_env, start, stop
from rig.engines import live
from rig.engines.monitor import GraphMonitor
from rig.runtime.param_relay import Relay

NODES = (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE)
#: Time the run has, beyond 4× its simulated length, to reach its last sample [s].
RUN_TIMEOUT_MARGIN_S = 30.0
#: Topics that flow while the plant of a realtime run is braked (its counts and what they cause).
PRIMED_TOPICS = (contract.ENCODER_COUNTS, contract.JOINT_STATES, contract.DEFAULT_COMMAND_TOPIC)
#: Topics that carry one message per sample (what the recorder is drained of).
SAMPLE_TOPICS = (
    contract.TRUE_JOINT_STATES,
    contract.ENCODER_COUNTS,
    contract.JOINT_STATES,
    contract.DEFAULT_COMMAND_TOPIC,
    contract.controller_topic(contract.CONTROLLER_TORQUE_RAW),
)


@dataclass(frozen=True)
class GraphPlan:
    """One run of the node graph, resolved: nothing left to look up.

    Attributes
    ----------
    cfg_path : Path
        The experiment's parameter file (every node's first ``--params-file``).
    robot : dict
        The robot file (:func:`rig.base.robots.load_robot`).
    controller : dict
        ``law``, ``target_deg`` [deg] (shape (n,)) and the gains.
    n_samples : int
        Samples N the plant steps (its ``max_samples``); the run ends at the truth stamped N·T.
    mode : str
        ``"realtime"`` (400 Hz wall timers) or ``"lockstep"`` (simulated time).
    domain_id : int
        ROS_DOMAIN_ID of every process.
    log_dir : Path
        Where the nodes' logs and the overrides file go.
    bag_dir : Path or None
        Record the run into this folder (a recorder process), or not.
    composed : bool
        The three nodes in one process (``python -m rig.engines.composed``).
    rate_factor : float
        Lockstep pacing: at most this many simulated s per wall s (0: unpaced).
    extra : dict
        More parameters per node name, merged into the run's overrides file.
    switches : str
        The run's checked switch schedule (``switches`` of the controller and the plant,
        :mod:`rig.base.switches`); "" for none.
    live_port : int or None
        Serve the run to Foxglove on this localhost port (a live server process,
        :mod:`rig.engines.live`), or not.
    rt_priority : int or None
        Realtime: SCHED_FIFO priority of the three nodes (0: no real-time request), the
        recorder's 10 below (:func:`rig.base.realtime.recorder_priority`); None: their defaults.
    """

    cfg_path: Path
    robot: dict
    controller: dict
    n_samples: int
    mode: str
    domain_id: int
    log_dir: Path
    bag_dir: Path | None = None
    composed: bool = False
    rate_factor: float = 0.0
    extra: dict = field(default_factory=dict)
    switches: str = ""
    live_port: int | None = None
    rt_priority: int | None = None

    @property
    def lockstep(self) -> bool:
        return self.mode == "lockstep"

    @property
    def observers(self) -> int:
        """Readers of every rig topic besides the graph's own: the recorder, if any. The monitor
        reads only the truth (and, in realtime, the commands until the first one) and is no
        observer: its truth reader exists before it asks the plant to enable its drives, so
        the plant has matched it before the first sample (discovery announces a participant's
        readers in order)."""
        return int(self.bag_dir is not None)


def run_overrides(controller: dict, mode: str, n_samples: int, rate_factor: float, observers: int = 1) -> dict:
    """The second parameter file of a run: its law and target, mode, and sample budget.

    ``observers``: readers of every rig topic besides the graph's own (the monitor, the
    recorder) that lockstep outputs wait for.
    """
    # No use_sim_time: no rig node runs a sim-time timer, and each /clock reader is one more
    # delivery per lockstep sample (the plant still publishes /clock, for the bag and other nodes).
    sim = {"mode": mode, "observers": observers}
    return {
        contract.PLANT_NODE: {
            "ros__parameters": {
                "enabled": False,
                "publish_braked": False,
                "mode": mode,
                "max_samples": n_samples,
                "rate_factor": float(rate_factor),
                "observers": observers,
            }
        },
        contract.ESTIMATOR_NODE: {"ros__parameters": dict(sim)},
        contract.CONTROLLER_NODE: {
            "ros__parameters": {
                **sim,
                "law": controller["law"],
                "target_deg": [float(v) for v in controller["target_deg"]],
                **({"laws": controller["laws"]} if controller.get("laws") else {}),  # user laws to load
            }
        },
    }


def write_overrides(plan: GraphPlan) -> Path:
    """Write :func:`run_overrides` plus ``plan.extra`` into ``plan.log_dir``; returns the file.

    Node-specific entries of a parameter file beat ``-p`` overrides, so the run's own
    settings go into a second file, which wins over the first.
    """
    sections = run_overrides(plan.controller, plan.mode, plan.n_samples, plan.rate_factor, plan.observers)
    for node, params in rt_overrides(plan.rt_priority).items():
        sections[node]["ros__parameters"].update(params)
    for node, params in plan.extra.items():
        sections.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(params)
    if plan.switches:
        for node in (contract.PLANT_NODE, contract.CONTROLLER_NODE):
            sections[node]["ros__parameters"]["switches"] = plan.switches
    path = plan.log_dir / "overrides.yaml"
    path.write_text(json.dumps(sections))
    return path


def rt_overrides(rt_priority: int | None) -> dict:
    """node → ``{"rt_priority": …}`` for the three nodes (nothing when ``rt_priority`` is None)."""
    return {} if rt_priority is None else {node: {"rt_priority": int(rt_priority)} for node in NODES}


@dataclass
class Started:
    """The processes of a started graph: the nodes (or the composed one) and the recorder."""

    nodes: list
    recorder: Child | None
    live: Child | None = None

    @property
    def watched(self) -> list:
        return self.nodes + ([self.recorder] if self.recorder is not None else [])


@contextmanager
def started_graph(plan: GraphPlan):
    """Start the recorder (if ``plan.bag_dir``) and the nodes; stop them all on exit.

    On exit the nodes are stopped first (SIGINT, then escalate); in realtime the recorder
    then writes what DDS already delivered before it is stopped itself.
    """
    plan.log_dir.mkdir(parents=True, exist_ok=True)
    env = ros_env(plan.domain_id)
    overrides = write_overrides(plan)
    graph = Started([], None)
    try:
        if plan.bag_dir is not None:
            log_path = plan.log_dir / "recorder.log"
            with open(log_path, "wb") as log:
                rt = None if plan.rt_priority is None else realtime.recorder_priority(plan.rt_priority)
                proc = rec.start_recorder_process(
                    plan.bag_dir,
                    env=env,
                    use_sim_time=plan.lockstep,
                    robot=plan.robot["path"],
                    start_topic=None if plan.lockstep else contract.TRUE_JOINT_STATES,
                    rt_priority=rt,
                    stdout=log,
                    stderr=log,
                )
            graph.recorder = Child("recorder", proc, log_path)
        graph.live = start_live(plan, env)
        ros_args = ["--ros-args", "--params-file", str(plan.cfg_path), "--params-file", str(overrides)]
        if plan.composed:
            graph.nodes.append(
                start("composed", [sys.executable, "-m", "rig.engines.composed", *ros_args], env, plan.log_dir)
            )
        else:
            for node in NODES:
                graph.nodes.append(start(node, [executable(node), *ros_args], env, plan.log_dir))
        yield graph
    finally:
        stop(graph.nodes)
        if graph.live is not None:
            live.stop_live_process(graph.live.popen)
        if graph.recorder is not None:
            if not plan.lockstep:
                drain_recorder(graph.recorder.popen)
            rec.stop_recorder_process(graph.recorder.popen)


def start_live(plan: GraphPlan, env: dict) -> Child | None:
    """The run's live server process (``plan.live_port``), ready to accept clients; None without one."""
    if plan.live_port is None:
        return None
    log_path = plan.log_dir / "live.log"
    settings = live.LiveSettings(port=plan.live_port, robot=plan.robot["path"], use_sim_time=plan.lockstep)
    with open(log_path, "wb") as log:
        proc = live.start_live_process(settings, env=env, stdout=log, stderr=log)
    return Child("live", proc, log_path)


class TruthFollower:
    """Follows the truth topic of a run: samples seen, peak |τ| [N·m] (shape (n,)), the last q [rad]."""

    def __init__(self, robot: dict, n_samples: int):
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        self._decode = lambda data: deserialize_message(data, JointState)
        self.period_ns = round(robot["sample_period_s"] * 1e9)
        self.n_samples = n_samples
        self.count, self.peak_nm, self.last_q_rad = 0, np.zeros(robot["n"]), None
        self.arrival_ns = {}  # sample 1 and sample N → arrival [ns]: the loop's own wall time

    def __call__(self, arrival_ns: int, data: bytes) -> None:
        msg = self._decode(data)
        k = round(contract.stamp_to_ns(msg.header.stamp) / self.period_ns)
        if k < 1 or self.last_q_rad is not None:
            return
        self.count += 1  # samples seen (some may be missed under load; the final one is not)
        self.peak_nm = np.maximum(self.peak_nm, np.abs(np.asarray(msg.effort)))
        if k == 1 or k >= self.n_samples:
            self.arrival_ns[min(k, self.n_samples)] = arrival_ns
        if k >= self.n_samples:
            self.last_q_rad = np.asarray(msg.position)

    def loop(self) -> dict:
        """Wall time from the truth of sample 1 to that of sample N at the monitor [s], and the
        simulated time it covers over it (the real-time factor without start-up and shutdown)."""
        first, last = self.arrival_ns.get(1), self.arrival_ns.get(self.n_samples)
        if first is None or last is None or last <= first:
            return {"wall_s": None, "rtf": None}
        wall_s = (last - first) / 1e9
        return {"wall_s": wall_s, "rtf": (self.n_samples - 1) * self.period_ns / 1e9 / wall_s}


def run_graph(plan: GraphPlan) -> dict:
    """Start the graph, follow the run to its last sample, stop everything; the run's summary.

    Returns ``{"error": reason}`` when a process ends, the graph does not connect, the
    plant refuses to enable or the last sample does not come in time; else law,
    target_deg, final_error_deg (q_d − q(N·T) [deg]), peak_torque_nm, samples,
    samples_seen, mode, robot, joints.
    """
    try:
        with started_graph(plan) as graph:
            return _follow(plan, graph)
    except RuntimeError as exc:
        return {"error": str(exc)}


def _follow(plan: GraphPlan, graph: Started) -> dict:
    truth = TruthFollower(plan.robot, plan.n_samples)
    with (
        GraphMonitor(graph.watched, plan.mode, plan.domain_id, {contract.TRUE_JOINT_STATES: truth}) as monitor,
        Relay(plan.domain_id, NODES),
    ):
        problem = monitor.wait_connected()
        if problem:
            return {"error": problem}
        if graph.recorder is not None:
            # The truth starts with sample 0 (the plant's publish_braked is off), which waits for
            # every observer's reader, the recorder's among them; in realtime the braked counts,
            # estimates and commands already flow: one received on each proves both directions.
            rec.wait_recorder_ready(graph.recorder.popen, received=False, spin=monitor.spin_once)
            if not plan.lockstep:
                rec.wait_recorder_ready(graph.recorder.popen, PRIMED_TOPICS, spin=monitor.spin_once)
        problem = monitor.enable_drives()
        if problem:
            return {"error": problem}
        budget_s = RUN_TIMEOUT_MARGIN_S + 4.0 * plan.n_samples * plan.robot["sample_period_s"]
        problem = monitor.spin_until(lambda: truth.last_q_rad is not None, budget_s, f"sample {plan.n_samples}")
        if problem:
            return {"error": f"{problem} ({truth.count} of {plan.n_samples} samples)"}
        extra_writers = monitor.watch_writers(period_s=0.0)  # nodes besides the controller that commanded
        if graph.recorder is not None and plan.lockstep:
            # While the writers and the monitor's readers still live: the graph still
            # finishes sample N (its outputs wait for every observer), and DDS repairs
            # what the recorder's queues dropped only while the writers exist.
            drain_recorder(graph.recorder.popen, plan.n_samples + 1)
        deliveries = monitor.deliveries()
    target_deg = np.asarray(plan.controller["target_deg"], dtype=float)
    return {
        "law": plan.controller["law"],
        "target_deg": [float(v) for v in target_deg],
        "final_error_deg": [float(v) for v in np.degrees(np.radians(target_deg) - truth.last_q_rad)],
        "peak_torque_nm": [float(v) for v in truth.peak_nm],
        "samples": plan.n_samples,
        "samples_seen": truth.count,
        "deliveries_per_sample": deliveries,
        "loop": truth.loop(),
        "extra_writers": extra_writers,
        "mode": plan.mode,
        "robot": plan.robot["name"],
        "joints": plan.robot["joint_names"],
    }


def drain_recorder(proc, expected=None, timeout_s: float = 30.0) -> None:
    """Let the recorder write what DDS already delivered before it is stopped.

    In lockstep a run outpaces the recorder, which still holds samples in its queues
    (or waits for DDS to resend what its shared-memory queue dropped) when the last one
    is simulated: wait until it has received ``expected`` messages on every sample topic
    and /clock. In realtime (``expected`` None) wait until its counts stop moving for
    0.3 s. Either way at most ``timeout_s``.
    """
    topics = SAMPLE_TOPICS + ((contract.CLOCK,) if expected is not None else ())
    deadline = time.monotonic() + timeout_s
    last, still_since = None, time.monotonic()
    received = {}
    while time.monotonic() < deadline and proc.poll() is None:
        received = rec.recorder_status(proc, topics)["received"]
        if expected is not None and all(received[t] >= expected for t in topics):
            return
        if received != last:
            last, still_since = received, time.monotonic()
        elif expected is None and time.monotonic() - still_since > 0.3:
            return
        time.sleep(0.02)
    if expected is not None:
        short = {t: n for t, n in received.items() if n < expected}
        print(f"rig run: warning: the recorder has fewer than {expected} messages on {short}", file=sys.stderr)
