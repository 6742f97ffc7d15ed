"""The batch engine (rig.engines.batch), the experiment loader (rig.engines.experiment) and the
indices (rig.analysis.metrics)."""

import copy
import math

import numpy as np
import pytest
import yaml

from rig.analysis import metrics
from rig.base.errors import ConfigError
from rig.base.robots import config_dir, load_robot
from rig.engines.batch import Influences, run_experiment
from rig.engines.experiment import load_experiment, load_plant_overrides

from helpers import BUAP, TERNEUS

SHORT = 0.25  # s: 100 samples
CPR = np.array(BUAP["counts_per_rev"])
LIMIT_NM = np.array(BUAP["torque_limit_nm"])
T_S = BUAP["sample_period_s"]
#: The paper's first target and its gains (Tables II, III, V), which config/buap_45_45_90.yaml holds.
PAPER_TARGET = TERNEUS["targets"][0]


def preset(name="buap_45_45_90"):
    return yaml.safe_load((config_dir() / f"{name}.yaml").read_text())


# -- the loader ------------------------------------------------------------------------------


def test_loader_reads_a_preset_as_the_nodes_do():
    exp = load_experiment("buap_45_45_90")
    assert exp.robot["name"] == "buap_3dof"
    c, raw = exp.controller, preset()["controller_node"]["ros__parameters"]
    assert c["law"] == raw["law"] and c["target_deg"] == raw["target_deg"] == PAPER_TARGET["q_d_deg"]
    for law in ("he1", "he2", "he3"):
        paper = PAPER_TARGET["he"][law]
        assert c[f"{law}.kp_nm"] == raw[law]["kp_nm"] == TERNEUS["he_kp_nm"], law
        assert c[f"{law}.kv_nm"] == paper["kv"] and c[f"{law}.alpha_s_per_deg"] == paper["alpha"], law
    assert c["pd.kp_nm_per_deg"] == PAPER_TARGET["pd"]["kp_nm_per_deg"]
    assert c["pd.kv_nms_per_deg"] == PAPER_TARGET["pd"]["kv_nms_per_deg"]
    assert c["psi.kp_nm"] == raw["psi"]["kp_nm"]
    assert exp.plant["substeps"] == preset()["robot_sim_node"]["ros__parameters"]["substeps"]
    # The preset gives the plant the calibrated true gravity (config/calibration/buap_3dof.yaml).
    calibrated = load_plant_overrides(config_dir() / "calibration" / "buap_3dof.yaml")
    assert exp.plant["friction_scale"] == 1.0 and exp.plant["gravity_nm"] == calibrated["gravity_nm"]
    assert exp.plant["friction"] == load_robot("buap_3dof")["friction"]
    two = load_experiment(config_dir() / "sanchez_2dof.yaml")
    assert two.robot["n"] == 2 and two.controller["law"] == "psi"


def test_loader_takes_a_dict_and_node_defaults():
    d = {
        "/**": {"ros__parameters": {"robot": "buap_3dof"}},
        "controller_node": {
            "ros__parameters": {
                "law": "pd",
                "target_deg": [10.0, 20.0, 30.0],
                "pd": {"kp_nm_per_deg": [0.1, 0.2, 0.03]},
            }
        },
        "robot_sim_node": {"ros__parameters": {"substeps": 2, "gravity_nm": [2.0, 0.5]}},
    }
    exp = load_experiment(d)
    assert exp.path == "<dict>"
    assert exp.controller["pd.kp_nm_per_deg"] == [0.1, 0.2, 0.03]
    assert exp.controller["pd.kv_nms_per_deg"] == [0.0, 0.0, 0.0]  # the node's declared default
    assert exp.plant["substeps"] == 2 and exp.plant["gravity_nm"] == [2.0, 0.5]


def _bad(mutate):
    d = preset()
    mutate(d)
    return d


