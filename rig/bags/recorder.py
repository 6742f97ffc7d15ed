"""The recorder node: every rig topic into a rosbag2/MCAP bag (``rig record``, ``python -m rig.bags.recorder``).

It subscribes with **raw** subscriptions (the CDR bytes as they arrived, never
re-serialised) to the topics of :func:`rig.bags.recording.default_topics` and the
private topics of every controller (found by graph discovery, re-checked every
``discovery_period_s`` of wall time). The default controller's topics are subscribed at
once so that nothing of the start of a run is missed. Like rosbag2, it adapts each
subscription's reliability and durability to what the publishers offer (so the latched
controller status, transient-local, is received even when it was published before the
recorder started) and records the offered QoS profiles in the bag: those of the
publishers present at a topic's first message, written once into both the MCAP
channel's metadata and ``metadata.yaml`` (a reader such as rosbags' AnyReader skips a
topic whose two records differ).

The log time of a message is the node's ROS clock at receipt: wall time, or simulated
time when the node runs with ``use_sim_time``. The publish time is the receipt time too:
raw subscriptions whose callback takes the message info fail on this rclpy
(``SystemError: null argument to internal routine``). Chunks are closed every 0.25 s of
data and flushed to the OS at least every ``flush_period_s`` of wall time. SIGINT or
SIGTERM finishes the MCAP file and writes ``metadata.yaml`` (with the received counts);
after a SIGKILL, ``rig recover`` rebuilds the bag. The bag's ``.mcap`` file appears only
once the first subscriptions exist: :func:`rig.bags.recorder_process.start_recorder_process`
waits for it.

As its own process: ``python -m rig.bags.recorder SETTINGS`` where SETTINGS is the JSON
of a :class:`rig.bags.recording.RecorderSettings`.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig.bags.qos import qos_from_profile
from rig.bags.recording import (BEFORE_START_KEY, RECEIVED_KEY, RecorderSettings, default_topics, is_controller_topic,
                                 is_latched_topic, is_sample_topic)
from rig.bags.tf import ArmFrames
from rig.bags.writer import BagWriter, check_new_bag_dir
from rig.base import contract
from rig.base.errors import BagError
from rig.base.robots import load_robot
from rig.runtime.messages import message_class
from rig.runtime.ros_main import run_nodes

__all__ = ["NODE_NAME", "Recorder", "adapted_qos", "main", "record"]

NODE_NAME = "rig_recorder"
#: Depth of the recorder's subscription queues. A reliable reader that keeps the last N drops,
#: already acknowledged, what it has not handed to its callback once it lags N samples behind:
#: DDS never resends those. In lockstep the graph does not wait for the recorder, which lagged
#: more than 1,000 samples behind a 1,700-sample run on a loaded machine (a bag missing up to
#: 500 messages a topic). At twice the lockstep writers' history it is never what runs out first.
RECORD_DEPTH = 2 * contract.LOCKSTEP_QOS_DEPTH
_KNOWN_RELIABILITY = (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
_KNOWN_DURABILITY = (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL)


def adapted_qos(offered: list) -> tuple | None:
    """``(reliability, durability)`` to subscribe with to publishers offering ``offered`` (rclpy profiles).

    Best effort if any publisher is; transient-local only if all are. None while a
    publisher's QoS still reads as unknown: discovery is filling it in, and
    re-subscribing on that would drop the messages in flight (seen: a lockstep bag
    missing 500 estimates).
    """
    if not all(p.reliability in _KNOWN_RELIABILITY and p.durability in _KNOWN_DURABILITY for p in offered):
        return None
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return (ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
            DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """The recorder node of ``settings`` (rclpy must be initialised); destroying it finishes the bag."""

    def __init__(self, settings: RecorderSettings):
        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if settings.use_sim_time else []
        super().__init__(NODE_NAME, parameter_overrides=overrides)
        self.settings = settings
        self.only = set(settings.topics) if settings.topics else None
        self.subs = {}          # topic → (subscription, (reliability, durability))
        self.types = {}         # topic → type name
        self.received = {}      # topic → messages the callbacks received
        self.started = settings.start_topic is None
        self.before_start = {}  # topic → messages left out before the start topic's first
        self.initial = default_topics(diagnostics=not settings.use_sim_time)
        for name, type_name in self.initial.items():
            if self.only is None or name in self.only:
                durability = DurabilityPolicy.TRANSIENT_LOCAL if is_latched_topic(name) else DurabilityPolicy.VOLATILE
                self._subscribe(name, type_name, ReliabilityPolicy.RELIABLE, durability)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(settings.discovery_period_s, self._discover, clock=steady)
        self.create_timer(settings.flush_period_s, self._flush, clock=steady)
        self._status = None
        if settings.status_file:
            self.create_timer(settings.status_period_s, self._write_status, clock=steady)
        # The bag file appears only once the subscriptions exist (a launcher waits for it).
        self.writer = BagWriter(settings.output)
        self.frames = ArmFrames(load_robot(settings.robot)) if settings.robot else None
        self._discover()

    def _subscribe(self, name: str, type_name: str, reliability, durability) -> None:
        try:
            cls = message_class(type_name)
        except LookupError:
            self.get_logger().warning(f"cannot record {name}: type {type_name} is not importable")
            return
        old = self.subs.pop(name, None)
        if old is not None:
            self.destroy_subscription(old[0])
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                         reliability=reliability, durability=durability)
        sub = self.create_subscription(cls, name, lambda data, n=name: self._on_message(n, data), qos, raw=True)
        self.subs[name] = (sub, (reliability, durability))
        self.types[name] = type_name

    def _wanted(self, name: str, type_name: str) -> bool:
        if self.only is not None:
            return name in self.only
        return self.settings.all_topics or name in self.initial or is_controller_topic(name, type_name)

    def _discover(self) -> None:
        """Subscribe to new wanted topics, re-subscribe where the offered QoS changed."""
        for name, types in self.get_topic_names_and_types():
            if len(types) != 1 or not self._wanted(name, types[0]):
                continue
            offered = [p.qos_profile for p in self.get_publishers_info_by_topic(name)]
            policies = adapted_qos(offered) if offered else None
            if policies is None:
                continue
            current = self.subs.get(name)
            if current is None or current[1] != policies or self.types.get(name) != types[0]:
                self._subscribe(name, types[0], *policies)

    def _on_message(self, name: str, data: bytes) -> None:
        if self._before_start(name):
            return
        self.received[name] = self.received.get(name, 0) + 1  # counted on receipt, before the writer
        t_ns = self.get_clock().now().nanoseconds
        if name not in self.writer.topics:
            offered = [qos_from_profile(p.qos_profile) for p in self.get_publishers_info_by_topic(name)]
            self.writer.add_topic(name, self.types[name], offered)
        self.writer.write(name, t_ns, data, t_ns)
        if self.frames is not None and name == contract.TRUE_JOINT_STATES:
            self._write_frames(data, t_ns)

    def _write_frames(self, truth: bytes, t_ns: int) -> None:
        """The arm in 3D: ``/tf`` of this truth message, and before the first one the URDF."""
        if ArmFrames.TOPICS.keys() - self.writer.topics.keys():
            self.frames.write_description(self.writer, t_ns)
        self.frames.write_tf(self.writer, contract.TRUE_JOINT_STATES, truth, t_ns)

    def _before_start(self, name: str) -> bool:
        """Whether a message on ``name`` comes before the run (``settings.start_topic``) and is left out."""
        start = self.settings.start_topic
        if start is None or self.started:
            return False
        if name == start:
            self.started = True
            return False
        if is_sample_topic(name):
            self.before_start[name] = self.before_start.get(name, 0) + 1
            return True
        return False

    def _flush(self) -> None:
        self.writer.flush()

    def _write_status(self) -> None:
        """Publishers matched and messages received per topic, into the status file when they change."""
        status = {
            "matched": {name: sub.get_publisher_count() for name, (sub, _) in sorted(self.subs.items())},
            # what was written, plus what came before the start (it proves the topic flows)
            "received": dict(sorted({**self.before_start, **{name: info.count + self.before_start.get(name, 0)
                                                            for name, info in self.writer.topics.items()}}.items())),
        }
        if status != self._status:
            self._status = status
            path = Path(self.settings.status_file)
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(json.dumps({"pid": os.getpid(), **status}))
            tmp.replace(path)

    def finish(self) -> dict:
        """Close the bag; its metadata gets what the callbacks received per topic. Returns the metadata."""
        # Beside what the writer wrote (the topics' message_count): equal unless the
        # recorder lost something it had.
        self.writer.custom_data[RECEIVED_KEY] = json.dumps(dict(sorted(self.received.items())), separators=(",", ":"))
        if self.before_start:
            self.writer.custom_data[BEFORE_START_KEY] = json.dumps(dict(sorted(self.before_start.items())),
                                                                  separators=(",", ":"))
        return self.writer.close()

    def destroy_node(self) -> None:
        try:
            info = self.finish()
            if not self.settings.quiet:
                print(f"{self.settings.output}: {info['message_count']} messages, "
                      f"{info['duration']['nanoseconds'] / 1e9:.3f} s, "
                      f"{len(info['topics_with_message_count'])} topics", file=sys.stderr, flush=True)
        finally:
            super().destroy_node()


def record(settings: RecorderSettings) -> int:
    """Run the recorder in this process until SIGINT/SIGTERM; returns the exit code."""
    try:
        check_new_bag_dir(Path(settings.output))
    except BagError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2

    def nodes():
        node = Recorder(settings)
        if not settings.quiet:
            print(f"recording to {settings.output}", file=sys.stderr, flush=True)
        return [node]

    def log(level, line):  # on stderr, not /rosout: the recorder records /rosout
        print(f"[{level}] [{NODE_NAME}]: {line}", file=sys.stderr, flush=True)

    args = [NODE_NAME, "--ros-args", *settings.ros_args] if settings.ros_args else None
    return run_nodes(nodes, args, settings.realtime_request(), log)


def main(argv=None) -> int:
    """``python -m rig.bags.recorder SETTINGS_JSON``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m rig.bags.recorder SETTINGS_JSON (see rig.bags.recording.RecorderSettings)",
              file=sys.stderr)
        return 2
    return record(RecorderSettings.from_json(args[0]))


if __name__ == "__main__":
    sys.exit(main())
