"""The readings of paper 003's gains (rig reproduce --reading) and the calibrated rig as the default
plant (the robot file, the experiment files, --calibration none for the MODEL plant)."""

import argparse
import json

import numpy as np
import pytest

from rig.base.robots import config_dir, load_robot, read_yaml
from rig.cli import reproduce as reproduce_cli
from rig.cli import run as run_cli
from rig.engines.batch import run_experiment
from rig.engines.calibration import calibration_for, stored_calibration
from rig.engines.experiment import load_experiment, load_plant_overrides
from rig.engines.launcher import RunSettings
from rig.studies import reproduce

from helpers import TERNEUS

T1, T2 = (t["q_d_deg"] for t in TERNEUS["targets"])
LAWS = ("he1", "he2", "he3", "pd")
CAL = stored_calibration("buap_3dof")


def rig(argv, capsys):
    parser = argparse.ArgumentParser(prog="rig")
    sub = parser.add_subparsers(dest="command")
    reproduce_cli.register(sub)
    run_cli.register(sub)
    args = parser.parse_args(argv)
    code = args.func(args) if hasattr(args, "func") and argv[0] == "reproduce" else None
    out = capsys.readouterr()
    return code, out.out, out.err, args


def table_vi(target, law):
    return next(t for t in TERNEUS["targets"] if t["q_d_deg"] == target)["results"][law]["l2_0_5_deg"]


# -- the readings ----------------------------------------------------------------------------


def test_corrected_reading_meets_the_orderings_on_both_targets(capsys):
    code, out, _, _ = rig(
        ["reproduce", "--paper", "terneus", "--reading", "corrected", "--runs", "1", "--json"], capsys
    )
    assert code == 0
    rows = json.loads(out)
    assert len(rows) == 8 and {r["reading"] for r in rows} == {"corrected"}
    for target in (T1, T2):
        by = {r["law"]: r for r in rows if r["target_deg"] == target}
        l2 = {law: by[law]["l2_0_5_deg"] for law in LAWS}
        assert abs(l2["he1"] - l2["he2"]) / min(l2["he1"], l2["he2"]) <= 0.05, target
        assert max(l2["he1"], l2["he2"]) < l2["he3"] < l2["pd"], target
        for law in ("he1", "he2", "he3"):
            assert by[law]["l2_4_5_deg"] <= 0.1 * by["pd"]["l2_4_5_deg"], (target, law)
        # Table VI within 10 %, but HE3 on [135, 70, 110] (docs/reproduction.md: out of reach, +13 %)
        for law in LAWS:
            rel = abs(l2[law] / table_vi(target, law) - 1)
            assert rel <= (0.15 if (target, law) == (T2, "he3") else 0.10), (target, law, rel)
    for ok, text in reproduce.checks(rows):
        assert ok or text.startswith("[135,70,110]: every HE and PD L2 0-5 s within 10% of Table VI"), text


def test_both_readings_side_by_side_with_the_corrected_values(capsys):
    code, out, _, _ = rig(["reproduce", "--paper", "terneus", "--reading", "both", "--runs", "1", "--json"], capsys)
    assert code == 0
    rows = json.loads(out)
    assert [r["reading"] for r in rows] == ["printed", "corrected"] * 8
    printed, corrected = load_experiment("buap_135_70_110"), load_experiment("buap_135_70_110_corrected")
    for a, b in zip(rows[::2], rows[1::2]):
        assert (a["target_deg"], a["law"]) == (b["target_deg"], b["law"]) and a["corrected"] == []
        if not b["corrected"]:
            assert a["l2_0_5_deg"] == b["l2_0_5_deg"]  # nothing corrected: the same runs
        for c in b["corrected"]:
            assert b["target_deg"] == T2 and c["printed"] == printed.controller[c["parameter"]][c["index"]]
            assert c["value"] == corrected.controller[c["parameter"]][c["index"]] != c["printed"]
    changed = {(r["law"], c["parameter"]) for r in rows for c in r["corrected"]}
    assert changed == {("he2", "he2.kv_nm"), ("pd", "pd.kv_nms_per_deg")}