BAD = [
    (lambda d: d["controller_node"]["ros__parameters"].update(law="pid"), "controller_node.law", "unknown law"),
    (
        lambda d: d["controller_node"]["ros__parameters"].update(target_deg=[45, 45, 90]),
        "controller_node.target_deg",
        "decimal point",
    ),
    (
        lambda d: d["controller_node"]["ros__parameters"]["he1"].update(kv_nm=[1.0, 2.0]),
        "controller_node.he1.kv_nm",
        "3 values",
    ),
    (
        lambda d: d["controller_node"]["ros__parameters"]["he2"].update(kv_nm=[1.0, -2.0, 0.1]),
        "controller_node.he2.kv_nm",
        ">= 0",
    ),
    (
        lambda d: d["controller_node"]["ros__parameters"].update(target_deg=[45.0, 170.0, 90.0]),
        "controller_node.target_deg",
        "outside",
    ),
    (
        lambda d: d["controller_node"]["ros__parameters"]["he1"].update(kvnm=[1.0, 2.0, 3.0]),
        "controller_node.he1.kvnm",
        "unknown parameter",
    ),
    (lambda d: d["robot_sim_node"]["ros__parameters"].update(substeps=0), "robot_sim_node.substeps", "integer"),
    (
        lambda d: d["robot_sim_node"]["ros__parameters"].update(gravity_nm=[1.0]),
        "robot_sim_node.gravity_nm",
        "2 values",
    ),
    (lambda d: d["/**"]["ros__parameters"].update(robot="puma560"), "robot", "unknown robot"),
    (lambda d: d.update(controller_node={"parameters": {}}), "controller_node", "ros__parameters"),
]


@pytest.mark.parametrize("mutate,key,words", BAD)
def test_config_errors_are_one_line_naming_file_and_key(tmp_path, mutate, key, words):
    d = _bad(mutate)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(d))
    for source, where in ((d, "<dict>"), (path, str(path))):
        with pytest.raises(ConfigError) as info:
            load_experiment(source)
        text = str(info.value)
        assert "\n" not in text
        assert text.startswith(where + ": ") and key in text and words in text, text


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_experiment(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("controller_node: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML") as info:
        load_experiment(p)
    assert "\n" not in str(info.value)


def test_run_overrides_are_checked_too():
    with pytest.raises(ConfigError, match="target_deg"):
        run_experiment("buap_45_45_90", target_deg=[45.0, 45.0], duration_s=SHORT)
    with pytest.raises(ConfigError, match="unknown law"):
        run_experiment("buap_45_45_90", law="lqr", duration_s=SHORT)


# -- the arithmetic --------------------------------------------------------------------------


def reference_loop(config, law, n):
    """The nodes' sample order written out by hand with the cores: quantise, estimate, command, step."""
    from controller_node.settings import regulator
    from encoder_node.estimator import BackwardDifference
    from robot_sim_node.dynamics import build_model
    from robot_sim_node.encoder import quantize
    from robot_sim_node.friction import Friction
    from robot_sim_node.plant import Plant

    exp = load_experiment(config).with_controller(law=law)
    robot = exp.robot
    model = build_model(robot)
    model.gravity_nm = np.asarray(exp.plant["gravity_nm"])  # as robot_sim_node applies its gravity_nm
    plant = Plant(
        model,
        Friction.from_dict(robot["friction"], 1.0),
        robot["torque_limit_nm"],
        robot["sample_period_s"],
        exp.plant["substeps"],
    )
    est = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])
    reg = regulator(exp.controller, robot)
    q, tau = [], []
    for _ in range(n):
        qe, ve = est.update(quantize(plant.q, robot["counts_per_rev"]))
        t, _raw = reg.command(qe, ve)
        q.append(plant.q.copy())
        tau.append(t)
        plant.step(t)
    return np.array(q), np.array(tau), plant.q.copy()


@pytest.mark.parametrize("law", ["he1", "pd"])
def test_same_core_objects_in_the_same_order(law):
    r = run_experiment("buap_45_45_90", law=law, duration_s=SHORT)
    q, tau, q_final = reference_loop("buap_45_45_90", law, r.n_samples)
    assert r.n_samples == 100
    assert np.array_equal(r.q, q) and np.array_equal(r.tau_cmd, tau) and np.array_equal(r.q_final, q_final)
    assert np.array_equal(r.tau_applied, tau)  # the commands are within the drives' limits already


