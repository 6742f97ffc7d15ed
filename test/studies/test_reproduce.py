"""rig reproduce and rig calibrate: rows, orderings, seeds, the stored calibration, papers.yaml."""

import argparse
import json

import numpy as np
import pytest
import yaml

from controller_node.laws import LAWS
from rig.base.robots import config_dir
from rig.cli import calibrate as calibrate_cli
from rig.cli import reproduce as reproduce_cli
from rig.engines.batch import run_experiment
from rig.engines.experiment import load_experiment, load_plant_overrides
from rig.studies import calibrate, reproduce
from rig.studies.papers import PACKAGED, load_papers, papers_path

from helpers import REPO, TERNEUS


def rig(argv, capsys):
    """Run a subcommand through its own register() (as rig.cli does); returns (code, stdout, stderr)."""
    parser = argparse.ArgumentParser(prog="rig")
    sub = parser.add_subparsers(dest="command")
    reproduce_cli.register(sub)
    calibrate_cli.register(sub)
    args = parser.parse_args(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


# -- rig reproduce -----------------------------------------------------------------------------


def test_sanchez_json_rows_and_psi_better_than_pd(capsys):
    code, out, err = rig(["reproduce", "--paper", "sanchez", "--runs", "2", "--json"], capsys)
    assert code == 0
    rows = json.loads(out)
    assert [r["law"] for r in rows] == ["pd", "psi"]
    for r in rows:
        assert set(reproduce.ROW_KEYS) <= set(r)
        assert r["paper"] == "sanchez" and r["target_deg"] == [90.0, 60.0] and r["runs"] == 2
        assert r["spread_pct"] > 0  # the default influences are on
    pd, psi = rows
    assert (pd["paper_l2_0_5_deg"], psi["paper_l2_0_5_deg"]) == (0.266, 0.213)
    improvement = 100 * (1 - psi["l2_0_5_deg"] / pd["l2_0_5_deg"])
    assert 15 <= improvement <= 30  # the band (paper: 21.6 %)
    assert "reproduce:" in err  # progress (a line per row when not a terminal)


def test_terneus_one_run_orderings_and_fidelity(capsys):
    code, out, _ = rig(["reproduce", "--paper", "terneus", "--runs", "1", "--json", "--quiet"], capsys)
    assert code == 0
    rows = json.loads(out)
    assert len(rows) == 8
    by = {(tuple(r["target_deg"]), r["law"]): r for r in rows}
    t1, t2 = (tuple(t["q_d_deg"]) for t in TERNEUS["targets"])
    l2 = {law: by[(t1, law)]["l2_0_5_deg"] for law in ("he1", "he2", "he3", "pd")}
    assert abs(l2["he1"] - l2["he2"]) / l2["he1"] < 0.05 and max(l2["he1"], l2["he2"]) < l2["he3"] < l2["pd"]
    for law in ("he1", "he2", "he3"):
        assert abs(by[(t1, law)]["l2_0_5_deg"] / by[(t1, law)]["paper_l2_0_5_deg"] - 1) <= 0.15
        assert by[(t1, law)]["l2_4_5_deg"] <= 0.1 * by[(t1, "pd")]["l2_4_5_deg"]
    pd = by[(t1, "pd")]
    assert np.allclose(pd["steady_error_deg"], pd["paper_steady_error_deg"], rtol=0.10)
    # [135, 70, 110]: HE1 < HE3 < PD holds; HE2 does not (its printed kv1 = 50 N m caps the base's
    # speed: docs/reproduction.md) and neither does its stationary index.
    l2 = {law: by[(t2, law)]["l2_0_5_deg"] for law in ("he1", "he2", "he3", "pd")}
    assert l2["he1"] < l2["he3"] < l2["pd"] and l2["he2"] > l2["he3"]
    for law in ("he1", "he3"):
        assert by[(t2, law)]["l2_4_5_deg"] <= 0.1 * by[(t2, "pd")]["l2_4_5_deg"]


def test_table_prints_side_by_side_with_checks(capsys):
    code, out, _ = rig(["reproduce", "--paper", "sanchez", "--runs", "1", "--no-influences", "--quiet"], capsys)
    assert code == 0
    assert "paper" in out.splitlines()[0] and "sanchez" in out
    assert "[PASS] 2-DOF: psi better than PD by 15-30%" in out
    assert "influences: none (deterministic)" in out


def test_seeds_repeat_and_differ():
    kw = dict(influences=reproduce.DEFAULT_INFLUENCES, calibration="none")
    a, _, _ = reproduce.reproduce(["sanchez"], 2, seed=3, **kw)
    b, _, _ = reproduce.reproduce(["sanchez"], 2, seed=3, **kw)
    c, _, _ = reproduce.reproduce(["sanchez"], 2, seed=4, **kw)
    assert a == b
    assert [r["l2_0_5_deg"] for r in a] != [r["l2_0_5_deg"] for r in c]
    plain, _, _ = reproduce.reproduce(["sanchez"], 2, seed=3, influences={})
    assert all(r["spread_pct"] == 0.0 for r in plain)


def test_plots(tmp_path, capsys):
    code, _, _ = rig(
        ["reproduce", "--paper", "sanchez", "--runs", "1", "--quiet", "--json", "--plots", str(tmp_path)], capsys
    )
    assert code == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "sanchez_2dof_pd.png" in names and "sanchez_2dof_psi.png" in names and "sanchez_90_60_l2.png" in names


def test_bad_arguments(capsys):
    assert rig(["reproduce", "--runs", "0"], capsys)[0] == 2
    code, _, err = rig(["reproduce", "--torque-noise", "-1", "--paper", "sanchez"], capsys)
    assert code == 2 and err.count("\n") == 1
    code, _, err = rig(["reproduce", "--duration", "0", "--paper", "sanchez"], capsys)
    assert code == 2 and "--duration" in err and err.count("\n") == 1


def test_checks_can_fail():
    rows = [
        {"paper": "sanchez", "law": "pd", "target_deg": [1.0, 1.0], "l2_0_5_deg": 10.0},
        {"paper": "sanchez", "law": "psi", "target_deg": [1.0, 1.0], "l2_0_5_deg": 9.5},
    ]
    [(ok, text)] = reproduce.checks(rows)
    assert not ok and "5.0%" in text
    rows[1]["l2_0_5_deg"] = 8.0
    assert reproduce.checks(rows)[0][0]


# -- calibration -------------------------------------------------------------------------------

CAL = config_dir() / "calibration" / "buap_3dof.yaml"


def test_calibration_reproduces_its_stored_prediction():
    doc = yaml.safe_load(CAL.read_text())
    stored = doc["fit"]["stored_prediction"]
    ov = load_plant_overrides(CAL)
    r = run_experiment(stored["config"], law=stored["law"], plant_overrides=ov, substeps=stored["substeps"])
    assert list(r.steady_error_deg) == pytest.approx(stored["steady_error_deg"], abs=1e-9)
    assert r.l2_0_5_deg == pytest.approx(stored["l2_0_5_deg"], abs=1e-9)
    # and the stored residuals are those of the stored prediction against the paper (within 10 %)
    paper = doc["fit"]["pd_45_45_90"]["paper_steady_error_deg"]
    assert all(abs(s / p - 1) < 0.10 for s, p in zip(stored["steady_error_deg"], paper))
    assert doc["robot"] == "buap_3dof" and doc["reading"] in calibrate.READINGS


def test_calibration_parameters_within_their_bounds():
    doc = yaml.safe_load(CAL.read_text())
    reading = doc["reading"]
    x = list(doc["fit"]["free_parameters"].values())
    lo, hi = calibrate.bounds(reading)
    assert all(l <= v <= h for v, l, h in zip(x, lo, hi))
    ov = calibrate.plant_overrides(reading, x, load_experiment("buap_45_45_90").plant["friction"])
    stored = load_plant_overrides(CAL)
    assert ov["friction"] == stored["friction"] and ov["gravity_nm"] == stored["gravity_nm"]


def test_static_rest_is_coulomb_over_kp_without_gravity_mismatch():
    exp = load_experiment("buap_135_70_110").with_controller(law="pd")
    fr = {"coulomb_nm": [0.9, 4.6, 0.3]}
    e = calibrate.static_rest_error(exp, {"friction": fr, "gravity_nm": None}, [10.0, 10.0, 10.0])
    assert e == pytest.approx([10.0, 10.0, 10.0])  # kp = [0.09, 0.46, 0.03] N m/deg
    heavier = calibrate.static_rest_error(exp, {"friction": fr, "gravity_nm": [5.0, 0.2]}, [10.0, 10.0, 10.0])
    assert heavier[1] > 10.0 and heavier[0] == pytest.approx(10.0)  # under-compensated gravity adds error


def test_calibration_residuals_at_the_stored_parameters():
    doc = yaml.safe_load(CAL.read_text())
    prob = calibrate.Problem(doc["reading"], doc["fit"]["target2_weight"])
    x = list(doc["fit"]["free_parameters"].values())
    _, r1, _, r2 = prob.parts(x)
    assert [100 * v for v in r1] == pytest.approx(doc["fit"]["pd_45_45_90"]["residual_pct"], abs=1e-6)
    assert [100 * v for v in r2] == pytest.approx(doc["fit"]["pd_135_70_110_static"]["residual_pct"], abs=1e-6)


# -- papers.yaml ---------------------------------------------------------------------------------


def test_packaged_papers_copy_is_current():
    shared = REPO.parent / "shared" / "reference" / "papers.yaml"
    if shared.is_file():
        assert papers_path() == shared
        assert yaml.safe_load(shared.read_text()) == yaml.safe_load(PACKAGED.read_text())
    p = load_papers(PACKAGED)
    for target in p["terneus_hyperbolic_family"]["targets"]:
        assert target["results"] and set(target["results"]) <= set(LAWS)
        assert all(isinstance(r["l2_0_5_deg"], float) for r in target["results"].values())
