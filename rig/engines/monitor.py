"""The graph monitor: an rclpy node in this process that watches a started rig graph.

``rig run`` and ``rig bench`` both follow a run through it: wait until the graph is
connected, enable the plant's drives, spin until a condition holds, and notice a node
process that died. It subscribes to the rig topics raw (serialised), so that watching
costs as little CPU as it can on a machine the nodes share, and hands each message with
its arrival time (``time.perf_counter_ns``) to the caller's handler. It reads only the
topics it has a handler for, plus (realtime) the command topic until the first command
has arrived: every further reader of a 400 Hz topic is one more DDS delivery per sample
for the node that publishes it (:meth:`GraphMonitor.deliveries` counts them).

Connected means: the counts, estimate and command topics each have their publisher and
the graph's own reader (plus this monitor's subscription when it has one), the truth
topic has its publisher and, in realtime, a first command has arrived (the controller
already acts on the braked counts; the truth starts with sample 0, once the drives are
enabled). rclpy is imported only when a monitor starts.
"""

from __future__ import annotations

import sys
import time
from typing import Self

from rig.base import contract
from rig.base.processes import apply_ros_env
from rig.runtime.param import ParamClient
from rig.runtime.ros_main import make_executor

#: Time the graph has to connect [s].
CONNECT_TIMEOUT_S = 30.0
#: Time the plant has to answer the parameter service [s].
ENABLE_TIMEOUT_S = 5.0
#: Topics that each have exactly one reader inside the graph (robot_sim_node reads the
#: command, encoder_node the counts, controller_node the estimate).
READ_IN_GRAPH = (contract.ENCODER_COUNTS, contract.JOINT_STATES, contract.DEFAULT_COMMAND_TOPIC)


