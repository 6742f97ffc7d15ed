"""rig.analysis.analysis on synthetic bags whose indices are known in closed form.

The synthetic run: 20 samples at rest at home (zero effort), then from t = 0 the error
of joint j decays as A_j exp(−t/τ_j) with A = q_d (the arm starts at q = 0), sampled at
400 Hz with exact header stamps and jittered log times.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rig.analysis import analysis
from rig.base import contract
import rig.bags as rbag
from rig.bags import BagWriter, Serializer, joint_state

T = 0.0025
T_NS = 2_500_000
BASE_NS = 1_000 * 1_000_000_000
NAMES = ["base", "shoulder", "elbow"]
LIMITS = np.array([15.0, 50.0, 4.0])
QD = np.array([45.0, 45.0, 90.0])
TAU_S = np.array([1.5, 2.0, 3.0])
DURATION = 5.0
REST = 20
STATUS = contract.controller_topic(contract.CONTROLLER_STATUS)
TORQUE = contract.controller_topic(contract.CONTROLLER_TORQUE)
SAT_SAMPLES = np.array([40, 0, 400])
VEL_BIAS = 0.5  # deg/s added to the estimate


def status(law, target):
    return json.dumps({"law": law, "target_deg": list(map(float, target)), "gains": {"kp": [1.0, 2.0, 3.0]}})


def synthetic(n_active=int(round(DURATION / T))):
    """Per-sample arrays of the synthetic run: k = 0 is t = 0 (the last rest sample)."""
    k = np.arange(-REST + 1, n_active + 1)       # the rest samples are k <= 0
    t = np.maximum(k, 0) * T
    e = QD[None, :] * np.exp(-t[:, None] / TAU_S[None, :])
    q = QD[None, :] - e
    v = QD[None, :] / TAU_S[None, :] * np.exp(-t[:, None] / TAU_S[None, :])
    v[k <= 0] = 0.0
    tau = np.where(k[:, None] > 0, 0.5 * LIMITS[None, :], 0.0)
    for j in range(3):
        tau[(k > 0) & (k <= SAT_SAMPLES[j]), j] = LIMITS[j] * (1 if j != 1 else -1)
    return k, q, v, tau


def write_synthetic(path, events=None, writer="ours", estimate=True, jitter_seed=1):
    """Write the synthetic run; ``events``: [(t_s, law, target)] status messages (default one at start)."""
    k, q, v, tau = synthetic()
    rng = np.random.default_rng(jitter_seed)
    stamps = BASE_NS + k * T_NS
    logs = stamps + rng.integers(50_000, 300_000, len(k))
    events = events or [(-0.01, "he1", QD)]
    ser = Serializer()
    msgs = []
    for t_s, law, target in events:
        msgs.append((BASE_NS + int(t_s * 1e9), STATUS, "std_msgs/msg/String", {"data": status(law, target)}))
    for i in range(len(k)):
        qr, vr = np.radians(q[i]), np.radians(v[i])
        msgs.append((int(logs[i]), contract.TRUE_JOINT_STATES, "sensor_msgs/msg/JointState",
                     joint_state(int(stamps[i]), NAMES, qr, vr, tau[i])))
        msgs.append((int(logs[i]) + 1000, TORQUE, "std_msgs/msg/Float64MultiArray", rbag.float64_array(tau[i])))
        if estimate:
            msgs.append((int(logs[i]) + 100_000, contract.JOINT_STATES, "sensor_msgs/msg/JointState",
                         joint_state(int(logs[i]) + 100_000, NAMES, qr, vr + math.radians(VEL_BIAS))))
    msgs.sort(key=lambda m: m[0])
    if writer == "ours":
        with BagWriter(path) as w:
            for t, topic, type_name, value in msgs:
                w.write(topic, t, ser(type_name, value), type_name=type_name)
    else:  # rosbags' Writer, with its own serialiser
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_JAZZY)
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            cons = {}
            for t, topic, type_name, value in msgs:
                if topic not in cons:
                    cons[topic] = w.add_connection(topic, type_name, typestore=ts)
                w.write(cons[topic], t, ts.serialize_cdr(_rosbags_msg(ts, type_name, value), type_name))
    return path


def _rosbags_msg(ts, type_name, value):
    types = ts.types
    if type_name == "std_msgs/msg/String":
        return types[type_name](value["data"])
    if type_name == "std_msgs/msg/Float64MultiArray":
        return types[type_name](types["std_msgs/msg/MultiArrayLayout"]([], 0), np.array(value["data"]))
    h = value["header"]["stamp"]
    header = types["std_msgs/msg/Header"](types["builtin_interfaces/msg/Time"](h["sec"], h["nanosec"]), "")
    return types[type_name](header, value["name"], np.array(value["position"]), np.array(value["velocity"]),
                            np.array(value["effort"], dtype=float))


def closed_l2(a, b):
    """L² of the exponential decay over [a, b], in closed form."""
    integral = np.sum(QD ** 2 * TAU_S / 2 * (np.exp(-2 * a / TAU_S) - np.exp(-2 * b / TAU_S)))
    return math.sqrt(integral / (b - a))


def closed_mean_error(a, b):
    return QD * TAU_S * (np.exp(-a / TAU_S) - np.exp(-b / TAU_S)) / (b - a)


@pytest.fixture(scope="module")
def bag_path(tmp_path_factory):
    return write_synthetic(tmp_path_factory.mktemp("an") / "synthetic")


@pytest.fixture(scope="module")
def result(bag_path):
    return analysis.analyze(bag_path)


def test_l2_matches_the_integral(result):
    assert result["window_s"] == [0.0, pytest.approx(DURATION)]
    assert result["time_source"] == "header.stamp"
    assert result["l2_deg"] == pytest.approx(closed_l2(0.0, DURATION), rel=1e-6)
    assert result["l2_last_1s_deg"] == pytest.approx(closed_l2(DURATION - 1, DURATION), rel=1e-6)
    np.testing.assert_allclose(result["steady_error_deg"], closed_mean_error(DURATION - 0.1, DURATION), rtol=1e-6)


def test_the_other_indices(result):
    # Settling (±2 % of the step to the final value): closed form, to one sample.
    k, q, _, _ = synthetic()
    t_fin = DURATION
    q_final = QD - closed_mean_error(t_fin - 0.1, t_fin)
    band = 0.02 * q_final
    t_settle = -TAU_S * np.log((QD - q_final + band) / QD)  # e(t) = QD − q_final + band
    np.testing.assert_allclose(result["settling_time_s"], t_settle, atol=T)
    assert result["overshoot_pct"] == [0.0, 0.0, 0.0] and result["overshoot_deg"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(result["peak_torque_nm"], np.where(SAT_SAMPLES > 0, LIMITS, 0.5 * LIMITS))
    n = int(round(DURATION / T)) + 1
    np.testing.assert_allclose(result["saturation_fraction"], SAT_SAMPLES / n)
    assert result["samples"] == n
    sp = result["sample_period"][f"{contract.TRUE_JOINT_STATES} (header.stamp)"]
    assert sp["mean_ms"] == pytest.approx(2.5) and sp["std_ms"] < 1e-9
    ve = result["velocity_error"]
    assert ve["matched"] == n
    np.testing.assert_allclose(ve["mean_deg_s"], VEL_BIAS, rtol=1e-9)
    np.testing.assert_allclose(ve["rms_deg_s"], VEL_BIAS, rtol=1e-9)
    assert result["law"] == "he1" and result["target_deg"] == list(QD)
    assert result["switches"] == [] and len(result["segments"]) == 1
    assert result["topics"][contract.TRUE_JOINT_STATES] == REST + n - 1


def test_required_json_keys(result):
    for key in ("l2_deg", "l2_last_1s_deg", "steady_error_deg", "peak_torque_nm", "saturation_fraction",
                "switches", "segments", "topics"):
        assert key in result
    json.dumps(result)  # JSON-ready


def test_riemann_rule_is_the_sample_mean(bag_path):
    r = analysis.analyze(bag_path, rule="riemann")
    k, q, _, _ = synthetic()
    e = QD[None, :] - q[k >= 0]
    t = k[k >= 0] * T
    sel = t < DURATION - 1e-12
    assert r["l2_deg"] == pytest.approx(math.sqrt(np.mean(np.sum(e[sel] ** 2, axis=1))), rel=1e-12)


def test_window(bag_path):
    r = analysis.analyze(bag_path, window=(1.0, 3.0))
    assert r["window_s"] == [pytest.approx(1.0), pytest.approx(3.0)]
    assert r["l2_deg"] == pytest.approx(closed_l2(1.0, 3.0), rel=1e-6)
    assert r["l2_last_1s_deg"] == pytest.approx(closed_l2(2.0, 3.0), rel=1e-6)
    with pytest.raises(analysis.AnalysisError, match="holds 0 samples"):
        analysis.analyze(bag_path, window=(7.0, 8.0))
    with pytest.raises(analysis.AnalysisError, match="empty window"):
        analysis.analyze(bag_path, window=(3.0, 3.0))


def test_rosbags_writer_bag_and_bare_mcap_give_the_same_numbers(tmp_path, result):
    other = analysis.analyze(write_synthetic(tmp_path / "by_rosbags", writer="rosbags"))
    bare = analysis.analyze(next((tmp_path / "by_rosbags").glob("*.mcap")))
    for r in (other, bare):
        for key in ("l2_deg", "l2_last_1s_deg", "steady_error_deg", "peak_torque_nm", "saturation_fraction",
                    "settling_time_s", "velocity_error", "switches"):
            assert r[key] == pytest.approx(result[key], rel=1e-12) if not isinstance(result[key], dict) \
                else r[key] == result[key]


def test_switches_and_segments(tmp_path):
    target2 = [30.0, 45.0, 90.0]
    path = write_synthetic(tmp_path / "switch", events=[
        (-0.2, "he1", QD), (1.0004, "pd", QD), (3.0004, "pd", target2), (3.5, "pd", target2)])
    r = analysis.analyze(path)
    assert r["law"] == "he1→pd"
    assert [(s["from"], s["to"], s["changed"]) for s in r["switches"]] == [
        ("he1", "pd", ["law"]), ("pd", "pd", ["target_deg"])]
    # A status applies from the first truth sample received after it.
    assert [s["t_s"] for s in r["switches"]] == [pytest.approx(1.0025), pytest.approx(3.0025)]
    segs = r["segments"]
    assert [s["law"] for s in segs] == ["he1", "pd", "pd"] and segs[2]["target_deg"] == target2
    assert segs[0]["t_start_s"] == 0.0 and segs[0]["t_end_s"] == pytest.approx(1.0)
    assert segs[0]["l2_deg"] == pytest.approx(closed_l2(0.0, 1.0), rel=1e-6)
    assert segs[1]["l2_deg"] == pytest.approx(closed_l2(1.0025, 3.0), rel=1e-6)
    # The run's L² uses the target in force at each sample.
    assert r["target_deg"] == target2
    assert r["l2_deg"] != pytest.approx(closed_l2(0.0, DURATION), rel=1e-3)


def test_csv_and_plots(tmp_path, bag_path, result):
    run = analysis.load_run(bag_path)
    rows = analysis.write_csv(run, tmp_path / "run.csv")
    assert rows == 3 * result["samples"]
    lines = (tmp_path / "run.csv").read_text().splitlines()
    assert lines[0].split(",")[:5] == ["t_s", "segment", "law", "joint", "q_deg"]
    assert len(lines) == rows + 1
    files = analysis.write_plots(run, result, tmp_path / "plots")
    names = sorted(p.split("/")[-1] for p in files)
    assert names == ["performance_index.png", "segment0_he1_errors.png", "segment0_he1_torques.png"]
    for f in files:
        with open(f, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_compare(tmp_path, bag_path):
    worse = write_synthetic(tmp_path / "worse", events=[(-0.01, "pd", QD * 1.2)])
    table = analysis.compare([bag_path, worse])
    rows = table["rows"]
    assert rows[0]["baseline"] and rows[0]["improvement_pct"] == 0.0
    assert rows[1]["law"] == "pd" and rows[1]["improvement_pct"] < 0
    text = analysis.format_compare(table)
    assert "baseline" in text and "pd" in text and "he1" in text
    t2 = analysis.compare([bag_path], baseline=worse)
    assert t2["baseline"] == str(worse) and t2["rows"][1]["improvement_pct"] > 0


def _run_cli(capsys, *argv):
    import argparse

    from rig.cli import bag as bag_cli

    p = argparse.ArgumentParser(prog="rig")
    sub = p.add_subparsers(dest="command", required=True)
    analysis.register(sub)
    bag_cli.register(sub)
    args = p.parse_args(list(map(str, argv)))
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_analyze_json_and_report(capsys, bag_path, tmp_path):
    code, out, err = _run_cli(capsys, "analyze", bag_path, "--json", "--csv", tmp_path / "x.csv",
                              "--plots", tmp_path / "p")
    assert code == 0
    r = json.loads(out)
    assert r["l2_deg"] == pytest.approx(closed_l2(0.0, DURATION), rel=1e-6)
    code, out, err = _run_cli(capsys, "analyze", bag_path)
    assert code == 0 and "L²[q̃]" in out
    code, out, err = _run_cli(capsys, "compare", bag_path, bag_path, "--json")
    assert code == 0 and len(json.loads(out)["rows"]) == 2


def test_cli_bad_input_is_one_line_exit_2(capsys, tmp_path, bag_path):
    no_status = tmp_path / "no_status"
    with BagWriter(no_status) as w:
        ser = Serializer()
        w.write(contract.TRUE_JOINT_STATES, 1, ser("sensor_msgs/msg/JointState", joint_state(1, NAMES, [0] * 3,
                [0] * 3, [0] * 3)), type_name="sensor_msgs/msg/JointState")
    no_truth = tmp_path / "no_truth"
    with BagWriter(no_truth) as w:
        w.write(STATUS, 1, Serializer()("std_msgs/msg/String", {"data": status("pd", QD)}),
                type_name="std_msgs/msg/String")
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (bag_path / "synthetic_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "empty").mkdir()
    cases = [
        (["analyze", tmp_path / "missing"], "no such file"),
        (["analyze", tmp_path / "empty"], "not a bag"),
        (["analyze", cut], "rig recover"),
        (["analyze", no_status], STATUS),
        (["analyze", no_truth], contract.TRUE_JOINT_STATES),
        (["analyze", bag_path, "--window", "8", "9"], "window"),
        (["compare", bag_path, tmp_path / "missing"], "no such file"),
        (["info", cut], "rig recover"),
    ]
    for argv, needle in cases:
        code, out, err = _run_cli(capsys, *argv)
        assert code == 2, argv
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rig: error:") and needle in lines[0], (argv, err)
