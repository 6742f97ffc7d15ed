"""rig.bags: our bags open in independent readers, foreign bags open in ours, recovery works.

No ROS processes here (test_bag_ros.py has them): messages are CDR-encoded in Python.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import rig.bags as rbag
from rig.bags import BagWriter, Serializer, joint_state, open_bag, recover
from rig.base import contract
from rig.base.errors import BagError

from helpers import BUAP, REPO

T_S = BUAP["sample_period_s"]
T_NS = round(T_S * 1e9)
START_NS = 1_700_000_000_000_000_000
STATUS = contract.controller_topic(contract.CONTROLLER_STATUS)
TORQUE = contract.controller_topic(contract.CONTROLLER_TORQUE)
NAMES = ["base", "shoulder", "elbow"]


def small_bag(path, n=800, chunk_interval_ns=rbag.CHUNK_INTERVAL_NS, compression="zstd"):
    """A bag of n samples at the rig's rate on four rig topics; returns {topic: [(t, bytes), ...]}."""
    ser = Serializer()
    sent = {}
    with BagWriter(path, compression=compression, chunk_interval_ns=chunk_interval_ns) as w:
        w.add_topic(STATUS, "std_msgs/msg/String", [rbag.qos_dict(depth=1, durability="transient_local")])
        for topic in (contract.TRUE_JOINT_STATES, contract.ENCODER_COUNTS):
            w.add_topic(topic, contract.TYPES[topic])
        w.add_topic(TORQUE, "std_msgs/msg/Float64MultiArray")

        def put(topic, t, data):
            w.write(topic, t, data)
            sent.setdefault(topic, []).append((t, data))

        put(STATUS, START_NS, ser("std_msgs/msg/String", {"data": json.dumps({"law": "pd", "target_deg": [1, 2, 3]})}))
        for k in range(n):
            t = START_NS + k * T_NS
            put(contract.ENCODER_COUNTS, t, ser("std_msgs/msg/Int32MultiArray",
                                                {"layout": {"dim": [], "data_offset": 0}, "data": [k, -k, 2 * k]}))
            put(contract.TRUE_JOINT_STATES, t, ser("sensor_msgs/msg/JointState", joint_state(
                t, NAMES, [0.001 * k, 0.002 * k, -0.001 * k], [0.4, 0.8, -0.4], [1.0, 2.0, 3.0])))
            put(TORQUE, t, ser("std_msgs/msg/Float64MultiArray", rbag.float64_array([k, 0.5, -1.5])))
    return sent


@pytest.fixture(scope="module")
def ours(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "run"
    return path, small_bag(path)


def test_layout_and_metadata(ours):
    path, sent = ours
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == sum(len(v) for v in sent.values())
    times = [t for v in sent.values() for t, _ in v]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)
    topics = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    assert set(topics) == set(sent)
    for name, e in topics.items():
        tm = e["topic_metadata"]
        assert e["message_count"] == len(sent[name])
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_") and len(tm["type_description_hash"]) == 71
        q = tm["offered_qos_profiles"]
        assert isinstance(q, list) and q[0]["reliability"] == "reliable"
    assert topics[STATUS]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    # The hash of JointState as Jazzy's sensor_msgs ships it.
    assert topics[contract.TRUE_JOINT_STATES]["topic_metadata"]["type_description_hash"] == (
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e")


def test_mcap_records_as_rosbag2_writes_them(ours):
    from mcap.reader import make_reader

    path, sent = ours
    with open(path / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    # Chunks span at most 0.25 s of data.
    assert max(ci.message_end_time - ci.message_start_time for ci in summary.chunk_indexes) < rbag.CHUNK_INTERVAL_NS
    assert len(summary.chunk_indexes) >= 8
    js = next(s for s in summary.schemas.values() if s.name == "sensor_msgs/msg/JointState").data.decode()
    sep = "\n" + "=" * 80 + "\n"
    assert js.startswith((REPO / ".venv/share/sensor_msgs/msg/JointState.msg").read_text()
                         if (REPO / ".venv/share/sensor_msgs/msg/JointState.msg").exists() else "")
    assert sep + "MSG: std_msgs/Header\n" in js and sep + "MSG: builtin_interfaces/Time\n" in js
    assert js.index("MSG: std_msgs/Header") < js.index("MSG: builtin_interfaces/Time")
    ch = next(c for c in summary.channels.values() if c.topic == STATUS)
    assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["durability"] == "transient_local"
    assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    assert "serialized_metadata" in metadata["rosbag2"]


def test_full_definition_follows_rosbag2_order():
    enc, text = rbag.message_definition("rcl_interfaces/msg/ParameterEvent")
    assert enc == "ros2msg"
    heads = [line for line in text.splitlines() if line.startswith("MSG: ")]
    # Sorted dependencies, depth first, each once.
    assert heads == ["MSG: builtin_interfaces/Time", "MSG: rcl_interfaces/Parameter",
                     "MSG: rcl_interfaces/ParameterValue"]
    assert rbag.message_definition("std_msgs/msg/String")[1].count("MSG:") == 0


def test_rosbags_reads_and_decodes_every_message(ours):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path, sent = ours
    got = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic for c in reader.connections} == set(sent)
        for con in reader.connections:
            assert con.digest.startswith("RIHS01_")
        for con, t, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)
            got.setdefault(con.topic, []).append((t, bytes(raw), msg))
    for topic, items in sent.items():
        assert [(t, d) for t, d, _ in got[topic]] == items
    last = got[contract.TRUE_JOINT_STATES][-1][2]
    np.testing.assert_allclose(last.position, [0.799, 1.598, -0.799])
    assert list(last.name) == NAMES
    assert json.loads(got[STATUS][0][2].data)["law"] == "pd"


