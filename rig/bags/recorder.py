"""The recorder: every rig topic into a rosbag2/MCAP bag (``rig record``, ``python -m rig.bags.recorder``).

It subscribes with **raw** subscriptions (the CDR bytes as they arrived, never
re-serialised) to the fixed topics of :mod:`rig.base.contract` (``/encoder/counts``,
``/joint_states``, ``/sim/joint_states``, ``/clock``), ``/parameter_events``,
``/rosout`` and the private topics of every controller (``…/torque_command``,
``…/torque_raw``, ``…/reference``, ``…/status`` of any node, found by graph discovery,
re-checked every ``discovery_period_s`` of wall time). The default controller's topics
are subscribed at once so that nothing of the start of a run is missed. Like rosbag2, it
adapts each subscription's reliability and durability to what the publishers offer (so
the latched controller status, transient-local, is received even when it was published
before the recorder started) and records the offered QoS profiles in the bag.

The log time of a message is the node's ROS clock at receipt: wall time, or simulated
time when the node runs with ``use_sim_time`` (``--use-sim-time``). The publish time is
the receipt time too: raw subscriptions whose callback takes the message info fail on this
rclpy (``SystemError: null argument to internal routine``). Chunks are closed every 0.25 s
of data and flushed to the OS at least every ``flush_period_s`` of wall time. SIGINT or SIGTERM finishes the MCAP file
and writes ``metadata.yaml``; after a SIGKILL, ``rig recover`` rebuilds the bag.

How a launcher runs it as its own process::

    proc = start_recorder_process(bag_dir, env=env)   # returns once it has subscribed
    ...                                                # start the nodes
    wait_recorder_ready(proc)                          # before enabling the plant's drives
    ...                                                # run the experiment
    stop_recorder_process(proc)                        # SIGINT, wait; the bag is complete
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from rig.base import contract

NODE_NAME = "rig_recorder"
#: metadata.yaml custom_data key: JSON {topic: messages the recorder's callbacks received}.
RECEIVED_KEY = "dd_rig.recorder_received"


def received_counts(bag) -> dict | None:
    """{topic: messages received} that the recorder stored in a bag's metadata (rig.bags.bag.Bag),
    or None for a bag written without it."""
    text = ((bag.metadata or {}).get("custom_data") or {}).get(RECEIVED_KEY)
    return json.loads(text) if text else None
#: Depth of the recorder's subscription queues (it must not drop a burst).
RECORD_DEPTH = 1000
EXTRA_TYPES = {
    contract.PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent",
    contract.ROSOUT: "rcl_interfaces/msg/Log",
}
CONTROLLER_SUFFIXES = {k.removeprefix("~/"): v for k, v in contract.CONTROLLER_TYPES.items()}


def default_topics() -> dict[str, str]:
    """Topics subscribed from the start (name → type): the contract's, parameter events, rosout,
    and the private topics of the default controller node."""
    topics = dict(contract.TYPES)
    topics.update(EXTRA_TYPES)
    for suffix, type_name in contract.CONTROLLER_TYPES.items():
        topics[contract.controller_topic(suffix)] = type_name
    return topics


def is_controller_topic(name: str, type_name: str) -> bool:
    """``/<ns>/<node>/torque_command`` etc. with the contract's type."""
    last = name.rsplit("/", 1)[-1]
    return name.count("/") >= 2 and CONTROLLER_SUFFIXES.get(last) == type_name


def default_output(law: str = "record", root: str | Path = "bags") -> Path:
    """``bags/<UTC stamp>_<law>`` (e.g. ``bags/20250101T120000Z_he1``)."""
    return Path(root) / f"{datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')}_{law}"


# --------------------------------------------------------------------------------------
# The node
# --------------------------------------------------------------------------------------

def _qos_to_dict(q) -> dict:
    from rig.bags.bag import qos_dict

    def dur(d):
        ns = d.nanoseconds if hasattr(d, "nanoseconds") else int(d)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def name(policy):
        return policy.name.lower() if hasattr(policy, "name") else str(policy)

    return qos_dict(history=name(q.history), depth=q.depth, reliability=name(q.reliability),
                    durability=name(q.durability), deadline=dur(q.deadline), lifespan=dur(q.lifespan),
                    liveliness=name(q.liveliness), liveliness_lease_duration=dur(q.liveliness_lease_duration),
                    avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)


