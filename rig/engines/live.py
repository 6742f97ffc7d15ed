"""The live server: a running graph's topics over the Foxglove WebSocket protocol (``rig live``, ``rig run --live``).

One rclpy node (``rig_live``) with **raw** subscriptions — the topics the recorder takes
(:func:`rig.bags.recording.default_topics`, every controller's private topics, found by
graph discovery) and ``/diagnostics`` — hands each message's CDR bytes, as DDS delivered
them, to a ``foxglove-sdk`` WebSocket server (``foxglove.websocket.v1``) on a channel with
``message_encoding: cdr`` and the type's ``ros2msg`` schema
(:func:`rig.bags.typesys.message_definition`, what a bag's schema holds): nothing is
deserialised on the way. Beside them, the arm in 3D (:class:`rig.bags.tf.ArmFrames`):
``/tf`` derived from each ``/sim/joint_states``, and the URDF on ``/robot_description``,
sent again to every client that subscribes to it (WebSocket channels do not latch).

It serves on localhost only (default port 8765, as foxglove_bridge) and advertises no
capability: a client can watch, never publish, call services or set parameters. It runs
in its own process (:func:`start_live_process`; like the recorder), so the 400 Hz loop
shares nothing with it but the DDS fan-out. ``docs/foxglove_layout.json`` is a layout
for it. As its own process: ``python -m rig.engines.live SETTINGS_JSON``.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass

from rig.bags.recording import default_topics, is_controller_topic, is_latched_topic
from rig.base import contract

__all__ = ["DEFAULT_PORT", "LiveSettings", "serve", "start_live_process", "stop_live_process"]

#: foxglove_bridge's default port.
DEFAULT_PORT = 8765
NODE_NAME = "rig_live"
#: Subscription depth (as the rig's writers, in lockstep: a slow client never stalls the graph).
LIVE_DEPTH = contract.LOCKSTEP_QOS_DEPTH
#: The URDF goes out again this often [s of wall time] (and to each client that subscribes to it).
DESCRIPTION_PERIOD_S = 1.0


@dataclass
class LiveSettings:
    """How the live server runs.

    Attributes
    ----------
    port : int
        TCP port on ``host`` (0: any free one).
    host : str
        Address to bind (localhost: the server is for this machine).
    robot : str or None
        Robot file (name or path) for ``/tf`` and ``/robot_description``; None: neither.
    use_sim_time : bool
        Log times from ``/clock`` (lockstep runs).
    discovery_period_s : float
        Wall-time period [s] of graph discovery (new controllers' topics).
    """

    port: int = DEFAULT_PORT
    host: str = "127.0.0.1"
    robot: str | None = "buap_3dof"
    use_sim_time: bool = False
    discovery_period_s: float = 0.5

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> LiveSettings:
        return cls(**json.loads(text))


def wanted_topics() -> dict[str, str]:
    """The topics served from the start (name → type): the recorder's and ``/diagnostics``."""
    return {**default_topics(), contract.DIAGNOSTICS: contract.DIAGNOSTICS_TYPE}


def make_server_node(settings: LiveSettings):
    """The live server node (rclpy initialised); ``destroy_node`` stops the WebSocket server."""
    import foxglove
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from rig.bags.recorder import adapted_qos
    from rig.bags.tf import ArmFrames  # the URDF's module imports numba
    from rig.bags.typesys import message_definition
    from rig.base.robots import load_robot
    from rig.runtime.messages import message_class

    class LiveServer(Node):
        def __init__(self):
            overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if settings.use_sim_time else []
            super().__init__(NODE_NAME, parameter_overrides=overrides)
            self.fox_context = foxglove.Context()
            self.channels, self.subs = {}, {}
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

    class _Listener(foxglove.websocket.ServerListener):
        """A client subscribed to ``/robot_description``: it gets the URDF at once (channels do not latch)."""

        def __init__(self, node):
            self.node = node

        def on_subscribe(self, client, channel):
            if channel.topic == "/robot_description":
                self.node.send_description()

    return LiveServer()


def serve(settings: LiveSettings, ros_args=None) -> int:
    """Run the live server in this process until SIGINT/SIGTERM; returns the exit code."""
    from rig.runtime.ros_main import run_nodes

    def nodes():
        node = make_server_node(settings)
        print(f"rig live: ws://{settings.host}:{node.server.port} (foxglove.websocket.v1)", file=sys.stderr, flush=True)
        return [node]

    return run_nodes(nodes, [NODE_NAME, "--ros-args", *ros_args] if ros_args else None)


def start_live_process(settings: LiveSettings, env=None, ready_timeout_s: float = 30.0, **popen_kwargs):
    """Start ``python -m rig.engines.live`` and return once its port accepts connections.

    Raises RuntimeError if the process ends first (e.g. the port is taken) or is not ready in time.
    """
    proc = subprocess.Popen([sys.executable, "-m", "rig.engines.live", settings.to_json()], env=env, **popen_kwargs)
    deadline = time.monotonic() + ready_timeout_s
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"the live server exited with code {proc.returncode} (is port {settings.port} taken?)")
        try:
            with socket.create_connection((settings.host, settings.port), timeout=0.2):
                return proc
        except OSError:
            pass
        if time.monotonic() > deadline:
            stop_live_process(proc)
            raise RuntimeError(
                f"the live server is not listening on {settings.host}:{settings.port} after {ready_timeout_s:g} s"
            )
        time.sleep(0.05)


def stop_live_process(proc, timeout_s: float = 10.0) -> int:
    """SIGINT the live server, wait; SIGKILL after ``timeout_s``. Returns its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def main(argv=None) -> int:
    """``python -m rig.engines.live SETTINGS_JSON``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m rig.engines.live SETTINGS_JSON (see rig.engines.live.LiveSettings)", file=sys.stderr)
        return 2
    return serve(LiveSettings.from_json(args[0]))


if __name__ == "__main__":
    sys.exit(main())