def test_result_arrays_and_sample_order():
    r = run_experiment("buap_45_45_90", law="he2", duration_s=SHORT)
    n = r.n_samples
    for name in ("q", "qd", "q_est", "qd_est", "tau_cmd", "tau_raw", "tau_applied", "counts"):
        assert getattr(r, name).shape == (n, 3), name
    assert np.allclose(np.diff(r.t), T_S) and r.t[0] == 0.0
    assert np.all(r.q[0] == 0) and np.all(r.qd_est[0] == 0)  # at rest at home, first sample v = 0
    # sample k's estimate is the quantised true state of sample k
    assert np.all(np.abs(r.q_est - r.q) <= 2 * np.pi / CPR + 1e-15)
    # the saturated command is the raw one clipped
    assert np.array_equal(r.tau_cmd, np.clip(r.tau_raw, -LIMIT_NM, LIMIT_NM))
    s = r.summary()
    assert s["law"] == "he2" and s["gains"]["kv_nm"] == PAPER_TARGET["he"]["he2"]["kv"]
    assert s["influences"]["friction_variation"] == 0
    assert s["l2_4_5_deg"] is None and s["l2_0_5_deg"] == pytest.approx(r.l2_deg(0.0, SHORT))  # clipped to the run


def test_plant_overrides_change_the_plant():
    base = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT)
    heavy = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, plant_overrides={"gravity_nm": [19.0, 1.5]})
    assert heavy.plant["gravity_nm"] == [19.0, 1.5]
    assert base.plant["gravity_nm"] == pytest.approx(preset()["robot_sim_node"]["ros__parameters"]["gravity_nm"])
    assert not np.array_equal(base.q, heavy.q)


# -- influences and seeds --------------------------------------------------------------------

ON = {"q0_dither_counts": 1.0, "friction_variation": 0.05, "torque_noise_frac": 0.01}


def test_plain_runs_are_deterministic_and_ignore_the_seed():
    a = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT, seed=1)
    b = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT, seed=99)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau_applied, b.tau_applied)


def test_seeded_runs_repeat_and_different_seeds_differ():
    a = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT, seed=7, influences=ON)
    b = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT, seed=7, influences=ON)
    c = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT, seed=8, influences=ON)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau_applied, b.tau_applied)
    assert not np.array_equal(a.q, c.q)


@pytest.mark.parametrize("name", sorted(ON))
def test_each_influence_changes_the_run_only_when_on(name):
    plain = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, seed=3)
    off = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, seed=3, influences={name: 0.0})
    on = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, seed=3, influences={name: ON[name]})
    assert np.array_equal(plain.q, off.q) and np.array_equal(plain.tau_applied, off.tau_applied)
    assert not np.array_equal(plain.q, on.q)


def test_influences_do_what_they_say():
    r = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, seed=5, influences=ON)
    q0 = np.array(r.plant["q0_rad"])
    assert np.all(q0 >= 0) and np.all(q0 < 2 * np.pi / CPR) and np.any(q0 > 0)  # inside the zero count
    assert np.all(r.counts[0] == 0)
    f = np.array(r.plant["friction_factors"])
    assert np.all(f != 1.0) and np.all(np.abs(f - 1) < 0.5)
    fr = load_robot("buap_3dof")["friction"]
    assert r.plant["friction"]["viscous_nms_per_rad"] == pytest.approx(list(np.array(fr["viscous_nms_per_rad"]) * f))
    noise = r.tau_applied - r.tau_cmd
    inside = np.abs(r.tau_cmd) < LIMIT_NM * 0.9
    assert np.std(noise[:, 1][inside[:, 1]]) == pytest.approx(ON["torque_noise_frac"] * LIMIT_NM[1], rel=0.3)


def test_switching_one_influence_on_keeps_the_others_draws():
    a = run_experiment("buap_45_45_90", law="pd", duration_s=SHORT, seed=4, influences={"friction_variation": 0.05})
    b = run_experiment(
        "buap_45_45_90",
        law="pd",
        duration_s=SHORT,
        seed=4,
        influences={"friction_variation": 0.05, "torque_noise_frac": 0.01},
    )
    assert a.plant["friction_factors"] == b.plant["friction_factors"]


