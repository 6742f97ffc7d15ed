"""One config, three engines: the lockstep graph (separate processes) and the batch engine
record the same bag, message for message and byte for byte; `rig run` records each as a bag
that an independent reader (rosbags) opens and `rig analyze` reads."""

import json

import numpy as np
import pytest

from rig.bags import open_bag
from rig.base import contract
from rig.base.robots import load_robot

from helpers import rig

pytestmark = pytest.mark.timeout(200)
DURATION_S = "1.5"
#: ROS's own control plane, not the experiment's messages: the launcher setting the plant's
#: ``enabled`` parameter (a wall-clock stamp) and logging. Everything else must match.
CONTROL_PLANE = ("/parameter_events", "/rosout")


def rig_run(*args, domain_id, bag):
    out = rig(
        "run",
        "--json",
        "--duration",
        DURATION_S,
        "--domain-id",
        str(domain_id),
        "--bag",
        str(bag),
        *args,
        timeout_s=150,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    print(out.stderr)
    return json.loads(out.stdout)


def truth(bag):
    """Per sample k (from the stamp k·T): q, q̇, τ as float64 arrays, the first message of each k."""
    rows = {}
    for m in open_bag(bag).messages([contract.TRUE_JOINT_STATES], decode=True):
        k = round(contract.stamp_to_ns(m.data.header.stamp) / (load_robot("buap_3dof")["sample_period_s"] * 1e9))
        rows.setdefault(k, (list(m.data.position), list(m.data.velocity), list(m.data.effort)))
    ks = sorted(rows)
    return ks, np.array([rows[k] for k in ks])


def payloads(bag):
    """Every message of the bag but the control plane's: topic → serialized payloads in log order."""
    out = {}
    for m in open_bag(bag).messages():
        if m.topic not in CONTROL_PLANE:
            out.setdefault(m.topic, []).append(bytes(m.data))
    return out


def test_lockstep_graph_and_batch_engine_record_the_same_bag(domain_id, tmp_path):
    lock = rig_run("--mode", "lockstep", domain_id=domain_id, bag=tmp_path / "lockstep")
    batch = rig_run("--mode", "batch", domain_id=domain_id, bag=tmp_path / "batch")
    k_lock, x_lock = truth(tmp_path / "lockstep")
    k_batch, x_batch = truth(tmp_path / "batch")
    N = round(float(DURATION_S) / load_robot("buap_3dof")["sample_period_s"])
    assert lock["samples"] == batch["samples"] == N
    assert k_lock == list(range(N + 1)) and k_batch == k_lock
    assert np.array_equal(x_lock, x_batch), f"max |Δ| = {np.abs(x_lock - x_batch).max()}"
    assert lock["analysis"]["l2_deg"] == pytest.approx(batch["analysis"]["l2_deg"], rel=1e-12)
    # The whole bags: the same topics, the same number of messages on each, the same bytes.
    lock_bag, batch_bag = payloads(tmp_path / "lockstep"), payloads(tmp_path / "batch")
    assert sorted(lock_bag) == sorted(batch_bag)
    assert {t: len(v) for t, v in lock_bag.items()} == {t: len(v) for t, v in batch_bag.items()}
    for topic in lock_bag:
        differ = [k for k, (a, b) in enumerate(zip(lock_bag[topic], batch_bag[topic])) if a != b]
        assert not differ, f"{topic}: {len(differ)} payloads differ, first at message {differ[0]}"
    # In lockstep the publishers send exactly one message per sample k = 0..N on each topic
    # (nothing flows before the drives are enabled): the bag holds every one of them.
    for topic in (
        contract.ENCODER_COUNTS,
        contract.JOINT_STATES,
        contract.TRUE_JOINT_STATES,
        contract.DEFAULT_COMMAND_TOPIC,
        contract.controller_topic("torque_raw"),
        contract.CLOCK,
    ):
        assert len(lock_bag[topic]) == N + 1, (topic, {t: len(v) for t, v in lock_bag.items()})


def test_realtime_run_is_recorded_in_a_bag_rosbags_opens(domain_id, tmp_path):
    from rosbags.highlevel import AnyReader

    summary = rig_run(domain_id=domain_id, bag=tmp_path / "rt")
    assert summary["samples"] == 600
    with AnyReader([tmp_path / "rt"]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        for conn, _t, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == contract.TRUE_JOINT_STATES]
        ):
            msg = reader.deserialize(raw, conn.msgtype)
            assert len(msg.position) == 3
    for topic in (
        contract.ENCODER_COUNTS,
        contract.JOINT_STATES,
        contract.TRUE_JOINT_STATES,
        contract.DEFAULT_COMMAND_TOPIC,
    ):
        assert topics.get(topic, 0) >= 600, (topic, topics)
    assert summary["analysis"]["l2_deg"] > 0
    assert summary["analysis"]["topics"][contract.TRUE_JOINT_STATES] >= 600


def test_graph_runner_equals_batch_with_influences_and_calibration():
    """rig.engines.lockstep.run_experiment (what `rig reproduce --via-graph` runs) against the batch
    engine, with every stochastic influence on and the calibrated plant: same bits."""
    from rig.base.robots import config_dir
    from rig.engines import batch, lockstep
    from rig.engines.experiment import load_plant_overrides

    calib = load_plant_overrides(config_dir() / "calibration" / "buap_3dof.yaml")
    kw = dict(
        duration_s=0.75,
        seed=7,
        plant_overrides=calib,
        influences={"q0_dither_counts": 1.0, "friction_variation": 0.02, "torque_noise_frac": 0.002},
    )
    g = lockstep.run_experiment("buap_45_45_90", law="he2", **kw)
    b = batch.run_experiment("buap_45_45_90", law="he2", **kw)
    for name in ("q", "qd", "counts", "q_est", "qd_est", "tau_cmd", "tau_raw", "tau_applied", "q_final"):
        assert np.array_equal(getattr(g, name), getattr(b, name)), name
    plain = batch.run_experiment("buap_45_45_90", law="he2", duration_s=0.75)
    assert not np.array_equal(plain.q, b.q), "the influences and the calibration change the run"


def test_rig_run_with_calibration_none_runs_the_uncalibrated_model_plant(domain_id, tmp_path):
    """The default plant is the calibrated one (robot file and experiment file); --calibration none
    hands the graph the MODEL plant (a robot file copy with its friction, the printed gravity)."""
    from rig.engines import batch
    from rig.engines.calibration import calibration_for

    out = rig(
        "run",
        "--json",
        "--duration",
        "0.5",
        "--no-record",
        "--mode",
        "lockstep",
        "--calibration",
        "none",
        "--domain-id",
        str(domain_id),
    )
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["calibration"] is None
    model, _ = calibration_for("buap_3dof", "none")
    ref = batch.run_experiment("buap_45_45_90", duration_s=0.5, plant_overrides=model)
    plain = batch.run_experiment("buap_45_45_90", duration_s=0.5)
    assert summary["final_error_deg"] == pytest.approx(list(ref.summary()["final_error_deg"]), abs=1e-9)
    assert summary["final_error_deg"] != pytest.approx(list(plain.summary()["final_error_deg"]), abs=1e-6)
