"""rig.analysis on synthetic bags whose indices are known.

The synthetic run: 20 samples at rest at home (zero effort), then from t = 0 the error
of joint j decays as A_j exp(−t/τ_j) with A = q_d (the arm starts at q = 0), sampled at
the robot file's rate with exact header stamps and jittered log times. The default rule (riemann) is
checked against the sample means restated here, the trapezoid rule against the closed
forms of the integrals; a batch run's bag against the batch summary.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import rig.bags as rbag
from rig import analysis
from rig.analysis import metrics
from rig.bags import BagWriter, Serializer, joint_state
from rig.base import contract
from rig.base.robots import load_robot
from rig.engines.batch import run_experiment

ROBOT = load_robot("buap_3dof")
T = ROBOT["sample_period_s"]
T_NS = round(T * 1e9)
BASE_NS = 1_000 * 1_000_000_000
NAMES = list(ROBOT["joint_names"])
LIMITS = np.array(ROBOT["torque_limit_nm"])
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


N_ACTIVE = round(DURATION / T)


def synthetic(n_active=N_ACTIVE):
    """Per-sample arrays of the synthetic run: k = 0 is t = 0 (the last rest sample)."""
    k = np.arange(-REST + 1, n_active + 1)  # the rest samples are k <= 0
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
        msgs.append(
            (
                int(logs[i]),
                contract.TRUE_JOINT_STATES,
                "sensor_msgs/msg/JointState",
                joint_state(int(stamps[i]), NAMES, qr, vr, tau[i]),
            )
        )
        msgs.append((int(logs[i]) + 1000, TORQUE, "std_msgs/msg/Float64MultiArray", rbag.float64_array(tau[i])))
        if estimate:
            msgs.append(
                (
                    int(logs[i]) + 100_000,
                    contract.JOINT_STATES,
                    "sensor_msgs/msg/JointState",
                    joint_state(int(logs[i]) + 100_000, NAMES, qr, vr + math.radians(VEL_BIAS)),
                )
            )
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
    return types[type_name](
        header,
        value["name"],
        np.array(value["position"]),
        np.array(value["velocity"]),
        np.array(value["effort"], dtype=float),
    )


def closed_l2(a, b):
    """L² of the exponential decay over [a, b], in closed form."""
    integral = np.sum(QD**2 * TAU_S / 2 * (np.exp(-2 * a / TAU_S) - np.exp(-2 * b / TAU_S)))
    return math.sqrt(integral / (b - a))


def closed_mean_error(a, b):
    return QD * TAU_S * (np.exp(-a / TAU_S) - np.exp(-b / TAU_S)) / (b - a)


def sampled_error(a, b):
    """q̃ of the synthetic samples with a ≤ t_k < b (the riemann rule's samples), shape (K, 3)."""
    k, q, _, _ = synthetic()
    t = np.maximum(k, 0) * T
    sel = (k >= 0) & (t >= a - 1e-9) & (t < b - 1e-9)
    return QD[None, :] - q[sel]


def sampled_l2(a, b):
    """L² by the definition: sqrt of the sample mean of ‖q̃_k‖² over a ≤ t_k < b."""
    return math.sqrt(np.mean(np.sum(sampled_error(a, b) ** 2, axis=1)))


@pytest.fixture(scope="module")
def bag_path(tmp_path_factory):
    return write_synthetic(tmp_path_factory.mktemp("an") / "synthetic")


@pytest.fixture(scope="module")
def result(bag_path):
    return analysis.analyze(bag_path)


def test_l2_is_the_sample_mean(result):
    assert result["rule"] == metrics.RIEMANN
    assert result["window_s"] == [0.0, pytest.approx(DURATION)]
    assert result["time_source"] == "header.stamp"
    assert result["l2_deg"] == pytest.approx(sampled_l2(0.0, DURATION), rel=1e-12)
    assert result["l2_last_1s_deg"] == pytest.approx(sampled_l2(DURATION - 1, DURATION), rel=1e-12)
    np.testing.assert_allclose(
        result["steady_error_deg"], sampled_error(DURATION - 0.1, DURATION).mean(axis=0), rtol=1e-12
    )
    assert len(sampled_error(DURATION - 0.1, DURATION)) == round(metrics.STEADY_TAIL_S / T)
    # The sample mean is a Riemann sum of the integral: they differ by O(T).
    assert result["l2_deg"] == pytest.approx(closed_l2(0.0, DURATION), rel=T)


def test_trapezoid_rule_matches_the_integral(bag_path):
    r = analysis.analyze(bag_path, rule=metrics.TRAPEZOID)
    assert r["l2_deg"] == pytest.approx(closed_l2(0.0, DURATION), rel=1e-6)
    assert r["l2_last_1s_deg"] == pytest.approx(closed_l2(DURATION - 1, DURATION), rel=1e-6)
    np.testing.assert_allclose(r["steady_error_deg"], closed_mean_error(DURATION - 0.1, DURATION), rtol=1e-6)


def test_the_other_indices(result):
    # Settling (±2 % of the step to the final value): closed form, to one sample.
    t_fin = DURATION
    q_final = QD - closed_mean_error(t_fin - 0.1, t_fin)
    band = 0.02 * q_final
    t_settle = -TAU_S * np.log((QD - q_final + band) / QD)  # e(t) = QD − q_final + band
    np.testing.assert_allclose(result["settling_time_s"], t_settle, atol=T)
    assert result["overshoot_pct"] == [0.0, 0.0, 0.0] and result["overshoot_deg"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(result["peak_torque_nm"], np.where(SAT_SAMPLES > 0, LIMITS, 0.5 * LIMITS))
    n = N_ACTIVE + 1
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
    for key in (
        "l2_deg",
        "l2_last_1s_deg",
        "steady_error_deg",
        "peak_torque_nm",
        "saturation_fraction",
        "switches",
        "segments",
        "topics",
    ):
        assert key in result
    json.dumps(result)  # JSON-ready


def test_both_rules_are_the_one_function(bag_path, result):
    run = analysis.load_run(bag_path)
    for rule in metrics.RULES:
        r = result if rule == metrics.RIEMANN else analysis.analyze(bag_path, rule=rule)
        assert r["l2_deg"] == metrics.l2_deg(run.error_deg, run.t, 0.0, run.t[-1], rule)


def test_window(bag_path):
    r = analysis.analyze(bag_path, window=(1.0, 3.0))
    assert r["window_s"] == [pytest.approx(1.0), pytest.approx(3.0)]
    assert r["l2_deg"] == pytest.approx(sampled_l2(1.0, 3.0), rel=1e-12)
    assert r["l2_last_1s_deg"] == pytest.approx(sampled_l2(2.0, 3.0), rel=1e-12)
    r = analysis.analyze(bag_path, window=(1.0, 3.0), rule=metrics.TRAPEZOID)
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
        for key in (
            "l2_deg",
            "l2_last_1s_deg",
            "steady_error_deg",
            "peak_torque_nm",
            "saturation_fraction",
            "settling_time_s",
            "velocity_error",
            "switches",
        ):
            assert (
                r[key] == pytest.approx(result[key], rel=1e-12)
                if not isinstance(result[key], dict)
                else r[key] == result[key]
            )


def test_switches_and_segments(tmp_path):
    target2 = [30.0, 45.0, 90.0]
    path = write_synthetic(
        tmp_path / "switch",
        events=[(-0.2, "he1", QD), (1.0004, "pd", QD), (3.0004, "pd", target2), (3.5, "pd", target2)],
    )
    r = analysis.analyze(path, rule=metrics.TRAPEZOID)
    assert r["law"] == "he1→pd"
    assert [(s["from"], s["to"], s["changed"]) for s in r["switches"]] == [
        ("he1", "pd", ["law"]),
        ("pd", "pd", ["target_deg"]),
    ]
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


# -- one L² for every summary ---------------------------------------------------------------


@pytest.mark.parametrize("law", ["he1", "pd"])
def test_analyze_of_a_batch_bag_equals_the_batch_summary(tmp_path, law):
    """``rig analyze`` of a batch run's bag and the batch summary: the same samples, the same numbers."""
    config = "buap_45_45_90"
    duration_s = metrics.TRANSIENT_WINDOW_S[1]
    r = run_experiment(config, law=law, duration_s=duration_s)
    summary = r.summary()
    path = r.to_bag(tmp_path / "batch")
    whole = analysis.analyze(path)
    assert whole["window_s"] == [0.0, duration_s] and whole["law"] == law
    assert whole["l2_deg"] == summary["l2_0_5_deg"]
    assert whole["steady_error_deg"] == summary["steady_error_deg"]
    stationary = analysis.analyze(path, window=metrics.STATIONARY_WINDOW_S)
    assert stationary["l2_deg"] == summary["l2_4_5_deg"]
    assert whole["l2_last_1s_deg"] == summary["l2_4_5_deg"]


def test_uniform_and_timed_samples_are_one_definition():
    """A period T and the sample times k·T select the same samples and give the same bits."""
    r = run_experiment("buap_45_45_90", law="he2", duration_s=1.0)
    e = r.error_deg
    t_end = r.n_samples * r.period_s
    timed = np.append(r.t, t_end)  # the final state closes the run
    e_timed = np.vstack([e, r.target_deg - np.degrees(r.q_final)])
    for t0, t1 in ((0.0, 1.0), (0.5, 1.0), (0.25, 0.75)):
        assert metrics.l2_deg(e, r.period_s, t0, t1) == metrics.l2_deg(e_timed, timed, t0, t1)
    assert np.array_equal(metrics.steady_error_deg(e, r.period_s), metrics.steady_error_deg(e_timed, timed))
    # the restatement: the mean of the last 0.1 s of samples, and of ‖q̃‖² over [t0, t1)
    k = round(metrics.STEADY_TAIL_S / r.period_s)
    np.testing.assert_allclose(metrics.steady_error_deg(e, r.period_s), e[-k:].mean(axis=0), rtol=1e-15)
    k0, k1 = round(0.25 / r.period_s), round(0.75 / r.period_s)
    assert metrics.l2_deg(e, r.period_s, 0.25, 0.75) == pytest.approx(
        math.sqrt(np.mean(np.sum(e[k0:k1] ** 2, axis=1))), rel=1e-15
    )
    with pytest.raises(ValueError, match="holds no sample"):
        metrics.l2_deg(e, r.period_s, *metrics.STATIONARY_WINDOW_S)