def test_mcap_ros2_reads_and_decodes_every_message(ours):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, sent = ours
    counts = {}
    with open(path / "run_0.mcap", "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == TORQUE:
                last = msg
    assert counts == {k: len(v) for k, v in sent.items()}
    assert list(last.data) == [799.0, 0.5, -1.5]


def test_our_reader_raw_and_decoded(ours):
    path, sent = ours
    b = open_bag(path)
    assert {k: v.count for k, v in b.topics.items()} == {k: len(v) for k, v in sent.items()}
    assert b.topics[contract.TRUE_JOINT_STATES].type == "sensor_msgs/msg/JointState"
    raw = {}
    for m in b.messages():
        raw.setdefault(m.topic, []).append((m.log_time_ns, m.data))
    assert raw == sent
    dec = [m for m in b.messages([contract.ENCODER_COUNTS], decode=True)]
    assert [list(m.data.data) for m in dec[:2]] == [[0, 0, 0], [1, -1, 2]]
    # A bare .mcap file (no metadata.yaml) reads the same.
    bare = open_bag(path / "run_0.mcap")
    assert bare.metadata is None
    assert {k: v.count for k, v in bare.topics.items()} == {k: len(v) for k, v in sent.items()}
    assert bare.topics[STATUS].offered_qos_profiles[0]["durability"] == "transient_local"


def test_rosbags_writer_bag_opens_in_our_reader(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    String = ts.types["std_msgs/msg/String"]
    path = tmp_path / "foreign"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        con = w.add_connection("/chatter", String.__msgtype__, typestore=ts)
        for i in range(5):
            w.write(con, 1000 + i, ts.serialize_cdr(String(f"hello {i}"), String.__msgtype__))
    b = open_bag(path)
    assert b.topics["/chatter"].count == 5 and b.topics["/chatter"].type == "std_msgs/msg/String"
    assert [m.data.data for m in b.messages(decode=True)] == [f"hello {i}" for i in range(5)]
    assert b.start_ns == 1000 and b.end_ns == 1004


def test_truncated_file_is_reported_then_recovered(tmp_path):
    path = tmp_path / "cut"
    sent = small_bag(path, n=1200)
    mcap = path / "cut_0.mcap"
    data = mcap.read_bytes()
    (path / "metadata.yaml").unlink()          # as after a SIGKILL: no metadata
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(BagError, match=r"truncated MCAP.*rig recover"):
        open_bag(path)
    rep = recover(path)
    assert rep.rebuilt and rep.backup.exists()
    b = open_bag(path)
    assert (path / "metadata.yaml").exists()
    # What is left is a prefix of what was written, missing at most the last 0.25 s of data.
    last_sent = max(t for v in sent.values() for t, _ in v)
    assert b.end_ns >= START_NS + 0.6 * (last_sent - START_NS) - rbag.CHUNK_INTERVAL_NS - 5 * T_NS
    for topic, items in sent.items():
        got = [(m.log_time_ns, m.data) for m in b.messages([topic])]
        assert got == items[: len(got)]
    # Readable by rosbags too, and the metadata agrees with the file.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert sum(1 for _ in reader.messages()) == b.message_count
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == b.message_count
    # A second recover has nothing to do.
    assert not recover(path).rebuilt


def test_recover_writes_missing_metadata_of_a_complete_file(tmp_path):
    path = tmp_path / "nometa"
    small_bag(path, n=10)
    (path / "metadata.yaml").unlink()
    rep = recover(path)
    assert not rep.rebuilt and (path / "metadata.yaml").exists()
    assert open_bag(path).message_count == 31


def test_lz4_chunks_and_interval(tmp_path):
    path = tmp_path / "lz4"
    small_bag(path, n=100, chunk_interval_ns=50_000_000, compression="lz4")
    from mcap.reader import make_reader

    with open(path / "lz4_0.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    assert {ci.compression for ci in s.chunk_indexes} == {"lz4"}
    assert len(s.chunk_indexes) == 5
    assert open_bag(path).message_count == 301


def _made(path, content=None):
    if content is None:
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


@pytest.mark.parametrize("make,match", [
    (lambda d: d / "missing", "no such file or directory"),
    (lambda d: _made(d / "empty"), "not a bag"),
    (lambda d: _made(d / "x.txt", "hello"), "not a bag"),
    (lambda d: _made(d / "x.mcap", b"nonsense"), "not an MCAP file"),
])
def test_bad_paths_are_one_line_errors(tmp_path, make, match):
    with pytest.raises(BagError, match=match) as exc:
        open_bag(make(tmp_path))
    assert "\n" not in str(exc.value)


def test_writer_refuses_a_used_directory(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "file").write_text("x")
    with pytest.raises(BagError, match="not an empty directory"):
        BagWriter(tmp_path / "used")


def test_info_and_recover_commands(ours, tmp_path, capsys):
    from rig.cli import bag as bag_cli

    path, sent = ours
    info = rbag.bag_info(path)
    assert info["message_count"] == sum(len(v) for v in sent.values())
    js = {t["name"]: t for t in info["topics"]}
    n = len(sent[contract.TRUE_JOINT_STATES])
    assert js[contract.TRUE_JOINT_STATES]["frequency_hz"] == pytest.approx(1.0 / T_S)
    assert js[contract.TRUE_JOINT_STATES]["count"] == n
    assert info["duration_s"] == pytest.approx((n - 1) * T_S)
    text = bag_cli.format_info(info)
    assert "sensor_msgs/msg/JointState" in text and f"{1.0 / T_S:.2f} Hz" in text

    class Args:
        bag = str(tmp_path / "nothing")
        json = False
        no_backup = False

    assert bag_cli.cmd_info(Args) == 2
    assert bag_cli.cmd_recover(Args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("rig: error:") for e in err)


def test_reader_and_writer_need_no_rclpy(ours):
    path, _ = ours
    code = (
        "import importlib.abc, sys\n"
        "class B(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('rclpy', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs'):\n"
        "            raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, B())\n"
        "from rig.bags import bag_info, open_bag\n"
        "import rig.cli.bag, rig.cli.play, rig.cli.record\n"
        f"b = open_bag({str(path)!r})\n"
        "print(sum(1 for _ in b.messages(decode=True)), bag_info(b.path)['message_count'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2401", "2401"]


def test_recorder_command_carries_its_settings(tmp_path):
    cmd = rbag.recorder_command(tmp_path / "b", topics=[STATUS], use_sim_time=True, status_file=tmp_path / "s.json")
    assert cmd[1:3] == ["-m", "rig.bags.recorder"] and len(cmd) == 4
    settings = rbag.RecorderSettings.from_json(cmd[3])
    assert settings == rbag.RecorderSettings(str(tmp_path / "b"), [STATUS], False, True, str(tmp_path / "s.json"),
                                             quiet=True)
    assert rbag.RecorderSettings.from_json(settings.to_json()) == settings


def test_recorder_adapts_its_subscriptions_to_the_offered_qos():
    from rclpy.qos import DurabilityPolicy as D
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy as R

    from rig.bags.recorder import adapted_qos

    def offered(*policies):
        return [QoSProfile(depth=1, reliability=r, durability=d) for r, d in policies]

    assert adapted_qos(offered((R.RELIABLE, D.VOLATILE))) == (R.RELIABLE, D.VOLATILE)
    assert adapted_qos(offered((R.RELIABLE, D.TRANSIENT_LOCAL), (R.BEST_EFFORT, D.TRANSIENT_LOCAL))) == (
        R.BEST_EFFORT, D.TRANSIENT_LOCAL)
    assert adapted_qos(offered((R.RELIABLE, D.TRANSIENT_LOCAL), (R.RELIABLE, D.VOLATILE))) == (R.RELIABLE, D.VOLATILE)
    # A publisher whose QoS discovery has not filled in yet: no decision.
    assert adapted_qos(offered((R.SYSTEM_DEFAULT, D.VOLATILE))) is None


def test_offered_qos_round_trips_through_rclpy():
    latched = rbag.qos_dict(depth=1, durability="transient_local")
    profile = rbag.qos.replay_profile([latched])
    assert rbag.qos.qos_from_profile(profile) == {**latched, **{k: rbag.qos.duration_dict(0) for k in (
        "deadline", "lifespan", "liveliness_lease_duration")}, "liveliness": "system_default"}
    best_effort = rbag.qos.replay_profile([rbag.qos_dict(reliability="best_effort")])
    assert rbag.qos.qos_from_profile(best_effort)["reliability"] == "best_effort"
    assert best_effort.depth == rbag.qos.REPLAY_DEPTH


def test_player_refuses_what_it_cannot_play(ours, tmp_path):
    from rig.bags.player import select_topics

    path, sent = ours
    bag = open_bag(path)
    assert sorted(select_topics(bag)) == sorted(sent)
    assert select_topics(bag, [STATUS]) == [STATUS]
    with pytest.raises(BagError, match="no topic /nothing in the bag"):
        select_topics(bag, ["/nothing"])
    clock_only = tmp_path / "clock_only"
    with BagWriter(clock_only) as w:
        w.write(contract.CLOCK, START_NS, Serializer()("rosgraph_msgs/msg/Clock", {"clock": rbag.stamp(START_NS)}),
                type_name=contract.TYPES[contract.CLOCK])
    assert select_topics(open_bag(clock_only)) == [contract.CLOCK]
    with pytest.raises(BagError, match="nothing to play"):
        select_topics(open_bag(clock_only), clock=True)
    from rig.bags.player import play

    assert play(path, rate=0) == 2 and play(path, topics=["/nothing"]) == 2
