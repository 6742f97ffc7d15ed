"""The live server (rig/engines/live.py) against a running graph: a WebSocket client speaking
``foxglove.websocket.v1`` reads the advertised channels, subscribes, and gets the very CDR bytes
the ROS topics carry, the arm's /tf derived from them and the URDF; ``rig run --live`` serves
while it runs and leaves nothing behind."""

import json
import socket
import struct
import threading

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32MultiArray

from rig.bags.typesys import message_definition
from rig.base import contract
from rig.engines.live import LiveSettings, start_live_process, stop_live_process
from robot_sim_node.tf_message import TfEncoder, string_message
from robot_sim_node.urdf import urdf_from_robot

from helpers import BUAP, popen, rig_command, wait_for

pytestmark = pytest.mark.timeout(150)

#: foxglove-sdk 0.30 speaks the foxglove.websocket.v1 protocol under its new name, foxglove.sdk.v1 (the
#: same messages; foxglove_bridge ≥ 3 too); a client offers both, as the Foxglove app does.
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
COMMAND = contract.DEFAULT_COMMAND_TOPIC
#: The topics the test compares byte for byte, with their message classes.
FORWARDED = {
    contract.TRUE_JOINT_STATES: JointState,
    contract.ENCODER_COUNTS: Int32MultiArray,
    contract.JOINT_STATES: JointState,
    COMMAND: Float64MultiArray,
    contract.DIAGNOSTICS: DiagnosticArray,
}
DERIVED = ("/tf", "/robot_description")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """A foxglove.websocket.v1 (foxglove.sdk.v1) client in a thread: the advertised channels, payloads per topic."""

    def __init__(self, port: int):
        from websockets.sync.client import connect

        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None)
        assert self.ws.subprotocol in SUBPROTOCOLS
        self.channels = {}  # topic → the advertise entry
        self.payloads = {}  # topic → [bytes]
        self._by_subscription = {}
        self._lock = threading.Lock()
        self.server_info = None
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        from websockets.exceptions import ConnectionClosed

        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "serverInfo":
                        self.server_info = msg
                    elif msg["op"] == "advertise":
                        with self._lock:
                            self.channels.update({c["topic"]: c for c in msg["channels"]})
                elif frame[0] == 0x01:  # message data: opcode, uint32 subscription id, uint64 log time, payload
                    (sub_id,) = struct.unpack_from("<I", frame, 1)
                    with self._lock:
                        self.payloads.setdefault(self._by_subscription[sub_id], []).append(bytes(frame[13:]))
        except ConnectionClosed:
            pass

    def subscribe(self, topics):
        subs = []
        with self._lock:
            for i, topic in enumerate(topics, start=1):
                self._by_subscription[i] = topic
                subs.append({"id": i, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def got(self, topic) -> list:
        with self._lock:
            return list(self.payloads.get(topic, []))

    def close(self):
        self.ws.close()
        self._thread.join(timeout=5)


def test_websocket_client_gets_the_ros_topics_bytes_with_their_schemas(graph):
    graph.start_rig(plant_enabled=False)  # braked, the graph already runs at 400 Hz
    port = free_port()
    graph.log_dir.mkdir(parents=True, exist_ok=True)
    with open(graph.log_dir / "live.log", "wb") as log:
        server = start_live_process(LiveSettings(port=port, max_rate_hz=0), env=graph.env, stdout=log, stderr=log)
    client = None
    try:
        node = graph.rclpy_node()
        on_ros = {t: [] for t in FORWARDED}
        for topic, cls in FORWARDED.items():
            qos = contract.rig_qos(contract.LOCKSTEP_QOS_DEPTH)
            node.create_subscription(cls, topic, lambda data, t=topic: on_ros[t].append(bytes(data)), qos, raw=True)
        graph.wait(lambda: all(len(on_ros[t]) > 10 for t in FORWARDED if t != contract.DIAGNOSTICS), what="the graph")
        client = FoxgloveClient(port)
        wanted = [*FORWARDED, *DERIVED]
        graph.wait(lambda: all(t in client.channels for t in wanted), what="the advertised channels")
        assert client.server_info is not None and client.server_info["capabilities"] == []  # watch only
        for topic in wanted:
            channel = client.channels[topic]
            assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
        for topic in FORWARDED:
            type_name = contract.TYPES.get(topic) or (
                contract.DIAGNOSTICS_TYPE if topic == contract.DIAGNOSTICS else "std_msgs/msg/Float64MultiArray"
            )
            assert client.channels[topic]["schemaName"] == type_name
            assert client.channels[topic]["schema"] == message_definition(type_name)[1]
        assert client.channels["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
        client.subscribe(wanted)
        graph.wait(
            lambda: (
                all(len(client.got(t)) > 200 for t in (contract.TRUE_JOINT_STATES, "/tf"))
                and all(client.got(t) for t in (contract.DIAGNOSTICS, "/robot_description"))
            ),
            timeout_s=30.0,
            what="payloads over the WebSocket",
        )
        ws = {t: client.got(t) for t in (*FORWARDED, "/tf")}
        counts = {t: len(on_ros[t]) for t in FORWARDED}
        # every message the server forwarded reached the probe too, no later than a few samples after
        graph.wait(lambda: all(len(on_ros[t]) > counts[t] for t in FORWARDED), timeout_s=10.0, what="the probe")
        for topic in FORWARDED:
            ros = set(on_ros[topic])
            assert ws[topic] and all(p in ros for p in ws[topic]), f"{topic}: a payload that is not the topic's bytes"
        tf_of_truth = {TfEncoder(BUAP).from_joint_state(b) for b in on_ros[contract.TRUE_JOINT_STATES]}
        assert all(p in tf_of_truth for p in ws["/tf"])
        assert client.got("/robot_description")[0] == string_message(urdf_from_robot(BUAP))
    finally:
        if client is not None:
            client.close()
        assert stop_live_process(server) == 0


def test_rig_run_live_serves_while_it_runs_and_stops_the_server(domain_id, tmp_path):
    port = free_port()
    args = ["run", "--live", str(port), "--duration", "6", "--no-record", "--json", "--domain-id", str(domain_id)]
    proc = popen(rig_command(*args, "--log-dir", str(tmp_path)), env=None)
    client = None
    try:

        def connected():
            try:
                return FoxgloveClient(port)
            except OSError:
                return None

        client = wait_for(connected, 60.0, what="rig run's live server")
        wait_for(lambda: contract.TRUE_JOINT_STATES in client.channels, 30.0, what="the truth channel")
        client.subscribe([contract.TRUE_JOINT_STATES])
        wait_for(lambda: len(client.got(contract.TRUE_JOINT_STATES)) > 50, 30.0, what="truth over the WebSocket")
        out, err = proc.communicate(timeout=90)
        assert proc.returncode == 0, err
        assert json.loads(out)["live"] == f"ws://127.0.0.1:{port}"
    finally:
        if client is not None:
            client.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with pytest.raises(OSError):  # the server stopped with the run
        socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
