"""Bags that hold exactly the run, read by an independent reader: every bag kind `rig run`
records (realtime, lockstep, batch) and one rebuilt by `rig recover` opens in rosbags'
AnyReader, which deserialises every message of every topic and counts what metadata.yaml
says; the realtime and lockstep bags hold the truth samples 0…N, each once, consecutive."""

import json

import pytest
import yaml

from rig.bags import recover
from rig.base import contract

from helpers import BUAP, rig

pytestmark = pytest.mark.timeout(300)
DURATION_S = 1.0
N = round(DURATION_S / BUAP["sample_period_s"])
PERIOD_NS = round(BUAP["sample_period_s"] * 1e9)


def rig_run(mode, domain_id, bag):
    out = rig(
        "run",
        "--json",
        "--mode",
        mode,
        "--duration",
        str(DURATION_S),
        "--domain-id",
        str(domain_id),
        "--bag",
        str(bag),
        timeout_s=150,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


def metadata_counts(bag):
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}


def qos_records(bag):
    """topic → (offered QoS of metadata.yaml, offered QoS of the MCAP channel's metadata)."""
    from mcap.reader import make_reader

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    with open(next(bag.glob("*.mcap")), "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
        return {c.topic: (listed[c.topic], yaml.safe_load(c.metadata["offered_qos_profiles"])) for c in channels}


def read_all(bag):
    """topic → messages AnyReader deserialised, and the truth stamps [ns] in log order."""
    from rosbags.highlevel import AnyReader

    counts, stamps = {}, []
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == contract.TRUE_JOINT_STATES:
                stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
    return counts, stamps


def test_every_bag_kind_is_read_whole_by_anyreader_and_holds_exactly_the_run(domain_id, tmp_path):
    summaries = {mode: rig_run(mode, domain_id, tmp_path / mode) for mode in ("realtime", "lockstep", "batch")}
    # a bag whose recorder was killed: the MCAP file without its end and without metadata.yaml
    broken = tmp_path / "recovered"
    broken.mkdir()
    mcap = next((tmp_path / "realtime").glob("*.mcap"))
    data = mcap.read_bytes()
    (broken / "recovered_0.mcap").write_bytes(data[: len(data) * 3 // 4])
    recover(broken)
    for kind in ("realtime", "lockstep", "batch", "recovered"):
        bag = tmp_path / kind
        counts, stamps = read_all(bag)
        for topic, (listed, channel) in qos_records(bag).items():
            assert listed == channel, (kind, topic, listed, channel)
        assert counts == {t: n for t, n in metadata_counts(bag).items() if n}, kind
        assert contract.PARAMETER_EVENTS in counts or kind == "batch", (kind, counts)
        if kind == "recovered":
            continue
        summary = summaries[kind]
        assert stamps == [k * PERIOD_NS for k in range(N + 1)], (kind, len(stamps), stamps[:3], stamps[-3:])
        assert summary["analysis"]["samples"] == N + 1 == summary["samples"] + 1, kind
        # realtime: sample 0's counts may reach the recorder just before its truth, which starts the record
        allowed = (N, N + 1) if kind == "realtime" else (N + 1,)
        assert counts[contract.ENCODER_COUNTS] in allowed, (kind, counts)
    # /diagnostics is in the realtime record; lockstep bags leave the wall-timed topic out
    assert metadata_counts(tmp_path / "realtime").get(contract.DIAGNOSTICS, 0) >= 1
    assert contract.DIAGNOSTICS not in metadata_counts(tmp_path / "lockstep")
