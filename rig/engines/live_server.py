"""The live server's node (rclpy and foxglove-sdk): raw subscriptions forwarded to a WebSocket server.

What it serves and why: :mod:`rig.engines.live` (settings, process, the ``rig live`` entry).
"""

from __future__ import annotations

import os
import sys

import foxglove
from foxglove.websocket import ServerListener
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig.bags.recorder import adapted_qos
from rig.bags.recording import is_controller_topic, is_latched_topic, is_sample_topic
from rig.bags.tf import ArmFrames
from rig.bags.typesys import message_definition
from rig.base import contract
from rig.base.robots import load_robot
from rig.engines.live import DESCRIPTION_PERIOD_S, LIVE_DEPTH, NODE_NAME, LiveSettings, wanted_topics
from rig.runtime.messages import message_class
from rig.runtime.ros_main import run_nodes

__all__ = ["LiveServer", "main", "serve"]


class LiveServer(Node):
    """The live server node of ``settings`` (rclpy initialised); ``destroy_node`` stops the WebSocket server."""

    def __init__(self, settings: LiveSettings):
        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if settings.use_sim_time else []
        super().__init__(NODE_NAME, parameter_overrides=overrides)
        self.fox_context = foxglove.Context()
        self.channels, self.subs = {}, {}
        self.min_gap_ns = int(1e9 / settings.max_rate_hz) if settings.max_rate_hz > 0 else 0
        self.last_ns: dict = {}
        robot = load_robot(settings.robot) if settings.robot else None
        self.frames = ArmFrames(robot) if robot is not None else None
        if self.frames is not None and self.frames.enabled:
            for name, (type_name, _) in ArmFrames.TOPICS.items():
                self._channel(name, type_name, ArmFrames.definition(type_name))
        for name, type_name in wanted_topics().items():
            latched = is_latched_topic(name)
            self._subscribe(
                name,
                type_name,
                (
                    ReliabilityPolicy.RELIABLE,
                    DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                ),
            )
        self.server = foxglove.start_server(
            name="dd_rig",
            host=settings.host,
            port=settings.port,
            context=self.fox_context,
            server_listener=_Listener(self),
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(settings.discovery_period_s, self._discover, clock=steady)
        self.create_timer(DESCRIPTION_PERIOD_S, self.send_description, clock=steady)

    def _channel(self, name, type_name, definition=None):
        encoding, text = definition or message_definition(type_name)
        schema = foxglove.Schema(name=type_name, encoding=encoding, data=text.encode())
        self.channels[name] = foxglove.Channel(name, message_encoding="cdr", schema=schema, context=self.fox_context)

    def _subscribe(self, name, type_name, policies):
        try:
            cls = message_class(type_name)
        except LookupError:
            return
        if name in self.subs:
            self.destroy_subscription(self.subs.pop(name)[0])
        if name not in self.channels:
            self._channel(name, type_name)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=LIVE_DEPTH, reliability=policies[0], durability=policies[1]
        )
        sub = self.create_subscription(cls, name, lambda data, n=name: self._forward(n, data), qos, raw=True)
        self.subs[name] = (sub, policies)

    def _discover(self):
        """New controllers' topics; re-subscribe where the offered QoS changed."""
        for name, types in self.get_topic_names_and_types():
            if len(types) != 1 or not (name in wanted_topics() or is_controller_topic(name, types[0])):
                continue
            offered = [p.qos_profile for p in self.get_publishers_info_by_topic(name)]
            policies = adapted_qos(offered) if offered else None
            if policies is not None and self.subs.get(name, (None, None))[1] != policies:
                self._subscribe(name, types[0], policies)

    def _forward(self, name, data):
        t_ns = self.get_clock().now().nanoseconds
        if self.min_gap_ns and (is_sample_topic(name) or name in (contract.TRUE_JOINT_STATES, contract.CLOCK)):
            if t_ns - self.last_ns.get(name, -self.min_gap_ns) < self.min_gap_ns:
                return  # a 400 Hz topic, decimated to at most max_rate_hz (the rest: every message)
            self.last_ns[name] = t_ns
        self.channels[name].log(data, log_time=t_ns)
        if self.frames is not None and name == contract.TRUE_JOINT_STATES:
            tf = self.frames.tf_of(name, data)
            if tf is not None:
                self.channels["/tf"].log(tf, log_time=t_ns)

    def send_description(self):
        """The URDF on ``/robot_description``, to every subscribed client."""
        if self.frames is not None and self.frames.enabled:
            self.channels["/robot_description"].log(self.frames.description)

    def destroy_node(self):
        self.server.stop()
        super().destroy_node()


class _Listener(ServerListener):
    """A client subscribed to ``/robot_description``: it gets the URDF at once (channels do not latch)."""

    def __init__(self, node):
        self.node = node

    def on_subscribe(self, client, channel):
        if channel.topic == "/robot_description":
            self.node.send_description()


def serve(settings: LiveSettings, ros_args=None) -> int:
    """Run the live server in this process until SIGINT/SIGTERM; returns the exit code."""

    def nodes():
        os.nice(settings.nice)
        node = LiveServer(settings)
        print(f"rig live: ws://{settings.host}:{node.server.port} (foxglove.websocket.v1)", file=sys.stderr, flush=True)
        return [node]

    return run_nodes(nodes, [NODE_NAME, "--ros-args", *ros_args] if ros_args else None)


def main(argv=None) -> int:
    """``python -m rig.engines.live_server SETTINGS_JSON``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print(
            "usage: python -m rig.engines.live_server SETTINGS_JSON (see rig.engines.live.LiveSettings)",
            file=sys.stderr,
        )
        return 2
    return serve(LiveSettings.from_json(args[0]))


if __name__ == "__main__":
    sys.exit(main())
