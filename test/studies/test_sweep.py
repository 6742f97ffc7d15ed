"""rig sweep: spec validation, expansion, process pool vs a Dask LocalCluster, --resume,
diverging and failing runs, the command with its table, plots and bags.

Runs are short (0.25-1 s of simulated time) so the whole file stays well under a minute
on two cores; the one 5 s grid (for the 4-5 s index, the Pareto plot and the bags) has
three runs.
"""

import copy
import json
import math
import re

import numpy as np
import pytest

from controller_node.settings import check
from rig.base.errors import ConfigError
from rig.base.robots import config_dir, read_yaml
from rig.engines.batch import Influences
from rig.engines.experiment import CONTROLLER, PLANT, load_experiment, resolve
from rig.studies import sweep as sw
from rig.studies.sweep import run as sw_run
from robot_sim_node.influences import NAMES

from helpers import REPO

BASE = {
    "experiments": ["buap_45_45_90"],
    "laws": ["he1"],
    "duration_s": 0.25,
    "parameters": {"kv_nm[0]": {"values": [1.0, 3.0]}, "alpha_s_per_deg[0]": {"values": [0.01, 0.02]}},
}


def spec_of(**changes):
    d = json.loads(json.dumps(BASE))
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return sw.load_spec(d)


def strip(rows):
    """A table without the columns that differ between two executions of the same runs."""
    return [{k: v for k, v in r.items() if k not in sw.TIMING_COLUMNS} for r in rows]


def children():
    """Live child processes, less multiprocessing's resource tracker (one per Python process, started
    with the first spawned child, it ends with this process and holds no work)."""
    import psutil

    out = []
    for p in psutil.Process().children(recursive=True):
        try:
            if p.status() != psutil.STATUS_ZOMBIE and "resource_tracker" not in " ".join(p.cmdline()):
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


# -- the spec ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "changes, key, words",
    [
        ({"experiment": ["x"]}, "experiment", "unknown key"),
        ({"experiments": None}, "experiments", "missing"),
        ({"experiments": ["no_such_experiment"]}, "experiments[0]", "no experiment file"),
        ({"laws": ["he4"]}, "laws[0]", "unknown law"),
        ({"targets": [[45.0, 45.0]]}, "targets[0]", "3 angles"),
        ({"targets": [[45.0, 45.0, 170.0]]}, "targets[0]", "outside its travel"),
        ({"duration_s": -1}, "duration_s", "> 0"),
        ({"calibration": "nowhere.yaml"}, "calibration", "no calibration file"),
        ({"influences": {"torque_noise": 0.1}}, "influences.torque_noise", "unknown influence"),
        ({"influences": {"torque_noise_frac": -0.1}}, "influences.torque_noise_frac", "[0.0"),
        ({"seeds": [0, 1]}, "seeds", "every influence off"),
        ({"seeds": {"start": 0}}, "seeds.count", "missing"),
        ({"sample": "sobol"}, "sample", "grid or random"),
        ({"sample": "random"}, "count", "missing"),
        ({"count": 10}, "count", "only for sample: random"),
        ({"parameters": {"kv_nm": {"values": [1.0]}}}, "parameters.kv_nm", "name a joint"),
        ({"parameters": {"kv_nm[3]": {"values": [1.0]}}}, "parameters.kv_nm[3]", "out of range"),
        (
            {"parameters": {"kp_nm_per_deg[0]": {"values": [1.0]}}},
            "parameters.kp_nm_per_deg[0]",
            "not a gain of law he1",
        ),
        ({"parameters": {"lambda": {"values": [1.0]}}}, "parameters.lambda", "unknown parameter"),
        ({"parameters": {"kv_nm[0]": {"values": [-1.0]}}}, "parameters.kv_nm[0].values", ">= 0"),
        ({"parameters": {"kv_nm[0]": {"uniform": [0.0, 1.0]}}}, "parameters.kv_nm[0].uniform", "sample: random"),
        ({"parameters": {"kv_nm[0]": {"logspace": [0.0, 1.0, 3]}}}, "parameters.kv_nm[0].logspace", "> 0"),
        ({"parameters": {"kv_nm[0]": {"linspace": [0.0, 1.0]}}}, "parameters.kv_nm[0].linspace", "[lo, hi, num]"),
        ({"parameters": {"kv_nm[0]": {"values": [1.0], "linspace": [0, 1, 2]}}}, "parameters.kv_nm[0]", "exactly one"),
        ({"parameters": {"friction_scale": {"values": [200.0]}}}, "parameters.friction_scale.values", "[0, 100]"),
        ({"objective": "l2_4_5_deg"}, "objective", "duration_s >= 5"),
        ({"plots": {"heatmap": ["kv_nm[0]", "kp_nm[1]"]}}, "plots.heatmap[1]", "not a varied parameter"),
    ],
)
def test_spec_errors_are_one_line_naming_the_key(changes, key, words):
    with pytest.raises(ConfigError) as info:
        spec_of(**changes)
    text = str(info.value)
    assert "\n" not in text
    assert info.value.key == key, text
    assert words in text, text