def test_bad_influences():
    with pytest.raises(ValueError, match="unknown influence"):
        Influences.of({"wind": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        Influences.of({"torque_noise_frac": -0.1})
    with pytest.raises(ValueError, match=r"q0_dither_counts: expected in \[0.0, 1.0\]"):
        Influences(q0_dither_counts=2.0)
    assert not Influences().any and Influences(friction_variation=0.1).any


# -- indices ---------------------------------------------------------------------------------


def test_indices_on_closed_forms():
    T = T_S
    n, four_s = round(5.0 / T), round(4.0 / T)
    e = np.zeros((n, 3))
    e[:four_s] = [3.0, 4.0, 0.0]  # ‖q̃‖ = 5 for 0–4 s
    e[four_s:] = [0.0, 0.0, 1.0]  # 1 for 4–5 s
    assert metrics.l2_deg(e, T, 4.0, 5.0) == pytest.approx(1.0)
    assert metrics.l2_deg(e, T, 0.0, 5.0) == pytest.approx(math.sqrt((25 * 4 + 1) / 5))
    e[-round(0.1 / T) :] = [0.0, 0.0, 2.0]  # the last 0.1 s
    assert list(metrics.steady_error_deg(e, T)) == [0.0, 0.0, 2.0]
    with pytest.raises(ValueError):
        metrics.l2_deg(e, T, 6.0, 7.0)


def test_result_indices_match_the_arrays():
    r = run_experiment("buap_45_45_90", law="he1", duration_s=1.0)
    err = r.target_deg - np.degrees(r.q)
    assert r.l2_deg(0.0, 1.0) == pytest.approx(math.sqrt(np.mean(np.sum(err**2, axis=1))), rel=1e-12)
    assert r.steady_error_deg == pytest.approx(err[-round(0.1 / T_S) :].mean(axis=0))
    with pytest.raises(ValueError):
        _ = r.l2_4_5_deg  # a 1 s run has no 4–5 s window


# -- bags ------------------------------------------------------------------------------------


def test_a_batch_run_writes_a_bag_of_the_graph_topics(tmp_path):
    from rig.bags import open_bag
    from rig.base import contract

    r = run_experiment("buap_45_45_90", law="he1", duration_s=0.05)
    path = r.to_bag(tmp_path / "run")
    bag = open_bag(path)
    assert contract.TRUE_JOINT_STATES in bag.topics and contract.ENCODER_COUNTS in bag.topics
    truth = [m for m in bag.messages([contract.TRUE_JOINT_STATES], decode=True)]
    q = np.array([list(m.data.position) for m in truth])
    assert np.array_equal(q[:-1], r.q) and np.array_equal(q[-1], r.q_final)
    # samples 0 … N on every per-sample topic: the final state's counts are answered, as in lockstep
    counts = {}
    for m in bag.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    status = contract.controller_topic(contract.CONTROLLER_STATUS)
    assert counts.pop(status) == 1
    assert counts.pop("/robot_description") == 1  # the URDF once; /tf with every truth (rig/bags/tf.py)
    assert "/tf" in counts and set(counts.values()) == {r.n_samples + 1}, counts
    last = [m for m in bag.messages([contract.DEFAULT_COMMAND_TOPIC], decode=True)][-1]
    assert np.array_equal(np.array(last.data.data), r.final_sample.tau_cmd)


def test_the_final_sample_is_sensed_and_answered_not_applied():
    """Sample N: the counts of the final state, their estimate and the command; no torque applied."""
    from robot_sim_node.encoder import quantize

    r = run_experiment("buap_45_45_90", law="he1", duration_s=SHORT)
    robot = load_robot("buap_3dof")
    f = r.final_sample
    assert np.array_equal(f.counts, quantize(r.q_final, robot["counts_per_rev"]))
    res = 2 * np.pi / np.asarray(robot["counts_per_rev"])
    assert np.all(np.abs(f.q_est - r.q_final) < res)
    np.testing.assert_allclose(f.qd_est, (f.q_est - r.q_est[-1]) / robot["sample_period_s"], rtol=1e-9, atol=1e-12)
    limit = np.asarray(robot["torque_limit_nm"])
    assert np.array_equal(f.tau_cmd, np.clip(f.tau_raw, -limit, limit))
    assert r.tau_applied.shape == (r.n_samples, 3) and r.counts.shape == (r.n_samples, 3)


def test_calibration_file_loads():
    ov = load_plant_overrides(config_dir() / "calibration" / "buap_3dof.yaml")
    assert ov["robot"] == "buap_3dof" and set(ov["friction"]) == set(load_robot("buap_3dof")["friction"])
    assert ov["friction"]["static_nm"][2] < 3.2  # the elbow's stiction below HE's kp3: HE settles


def test_bad_calibration_file(tmp_path):
    p = tmp_path / "cal.yaml"
    d = yaml.safe_load((config_dir() / "calibration" / "buap_3dof.yaml").read_text())
    d = copy.deepcopy(d)
    d["friction"]["coulomb_nm"] = [1.0, 2.0]
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match=r"friction\.coulomb_nm") as info:
        load_plant_overrides(p)
    assert "\n" not in str(info.value)