def make_recorder_node(output, topics=None, all_topics=False, use_sim_time=False,
                       discovery_period_s=0.5, flush_period_s=0.1, status_file=None,
                       status_period_s=0.05):
    """Create the recorder node (rclpy must be initialised). ``topics``: record only these."""
    import importlib

    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from rig.bags.bag import BagWriter

    class Recorder(Node):
        def __init__(self):
            overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if use_sim_time else []
            super().__init__(NODE_NAME, parameter_overrides=overrides)
            self.only = set(topics) if topics else None
            self.subs = {}          # topic → (subscription, (reliability, durability))
            self.types = {}         # topic → type name
            self.added = set()      # topics declared in the bag
            self.received = {}
            wanted = default_topics() if self.only is None else {
                t: default_topics()[t] for t in self.only if t in default_topics()}
            for name, type_name in wanted.items():
                durable = name.endswith("/" + contract.CONTROLLER_STATUS.removeprefix("~/")) or name == contract.ROSOUT
                self._subscribe(name, type_name, ReliabilityPolicy.RELIABLE,
                                DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(discovery_period_s, self._discover, clock=steady)
            self.create_timer(flush_period_s, self._flush, clock=steady)
            self._status = None
            if status_file:
                self.create_timer(status_period_s, self._write_status, clock=steady)
            # The bag file appears only once the subscriptions exist (a launcher waits for it).
            self.writer = BagWriter(output)
            self._discover()

        def _msg_class(self, type_name):
            pkg, ns, name = type_name.split("/")
            try:
                return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
            except (ImportError, AttributeError):
                return None

        def _subscribe(self, name, type_name, reliability, durability):
            cls = self._msg_class(type_name)
            if cls is None:
                self.get_logger().warning(f"cannot record {name}: type {type_name} is not importable")
                return
            old = self.subs.pop(name, None)
            if old is not None:
                self.destroy_subscription(old[0])
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                             reliability=reliability, durability=durability)
            sub = self.create_subscription(cls, name, lambda data, n=name: self._on_message(n, data),
                                           qos, raw=True)
            self.subs[name] = (sub, (reliability, durability))
            self.types[name] = type_name

        def _wanted(self, name, type_name):
            if self.only is not None:
                return name in self.only
            if all_topics:
                return True
            return name in default_topics() or is_controller_topic(name, type_name)

        def _discover(self):
            for name, types in self.get_topic_names_and_types():
                if len(types) != 1 or not self._wanted(name, types[0]):
                    continue
                type_name = types[0]
                pubs = self.get_publishers_info_by_topic(name)
                if not pubs:
                    continue
                # Decide on known values only: while discovery is still filling in a
                # publisher's QoS it reads as unknown, and re-subscribing on that would
                # drop the messages in flight (seen: a lockstep bag missing 500 estimates).
                known_rel = (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
                known_dur = (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL)
                if not all(p.qos_profile.reliability in known_rel and p.qos_profile.durability in known_dur
                           for p in pubs):
                    continue
                rel = ReliabilityPolicy.BEST_EFFORT if any(
                    p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs) else ReliabilityPolicy.RELIABLE
                dur = DurabilityPolicy.TRANSIENT_LOCAL if all(
                    p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs) else DurabilityPolicy.VOLATILE
                current = self.subs.get(name)
                if current is None or current[1] != (rel, dur) or self.types.get(name) != type_name:
                    self._subscribe(name, type_name, rel, dur)
                if name in self.added:
                    self.writer.topics[name].offered_qos_profiles = [_qos_to_dict(p.qos_profile) for p in pubs]

        def _on_message(self, name, data):
            self.received[name] = self.received.get(name, 0) + 1  # counted on receipt, before the writer
            t = self.get_clock().now().nanoseconds
            if name not in self.added:
                pubs = self.get_publishers_info_by_topic(name)
                self.writer.add_topic(name, self.types[name], [_qos_to_dict(p.qos_profile) for p in pubs])
                self.added.add(name)
            self.writer.write(name, t, data, t)

        def _flush(self):
            self.writer.flush()

        def _write_status(self):
            """Publishers matched and messages received per topic, into ``status_file`` when they change."""
            status = {
                "matched": {name: sub.get_publisher_count() for name, (sub, _) in sorted(self.subs.items())},
                "received": {name: info.count for name, info in sorted(self.writer.topics.items())},
            }
            if status != self._status:
                self._status = status
                path = Path(status_file)
                tmp = path.with_name(path.name + ".tmp")
                tmp.write_text(json.dumps({"pid": os.getpid(), **status}))
                tmp.replace(path)

        def finish(self):
            # What the callbacks received, per topic, beside what the writer wrote (the
            # topics' message_count): equal unless the recorder lost something it had.
            self.writer.custom_data[RECEIVED_KEY] = json.dumps(dict(sorted(self.received.items())),
                                                                separators=(",", ":"))
            return self.writer.close()

    return Recorder()


def record(output, topics=None, all_topics=False, use_sim_time=False, ros_args=None, quiet=False,
           status_file=None) -> int:
    """Run the recorder in this process until SIGINT/SIGTERM; returns the exit code."""
    import rclpy

    from rig.base.errors import BagError
    from rig.runtime.ros_main import make_executor, spin_until_shutdown

    output = Path(output)
    rclpy.init(args=["rig_recorder", "--ros-args", *ros_args] if ros_args else None)
    node = None
    code = 0
    try:
        try:
            node = make_recorder_node(output, topics, all_topics, use_sim_time, status_file=status_file)
        except BagError as exc:
            print(f"rig: error: {exc}", file=sys.stderr)
            return 2
        if not quiet:
            print(f"recording to {output}", file=sys.stderr, flush=True)
        executor = make_executor()
        executor.add_node(node)
        spin_until_shutdown(executor)
    finally:
        if node is not None:
            info = node.finish()
            if not quiet:
                print(f"{output}: {info['message_count']} messages, "
                      f"{info['duration']['nanoseconds'] / 1e9:.3f} s, "
                      f"{len(info['topics_with_message_count'])} topics", file=sys.stderr, flush=True)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


# --------------------------------------------------------------------------------------
# Process API for the launcher
# --------------------------------------------------------------------------------------

#: The topics a run's analysis needs from the start (the launcher waits for them).
ESSENTIAL_TOPICS = (contract.TRUE_JOINT_STATES, contract.ENCODER_COUNTS, contract.JOINT_STATES,
                    contract.controller_topic(contract.CONTROLLER_TORQUE),
                    contract.controller_topic(contract.CONTROLLER_STATUS))


def recorder_command(output_dir, topics=None, all_topics=False, use_sim_time=False, python=None,
                     status_file=None) -> list[str]:
    """The command line that runs the recorder as its own process."""
    cmd = [python or sys.executable, "-m", "rig.bags.recorder", "--output", str(output_dir)]
    if topics:
        cmd += ["--topics", *topics]
    if all_topics:
        cmd.append("--all")
    if use_sim_time:
        cmd.append("--use-sim-time")
    if status_file:
        cmd += ["--status-file", str(status_file)]
    cmd.append("--quiet")
    return cmd


def start_recorder_process(output_dir, env=None, topics=None, all_topics=False, use_sim_time=False,
                           ready_timeout_s=15.0, status_file=None, **popen_kwargs) -> subprocess.Popen:
    """Start ``python -m rig.bags.recorder --output DIR`` and return once it has subscribed.

    Ready means the bag's ``.mcap`` file exists (the recorder creates it right after its
    subscriptions). Raises RuntimeError if the process ends or is not ready in time.
    ``env`` is the environment of the child (e.g. with ``ROS_DOMAIN_ID``). The recorder
    reports the publishers matched on each topic in a JSON file (``status_file``, by
    default a temporary one), for :func:`wait_recorder_ready`; it is ``proc.status_file``.
    """
    import tempfile

    output_dir = Path(output_dir)
    if status_file is None:
        fd, status_file = tempfile.mkstemp(prefix="rig_recorder_", suffix=".json")
        os.close(fd)
        os.unlink(status_file)
    proc = subprocess.Popen(recorder_command(output_dir, topics, all_topics, use_sim_time, status_file=status_file),
                            env=env, **popen_kwargs)
    proc.status_file = Path(status_file)
    deadline = time.monotonic() + ready_timeout_s
    mcap = output_dir / f"{output_dir.name}_0.mcap"
    while not mcap.exists():
        if proc.poll() is not None:
            raise RuntimeError(f"recorder exited with code {proc.returncode} before it was ready")
        if time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            raise RuntimeError(f"recorder not ready after {ready_timeout_s} s")
        time.sleep(0.02)
    return proc


def recorder_status(proc_or_status_file, topics=ESSENTIAL_TOPICS) -> dict:
    """``{"matched": {topic: publishers}, "received": {topic: messages}}`` of the recorder, per topic."""
    path = Path(getattr(proc_or_status_file, "status_file", proc_or_status_file))
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        data = {}
    return {key: {t: int(data.get(key, {}).get(t, 0)) for t in topics} for key in ("matched", "received")}


def wait_recorder_ready(proc, topics=ESSENTIAL_TOPICS, received: bool = True, timeout_s: float = 30.0,
                        spin=None) -> None:
    """Wait until the recorder has matched a publisher on each of ``topics`` — and, with
    ``received`` (realtime), received a message on each.

    Call it once the graph's nodes run and **before** enabling the plant's drives:
    discovery between processes takes from ~0.1 s to a few seconds here, and a reader
    that has matched a writer is not yet a writer that has matched the reader. In
    realtime the braked plant, the estimator and the controller already publish, so a
    message received on every topic proves both directions. In lockstep nothing flows
    before the drives are enabled: use ``received=False`` and count the recorder among
    the plant's ``observers`` (its outputs then wait for the recorder's readers).
    ``spin(timeout_s)`` is called while waiting (e.g. the launcher's executor).
    Raises RuntimeError naming the topics still missing.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        st = recorder_status(proc, topics)
        missing = [t for t in topics if st["matched"][t] == 0 or (received and st["received"][t] == 0)]
        if not missing:
            return
        if proc.poll() is not None:
            raise RuntimeError(f"recorder exited with code {proc.returncode}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"the recorder has no {'message' if received else 'publisher'} on "
                               f"{', '.join(missing)} after {timeout_s:g} s")
        if spin is not None:
            spin(0.02)
        else:
            time.sleep(0.02)


def stop_recorder_process(proc: subprocess.Popen, timeout_s: float = 15.0) -> int:
    """SIGINT the recorder and wait for it to finish the bag; SIGKILL after ``timeout_s``.

    Returns its exit code (0 when the bag was finished; after a SIGKILL the bag needs
    ``rig recover``).
    """
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    status_file = getattr(proc, "status_file", None)
    if status_file is not None:
        for f in (Path(status_file), Path(str(status_file) + ".tmp")):
            f.unlink(missing_ok=True)
    return proc.returncode


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------

def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--output", "-o", metavar="DIR", help="bag directory to create (default bags/<UTC stamp>_record)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="record only these topics")
    p.add_argument("--all", action="store_true", help="record every topic of the graph")
    p.add_argument("--use-sim-time", action="store_true", help="log times from /clock (lockstep runs)")
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--status-file", metavar="FILE", help="keep the publishers matched per topic in this JSON file")
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, dest="ros_args", help="arguments for rclpy")


def _run(args) -> int:
    output = Path(args.output) if args.output else default_output()
    if output.exists() and (not output.is_dir() or any(output.iterdir())):
        print(f"rig: error: {output}: exists and is not an empty directory", file=sys.stderr)
        return 2
    return record(output, args.topics, args.all, args.use_sim_time, args.ros_args, args.quiet, args.status_file)


def register(subparsers) -> None:
    p = subparsers.add_parser("record", help="record the rig's topics into a rosbag2/MCAP bag",
                              description="Record every rig topic (and /parameter_events, /rosout) until "
                                          "Ctrl-C, into a rosbag2 bag with MCAP storage.")
    _add_arguments(p)
    p.set_defaults(func=_run)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m rig.bags.recorder", description="rig recorder process")
    _add_arguments(p)
    return _run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