def test_spec_error_names_the_file_through_the_cli(tmp_path, capsys):
    from rig.cli import main

    f = tmp_path / "bad.yaml"
    f.write_text("experiments: [buap_45_45_90]\nlaws: [he1]\nparameters:\n  kv_nm[0]: {values: [1.0, 1.0]}\n")
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(f), "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith("rig: error: ") and f"{f}: parameters.kv_nm[0].values: a value is given twice" in err
    assert not (tmp_path / "out").exists()


def test_every_key_of_the_schema_is_documented_and_nothing_else():
    """The spec table of docs/sweeps.md names exactly the keys of :data:`KEYS`."""
    doc = (REPO / "docs" / "sweeps.md").read_text()
    table = doc.split("| key | default | meaning |", 1)[1].split("\n\n", 1)[0]
    documented = set()
    for line in table.splitlines()[2:]:
        documented |= set(re.findall(r"`([a-z_0-9]+)`", line.split("|")[1]))
    assert documented == {k.name for k in sw.KEYS}
    assert all(k.type and k.allowed and k.description for k in sw.KEYS)


def test_the_sweeps_node_parameters_agree_with_the_nodes_checks():
    """What :func:`node_parameter` states is what the experiment loader, the controller's check and the
    influences refuse: the bounds pass, just outside them fails."""
    exp = load_experiment("buap_45_45_90")
    robot = exp.robot
    assert sw.node_parameter(CONTROLLER, "no_such", robot) is None
    assert sw.node_parameter(PLANT, "he1.kv_nm", robot) is None
    for law in sw.node_parameter(CONTROLLER, "law", robot).choices:
        for name in sw.gain_parameters(law).values():
            par = sw.node_parameter(CONTROLLER, name, robot)
            values = {**exp.controller, "law": law}
            assert check({**values, name: [par.lo] * robot["n"]}, robot) is None
            assert ">= 0" in check({**values, name: [par.lo - 0.5] + [par.lo] * (robot["n"] - 1)}, robot)
    target = sw.node_parameter(CONTROLLER, "target_deg", robot)
    assert check({**exp.controller, "target_deg": list(target.hi)}, robot) is None
    assert check({**exp.controller, "target_deg": [target.hi[0] + 1.0, *target.hi[1:]]}, robot)

    raw = read_yaml(resolve("buap_45_45_90"))
    for name in ("substeps", "friction_scale"):
        par = sw.node_parameter(PLANT, name, robot)
        cast = int if par.type == "integer" else float
        for v, ok in ((par.lo, True), (par.hi, True), (par.lo - 1, False), (par.hi + 1, False)):
            data = copy.deepcopy(raw)
            data.setdefault(PLANT, {}).setdefault("ros__parameters", {})[name] = cast(v)
            if ok:
                assert load_experiment(data).plant[name] == v
            else:
                with pytest.raises(ConfigError):
                    load_experiment(data)
    for name in NAMES:
        par = sw.node_parameter(PLANT, name, robot)
        Influences.of({name: par.lo})
        with pytest.raises(ValueError):
            Influences.of({name: par.lo - 0.1})
        if par.hi is None:
            Influences.of({name: 1e3})  # unbounded above: a large size is accepted
        else:
            Influences.of({name: par.hi})
            with pytest.raises(ValueError):
                Influences.of({name: par.hi + 0.1})