def _rig_topics() -> dict:
    """Every rig topic a monitor may read → its message class (imports the ROS messages)."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    return {
        contract.TRUE_JOINT_STATES: JointState,
        contract.ENCODER_COUNTS: Int32MultiArray,
        contract.JOINT_STATES: JointState,
        contract.DEFAULT_COMMAND_TOPIC: Float64MultiArray,
        contract.controller_topic(contract.CONTROLLER_TORQUE_RAW): Float64MultiArray,
        contract.CLOCK: Clock,
    }


#: The node name rmw reports for a writer whose participant's node names are not discovered yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


class GraphMonitor:
    """A context manager: ``rclpy.init``, one node and its executor; shut down on exit.

    Parameters
    ----------
    children : list of rig.base.processes.Child
        The processes of the graph (and recorder); one that ends is reported.
    mode : str
        ``"realtime"`` or ``"lockstep"``.
    domain_id : int or None
        ROS_DOMAIN_ID of the graph (set in this process before ``rclpy.init``).
    handlers : dict
        Topic → ``handler(arrival_ns, data)``, data the serialised message (bytes).
    depth : int
        History depth of the subscriptions (QoS of :func:`rig.base.contract.rig_qos`).
    observe_all : bool
        Also read every other rig topic (each one more delivery per sample for its
        publisher; ``rig run`` does not).
    """

    def __init__(
        self,
        children,
        mode: str,
        domain_id,
        handlers=None,
        depth: int = contract.LOCKSTEP_QOS_DEPTH,
        observe_all: bool = False,
        name: str = "rig_run_monitor",
    ):
        self.children, self.mode, self.domain_id = children, mode, domain_id
        self.handlers = dict(handlers or {})
        self.depth, self.observe_all, self.name = depth, observe_all, name
        self.commands = 0
        self.node = self.executor = None
        self._subscribed = {}
        #: Every node seen writing on the command topic that drives the arm → first seen [wall s].
        self.command_writers: dict = {}
        self._writers_checked_s = 0.0

    def _reads(self, topic: str) -> bool:
        """Whether the monitor subscribes to ``topic``: a handler's, every topic with ``observe_all``,
        and in realtime the command topic (:meth:`connected` waits for a first command)."""
        realtime_command = self.mode == "realtime" and topic == contract.DEFAULT_COMMAND_TOPIC
        return self.observe_all or topic in self.handlers or realtime_command

    def __enter__(self) -> Self:
        import rclpy

        apply_ros_env(self.domain_id)
        rclpy.init()
        try:
            self.node = rclpy.create_node(self.name)
            qos = contract.rig_qos(self.depth)
            for topic, msg_type in _rig_topics().items():
                if self._reads(topic):
                    sub = self.node.create_subscription(msg_type, topic, self._callback(topic), qos, raw=True)
                    self._subscribed[topic] = sub
            self.executor = make_executor()
            self.executor.add_node(self.node)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        if rclpy.ok():
            rclpy.shutdown()

    def _callback(self, topic: str):
        handler, clock = self.handlers.get(topic), time.perf_counter_ns
        if topic == contract.DEFAULT_COMMAND_TOPIC:

            def on_command(data):
                self.commands += 1
                if handler is not None:
                    handler(clock(), data)

            return on_command
        if handler is None:
            return lambda data: None
        return lambda data: handler(clock(), data)

    def subscribe(self, msg_type, topic: str, callback, depth: int = 50) -> None:
        """One more (decoded) subscription of the monitor's node, e.g. /diagnostics."""
        self.node.create_subscription(msg_type, topic, callback, depth)

    def connected(self) -> bool:
        """Whether the graph is connected (module docstring)."""
        node = self.node
        for topic in READ_IN_GRAPH:
            if node.count_publishers(topic) < 1 or node.count_subscribers(topic) < 1 + (topic in self._subscribed):
                return False
        if node.count_publishers(contract.TRUE_JOINT_STATES) < 1 or not (self.commands or self.mode == "lockstep"):
            return False
        self._stop_reading_commands()
        return True

    def _stop_reading_commands(self) -> None:
        """Once connected, the command topic is no longer read unless a handler wants it (outside
        any callback: a subscription is not destroyed from its own callback)."""
        sub = self._subscribed.get(contract.DEFAULT_COMMAND_TOPIC)
        if sub is not None and not self.observe_all and contract.DEFAULT_COMMAND_TOPIC not in self.handlers:
            self.node.destroy_subscription(sub)
            del self._subscribed[contract.DEFAULT_COMMAND_TOPIC]

    def deliveries(self) -> dict:
        """DDS deliveries of one sample: for every rig topic with a publisher, its readers in the
        graph (every matched subscription: the graph's own, this monitor's, the recorder's, a
        node's /clock); ``total`` their sum."""
        node = self.node
        by_topic = {t: node.count_subscribers(t) for t in _rig_topics() if node.count_publishers(t) >= 1}
        return {"total": sum(by_topic.values()), "by_topic": by_topic}

    def problem(self):
        """A one-line account of the first process that ended, or None while all run."""
        for c in self.children:
            if not c.alive():
                code = c.popen.returncode
                how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
                return f"{c.name} {how} during the run: {c.tail(3) or '(no output)'}"
        return None

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, cond, timeout_s: float, what: str, step_s: float = 0.05):
        """Spin until ``cond()``; returns None, or why not (a process ended, the timeout)."""
        deadline = time.monotonic() + timeout_s
        while not cond():
            self.spin_once(step_s)
            self.watch_writers()
            problem = self.problem()
            if problem:
                return problem
            if time.monotonic() > deadline:
                logs = self.children[0].log_path.parent if self.children and self.children[0].log_path else "-"
                return f"timed out waiting for {what}; node logs in {logs}"
        return None

    def watch_writers(self, topic: str = contract.DEFAULT_COMMAND_TOPIC, period_s: float = 0.25) -> list:
        """Every ``period_s``: the writers on the command topic; a line on stderr for each one
        beyond the topic's owner node when it appears. Returns the extra writers seen so far."""
        now = time.monotonic()
        if now - self._writers_checked_s >= period_s:
            self._writers_checked_s = now
            owner = topic.rsplit("/", 1)[0]
            for info in self.node.get_publishers_info_by_topic(topic):
                if UNKNOWN_NODE in info.node_name:
                    continue  # discovery has the writer but not yet its node's name: look again later
                name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                if name not in self.command_writers:
                    self.command_writers[name] = now
                    if name != owner:
                        print(
                            f"rig run: warning: {name} also writes on {topic}, the topic that drives the arm "
                            f"(besides {owner}); the analysis counts its commands",
                            file=sys.stderr,
                            flush=True,
                        )
        return [n for n in self.command_writers if n != topic.rsplit("/", 1)[0]]

    def spin_for(self, duration_s: float, step_s: float = 0.01) -> float:
        """Spin for ``duration_s`` of wall time; returns the wall time it took [s]."""
        t0 = time.monotonic()
        end = t0 + duration_s
        while time.monotonic() < end:
            self.spin_once(step_s)
        return time.monotonic() - t0

    def wait_connected(self, timeout_s: float = CONNECT_TIMEOUT_S):
        """:meth:`spin_until` the graph is connected; None or the problem."""
        return self.spin_until(self.connected, timeout_s, "the graph to connect")

    def enable_drives(self):
        """Set the plant's ``enabled`` parameter; None, or the plant's reason for refusing."""
        ok, reason = ParamClient(self.node, contract.PLANT_NODE, ENABLE_TIMEOUT_S, self.executor).set("enabled", True)
        return None if ok else f"the plant refused to enable its drives: {reason}"
