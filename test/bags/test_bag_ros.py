"""The recorder and the player as real processes (rclpy, Fast DDS, localhost only).

Each test has its own ROS_DOMAIN_ID (the ``domain_id`` fixture), waits on conditions with
timeouts, and kills what it started (test/helpers.py).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from rig.bags import (
    open_bag,
    recorder_status,
    recover,
    start_recorder_process,
    stop_recorder_process,
    wait_recorder_ready,
)
from rig.bags.container import salvage
from rig.base import contract
from test_bag import small_bag

from helpers import kill, popen, rig_command, ros_env, wait_for
STATUS = contract.controller_topic(contract.CONTROLLER_STATUS)
TORQUE = contract.controller_topic(contract.CONTROLLER_TORQUE)

# A small publisher: a latched status first, then at the rig's rate a JointState on
# /sim/joint_states and a Float64MultiArray on the controller's torque topic, each
# carrying the sample counter; prints "ready" and, on SIGINT, "sent N".
PUBLISHER = r"""
import json, sys, rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from rig.base import contract
from rig.base.robots import load_robot

rclpy.init()
node = Node(contract.CONTROLLER_NODE)
latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
status = node.create_publisher(String, contract.CONTROLLER_STATUS, latched)
status.publish(String(data=json.dumps({"law": "pd", "target_deg": [1.0, 2.0, 3.0], "gains": {}})))
torque = node.create_publisher(Float64MultiArray, contract.CONTROLLER_TORQUE, contract.rig_qos())
truth = node.create_publisher(JointState, contract.TRUE_JOINT_STATES, contract.rig_qos())
k = 0
def tick():
    global k
    k += 1
    torque.publish(Float64MultiArray(data=[float(k), 0.0, 0.0]))
    m = JointState(name=["a", "b", "c"], position=[float(k), 0.0, 0.0], velocity=[0.0] * 3, effort=[1.0] * 3)
    m.header.stamp = node.get_clock().now().to_msg()
    truth.publish(m)
node.create_timer(load_robot("buap_3dof")["sample_period_s"], tick)
print("ready", flush=True)
try:
    while rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print("sent", k, flush=True)
"""


def test_sigkill_then_recover_loses_at_most_a_quarter_second(tmp_path, domain_id):
    env = ros_env(domain_id)
    bag = tmp_path / "killed"
    pub = rec = None
    try:
        pub = popen([sys.executable, "-c", PUBLISHER], env)
        assert pub.stdout.readline().strip() == "ready"
        rec = start_recorder_process(bag, env=env, stderr=subprocess.PIPE)
        wait_recorder_ready(rec, topics=(TORQUE, contract.TRUE_JOINT_STATES, STATUS), timeout_s=20)
        st = recorder_status(rec, (TORQUE, STATUS))
        assert st["matched"][TORQUE] == 1 and st["received"][STATUS] == 1
        mcap = bag / f"{bag.name}_0.mcap"
        # Wait until a good second of data has been flushed (chunks reach the file every 0.1–0.25 s).
        wait_for(lambda: mcap.stat().st_size > 60_000, 20, what="the recorder to write chunks")
        rec.send_signal(signal.SIGKILL)
        killed_ns = time.time_ns()
        rec.wait(timeout=10)
        assert not (bag / "metadata.yaml").exists()
        pub.send_signal(signal.SIGINT)
        out, _ = pub.communicate(timeout=20)
        sent = int(out.split()[-1])
    finally:
        kill(rec)
        kill(pub)

    with pytest.raises(Exception, match="rig recover"):
        open_bag(bag)
    rep = recover(bag)
    assert rep.rebuilt
    b = open_bag(bag)
    # The latched status was published before the recorder started, and is in the bag.
    status = [json.loads(m.data.data) for m in b.messages([STATUS], decode=True)]
    assert status and status[0]["law"] == "pd"
    for topic in (TORQUE, contract.TRUE_JOINT_STATES):
        msgs = list(b.messages([topic], decode=True))
        ks = [int(m.data.data[0] if topic == TORQUE else m.data.position[0]) for m in msgs]
        assert len(ks) > 100
        assert ks == list(range(ks[0], ks[0] + len(ks))), f"{topic}: gaps in what was kept"
        assert ks[-1] <= sent
        lost_s = (killed_ns - msgs[-1].log_time_ns) / 1e9
        assert 0 <= lost_s < 0.25 + 0.05, f"{topic}: the last {lost_s:.3f} s before the kill are lost"
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        n = 0
        for con, _, raw in reader.messages():
            reader.deserialize(raw, con.msgtype)
            n += 1
    assert n == b.message_count


def test_play_then_record_gives_the_same_messages(tmp_path, domain_id):
    src = tmp_path / "source"
    sent = small_bag(src, n=400)
    env = ros_env(domain_id)
    out = tmp_path / "replayed"
    rec = player = None
    try:
        rec = start_recorder_process(out, env=env, stderr=subprocess.PIPE)
        player = popen(rig_command("play", str(src), "--rate", "2", "--wait-for-subscribers", "--quiet"), env)
        _, err = player.communicate(timeout=60)
        assert player.returncode == 0, err
        # Everything the player sent has arrived once the counts match (rig_qos is reliable).
        expected = sum(len(v) for v in sent.values())
        proc = rec

        def flushed_count():
            try:
                return len(salvage(out / f"{out.name}_0.mcap")[2])
            except OSError:
                return 0
        wait_for(lambda: flushed_count() >= expected or proc.poll() is not None, 20, what="the recorder to receive all")
        assert stop_recorder_process(rec) == 0
    finally:
        kill(player)
        kill(rec)
    got = {}
    b = open_bag(out)
    for m in b.messages():
        got.setdefault(m.topic, []).append((m.log_time_ns, m.data))
    assert set(got) == set(sent)
    for topic, items in sent.items():
        assert len(got[topic]) == len(items), topic
        for (_, a), (_, r) in zip(items, got[topic], strict=True):
            # DDS hands over the payload padded to 4 bytes; our serialiser pads the same way.
            assert r == a, topic
    # The recorded timing, at twice the speed.
    src_span = max(t for t, _ in sent[contract.TRUE_JOINT_STATES]) - min(t for t, _ in sent[contract.TRUE_JOINT_STATES])
    ts = [t for t, _ in got[contract.TRUE_JOINT_STATES]]
    assert (ts[-1] - ts[0]) == pytest.approx(src_span / 2, rel=0.1)