# -- expansion -----------------------------------------------------------------------------------


def test_expansion_counts_and_identity():
    spec = spec_of(laws=["he1", "he2"], influences={"torque_noise_frac": 0.002}, seeds=[0, 1, 2])
    runs = sw.expand(spec)
    assert len(runs) == 2 * (1 + 4) * 3  # laws x (baseline + 2x2 grid) x seeds
    assert [r["run_id"] for r in runs] == list(range(len(runs)))
    assert len({r["run_key"] for r in runs}) == len(runs)
    grid = next(r for r in runs if r["point"] == 3 and r["law"] == "he2" and r["seed"] == 0)
    assert grid["controller"]["he2.kv_nm"][0] == 3.0 and grid["controller"]["he2.alpha_s_per_deg"][0] == 0.02
    file_gains = load_experiment("buap_45_45_90").controller
    assert grid["controller"]["he2.kv_nm"][1:] == file_gains["he2.kv_nm"][1:]  # the file's other joints
    base = next(r for r in runs if r["point"] == -1 and r["law"] == "he1")
    assert base["values"] == {} and base["controller"]["he1.kv_nm"] == file_gains["he1.kv_nm"]
    assert base["controller"]["he1.kv_nm"] != grid["controller"]["he2.kv_nm"]
    assert [r["run_key"] for r in sw.expand(spec)] == [r["run_key"] for r in runs]  # stable


def test_random_points_are_seeded_and_a_larger_count_keeps_the_first():
    params = {
        "kv_nm[0]": {"loguniform": [0.1, 30.0]},
        "kp_nm[1]": {"uniform": [20.0, 50.0]},
        "alpha_s_per_deg[0]": {"values": [0.01, 0.02]},
    }
    a = sw.points(spec_of(sample="random", count=20, seed=7, parameters=params))
    b = sw.points(spec_of(sample="random", count=50, seed=7, parameters=params))
    c = sw.points(spec_of(sample="random", count=20, seed=8, parameters=params))
    assert a == b[:20] and a != c
    assert all(0.1 <= p["kv_nm[0]"] <= 30 and 20 <= p["kp_nm[1]"] <= 50 for p in b)
    assert {p["alpha_s_per_deg[0]"] for p in b} == {0.01, 0.02}


# -- the same table on every executor ---------------------------------------------------------------


def test_local_dask_cluster_gives_the_same_table_as_the_process_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = spec_of()
    before = {p.pid for p in children()}
    pool = sw.sweep(spec, tmp_path / "pool", workers=2, progress=False)
    assert len(pool.rows) == 5 and pool.ran == 5
    assert {p.pid for p in children()} <= before  # the pool's processes are gone

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        dask = sw.sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
        workers = {r["worker"] for r in dask.rows}
    finally:
        cluster.close()
    assert {p.pid for p in children()} <= before  # and so are the cluster's
    assert dask.ran == 5 and dask.pool.startswith("Dask cluster")
    assert strip(dask.rows) == strip(pool.rows)
    assert strip(sw.read_table(tmp_path / "dask" / sw.RESULTS)) == strip(pool.rows)
    assert all(r["status"] == "ok" for r in pool.rows)
    assert all(w.split(":")[1] != str(__import__("os").getpid()) for w in workers)  # ran on the workers

    inline = sw.sweep(spec, tmp_path / "inline", workers=0, progress=False)
    assert strip(inline.rows) == strip(pool.rows)


# -- --resume --------------------------------------------------------------------------------------