def test_the_table_marks_every_corrected_value(capsys):
    code, out, _, _ = rig(["reproduce", "--paper", "terneus", "--reading", "both", "--runs", "1", "--quiet"], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("reading")
    assert sum(line.startswith("corrected*") for line in lines) == 2  # HE2 and PD on [135, 70, 110]
    assert any(line.startswith("* he2 [135,70,110]") and "(printed 50)" in line for line in lines)
    assert any(line.startswith("** pd [135,70,110]") and "(printed 4)" in line for line in lines)
    assert "[PASS] (corrected) [135,70,110]: HE1 ~ HE2" in out and "[FAIL] (printed) [135,70,110]: HE1 ~ HE2" in out


def test_the_printed_reading_stays_reproducible():
    """The printed rows are runs of the printed file (Tables IV, V as papers.yaml has them), seed for seed."""
    exp = load_experiment("buap_135_70_110")
    paper = TERNEUS["targets"][1]
    assert exp.controller["he2.kv_nm"] == paper["he"]["he2"]["kv"]
    assert exp.controller["pd.kv_nms_per_deg"] == paper["pd"]["kv_nms_per_deg"]
    rows, _, _ = reproduce.reproduce(["terneus"], 2, seed=7, influences=reproduce.DEFAULT_INFLUENCES)
    overrides, _ = calibration_for("buap_3dof", "auto")
    for row in rows[4:]:
        runs = [
            run_experiment(
                exp, law=row["law"], seed=7 + i, influences=reproduce.DEFAULT_INFLUENCES, plant_overrides=overrides
            )
            for i in range(2)
        ]
        assert row["reading"] == "printed" and row["l2_0_5_deg"] == np.mean([r.l2_0_5_deg for r in runs])
    by = {r["law"]: r for r in rows[4:]}
    assert by["he2"]["l2_0_5_deg"] > 1.5 * table_vi(T2, "he2")  # the printed kv1 = 50 N m caps the base


def test_reading_config():
    assert reproduce.reading_config("buap_135_70_110", "corrected") == "buap_135_70_110_corrected"
    assert reproduce.reading_config("buap_135_70_110", "printed") == "buap_135_70_110"
    assert reproduce.reading_config("buap_45_45_90", "corrected") == "buap_45_45_90"  # nothing to correct


# -- the calibrated rig by default -----------------------------------------------------------


def test_the_robot_file_and_the_presets_are_the_calibration():
    cal = load_plant_overrides(CAL)
    assert load_robot("buap_3dof")["friction"] == cal["friction"]
    for name in ("buap_45_45_90", "buap_135_70_110", "buap_135_70_110_corrected"):
        assert load_experiment(name).plant["gravity_nm"] == cal["gravity_nm"], name


def test_calibration_none_is_the_uncalibrated_model_plant():
    section = read_yaml(CAL)["uncalibrated"]
    robot = load_robot("buap_3dof")
    overrides, path = calibration_for("buap_3dof", "none")
    assert path is None and overrides["friction"] == {k: [float(v) for v in x] for k, x in section["friction"].items()}
    assert overrides["gravity_nm"] == robot["nominal_gravity_nm"] and section["gravity_nm"] is None
    assert calibration_for("sanchez_2dof", "none") == (None, None)  # no calibration: its plant as it is
    plain = run_experiment("buap_45_45_90", law="he1", duration_s=1.0)
    auto = run_experiment(
        "buap_45_45_90", law="he1", duration_s=1.0, plant_overrides=calibration_for("buap_3dof", "auto")[0]
    )
    model = run_experiment("buap_45_45_90", law="he1", duration_s=1.0, plant_overrides=overrides)
    assert np.array_equal(plain.q, auto.q) and not np.array_equal(plain.q, model.q)


def test_rig_run_defaults_to_the_calibrated_rig(capsys):
    *_, args = rig(["run"], capsys)
    assert args.calibration == "auto" == RunSettings(config="buap_45_45_90").calibration


def test_make_run_is_within_3_pct_of_table_vi():
    """What `make run` (HE1 on [45, 45, 90]) shows, on the batch engine: L2 within 3 % of Table VI,
    every final error below 1 deg."""
    r = run_experiment(config_dir() / "buap_45_45_90.yaml", law="he1")
    assert r.l2_0_5_deg == pytest.approx(table_vi(T1, "he1"), rel=0.03)
    assert np.all(np.abs(r.target_deg - np.degrees(r.q_final)) < 1.0)


def test_an_experiment_file_runs_under_either_reading():
    """rig run takes either reading's experiment file (here in its batch mode: no ROS)."""
    from rig.engines.launcher import execute, resolve_run

    final = {}
    for name in ("buap_135_70_110", "buap_135_70_110_corrected"):
        run = resolve_run(RunSettings(config=name, law="he2", mode="batch", record=False))
        final[name] = execute(run)["final_error_deg"]
    assert abs(final["buap_135_70_110"][0]) > 30  # the printed kv1 = 50 N m: the base far short
    assert all(abs(e) < 1.0 for e in final["buap_135_70_110_corrected"])