def test_resume_runs_nothing_twice(tmp_path, monkeypatch):
    spec = spec_of()
    out = tmp_path / "out"
    calls = []
    real = sw_run.run_one

    def counting(run):
        calls.append(run["run_key"])
        return real(run)

    monkeypatch.setattr(sw_run, "run_one", counting)
    first = sw.sweep(spec, out, workers=0, limit=2, progress=False)
    assert first.ran == 2 and len(first.rows) == 2 and len(calls) == 2
    with pytest.raises(RuntimeError, match="--resume"):
        sw.sweep(spec, out, workers=0, progress=False)
    second = sw.sweep(spec, out, workers=0, resume=True, progress=False)
    assert second.ran == 3 and second.skipped == 2
    assert len(calls) == 5 and len(set(calls)) == 5
    assert [r["run_id"] for r in second.rows] == list(range(5))
    assert strip(second.rows[:2]) == strip(first.rows) and [r["wall_s"] for r in second.rows[:2]] == [
        r["wall_s"] for r in first.rows
    ]  # kept, not re-run
    third = sw.sweep(spec, out, workers=0, resume=True, progress=False)
    assert third.ran == 0 and len(calls) == 5 and len(third.rows) == 5

    # A grown grid: only the new points run, and the old rows keep their values.
    bigger = spec_of(
        parameters={"kv_nm[0]": {"values": [1.0, 3.0, 9.0]}, "alpha_s_per_deg[0]": {"values": [0.01, 0.02]}}
    )
    fourth = sw.sweep(bigger, out, workers=0, resume=True, progress=False)
    assert fourth.ran == 2 and len(calls) == 7 and len(fourth.rows) == 7
    assert {r["kv_nm[0]"] for r in fourth.rows[-2:]} | {r["kv_nm[0]"] for r in fourth.rows} >= {9.0}


def test_resume_after_a_crash_keeps_the_flushed_rows(tmp_path, monkeypatch):
    spec = spec_of()
    out = tmp_path / "out"
    n = {"calls": 0}
    real = sw_run.run_one

    def crashing(run):
        n["calls"] += 1
        if n["calls"] == 4:
            raise KeyboardInterrupt
        return real(run)

    monkeypatch.setattr(sw_run, "run_one", crashing)
    got = sw.sweep(spec, out, workers=0, chunk=1, progress=False)
    assert got.interrupted and len(got.rows) == 3
    monkeypatch.setattr(sw_run, "run_one", real)
    rest = sw.sweep(spec, out, workers=0, resume=True, progress=False)
    assert rest.ran == 2 and len(rest.rows) == 5 and len({r["run_key"] for r in rest.rows}) == 5


def test_a_lost_worker_stops_the_sweep_and_resume_finishes_it(tmp_path, monkeypatch):
    import os

    spec = spec_of()
    out = tmp_path / "out"
    real = sw_run.run_one

    def dying(run):
        if run["point"] == 2:
            os._exit(1)  # the worker process dies (the pool's workers fork from this process)
        return real(run)

    monkeypatch.setattr(sw_run, "run_one", dying)
    before = {p.pid for p in children()}
    with pytest.raises(RuntimeError) as info:
        sw.sweep(spec, out, workers=1, chunk=1, progress=False)
    assert {p.pid for p in children()} <= before  # the broken pool was shut down
    assert not (out / sw.table.PARTS).exists()  # and its rows merged into the table
    text = str(info.value)
    assert "\n" not in text and "BrokenProcessPool" in text and "--resume continues" in text
    kept = sw.read_table(out)
    assert 1 <= len(kept) <= 3 and all(r["point"] != 2 for r in kept)
    monkeypatch.setattr(sw_run, "run_one", real)
    rest = sw.sweep(spec, out, workers=1, resume=True, progress=False)
    assert rest.ran == 5 - len(kept) and len(rest.rows) == 5


# -- runs that go wrong --------------------------------------------------------------------------


def test_a_diverging_run_is_recorded_with_its_status(tmp_path):
    # No damping and no friction, target near the base's travel limit: the ZOH pumps energy in
    # and the base swings out of its [-180, 180] deg travel; with friction it settles.
    spec = sw.load_spec(
        {
            "experiments": ["buap_45_45_90"],
            "laws": ["he1"],
            "targets": [[170.0, 0.0, 0.0]],
            "duration_s": 1.0,
            "calibration": "none",
            "baseline": False,
            "parameters": {"friction_scale": {"values": [0.0, 1.0]}, "kv_nm[0]": {"values": [0.0]}},
        }
    )
    got = sw.sweep(spec, tmp_path / "out", workers=0, progress=False)
    rows = {r["friction_scale"]: r for r in sw.read_table(tmp_path / "out")}
    assert len(rows) == 2
    bad, good = rows[0.0], rows[1.0]
    assert bad["status"] == "diverged" and "base left its travel [-180, 180] deg" in bad["message"]
    assert bad["l2_0_5_deg"] is not None and math.isfinite(bad["l2_0_5_deg"])
    assert good["status"] == "ok" and good["message"] is None
    stats = sw.point_stats(got.rows, spec)
    ranked = sw.best(stats, "l2_0_5_deg", 5)
    assert [s["values"]["friction_scale"] for g in ranked.values() for s in g["best"]] == [1.0]


def test_nan_and_engine_errors_are_rows_not_gaps(tmp_path, monkeypatch):
    from rig.engines.batch import run_experiment

    r = run_experiment("buap_45_45_90", duration_s=0.05)
    robot = __import__("rig.base.robots", fromlist=["load_robot"]).load_robot("buap_3dof")
    assert sw.measure(r, robot)["status"] == "ok"
    r.q[7:, 1] = np.nan
    m = sw.measure(r, robot)
    assert m["status"] == "nan" and "t = 0.0175 s" in m["message"] and m["l2_0_5_deg"] is None

    real = sw_run.result_of

    def failing(run):
        if run["values"].get("kv_nm[0]") == 3.0:
            raise np.linalg.LinAlgError("Singular matrix")
        return real(run)

    monkeypatch.setattr(sw_run, "result_of", failing)
    got = sw.sweep(spec_of(), tmp_path / "out", workers=0, progress=False)
    status = [(r["point"], r["status"]) for r in got.rows]
    assert status == [(-1, "ok"), (0, "ok"), (1, "ok"), (2, "error"), (3, "error")]
    assert got.rows[3]["message"] == "LinAlgError: Singular matrix"


# -- the command -----------------------------------------------------------------------------------


def test_the_command_writes_table_csv_plots_and_bags(tmp_path, capsys):
    from rig.analysis import analyze
    from rig.cli import main

    spec = tmp_path / "he1.yaml"
    spec.write_text(
        "experiments: [buap_45_45_90]\nlaws: [he1]\nduration_s: 5.0\nbest: 2\n"
        "parameters:\n  kv_nm[0]: {values: [1.0, 5.0]}\n"
    )
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--csv", "--plots", "--save-bags", "best:1"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "3 runs in the spec; 3 run now on process pool of 2" in text
    assert "baseline he1" in text and re.search(r" 1\.[ *]he1", text) and re.search(r" 2\.[ *]he1", text)
    assert re.search(r"\d of 2 he1 points \(\*\) beat its baseline", text)
    rows = sw.read_table(out / sw.RESULTS)
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)
    assert all(r["l2_4_5_deg"] is not None for r in rows)
    calibrated = read_yaml(config_dir() / "calibration" / "buap_3dof.yaml")["fit"]["validation_45_45_90"]
    assert abs(rows[0]["l2_0_5_deg"] - calibrated["he1"]["l2_0_5_deg"]) < 0.05  # the calibrated baseline
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["run_id", "run_key", "point", "experiment", "law", "seed"] and "kv_nm[0]" in header
    assert (out / "pareto.png").stat().st_size > 0
    assert not (out / "heatmap_l2_0_5_deg.png").exists()  # one varied parameter: no heatmap
    bags = list((out / "bags").iterdir())
    assert len(bags) == 1
    best = min((r for r in rows if r["point"] >= 0), key=lambda r: r["l2_0_5_deg"])
    assert bags[0].name == f"best1_buap_45_45_90_he1_p{best['point']}_s0"
    got = analyze(bags[0], rule="riemann")  # what `rig analyze` reads from the bag
    assert got["law"] == "he1" and got["target_deg"] == load_experiment("buap_45_45_90").controller["target_deg"]
    assert abs(got["l2_deg"] - best["l2_0_5_deg"]) < 0.05
