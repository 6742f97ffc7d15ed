"""The kernels (rig/base/jit.py and the modules it lists): compiled (numba) and interpreted runs
of one source give the same bits, the batch engine's loop is the nodes' objects stepped one by
one, and the on-disk cache is keyed on the kernel sources.

The interpreted run is a child interpreter with ``DD_RIG_NO_JIT=1`` (numba is then never
imported); it runs 2 s of a closed loop with every influence on and friction that makes
joints stick, so the stick–slip branches (mode search, crossing location, projection) are
all taken.
"""

from __future__ import annotations

import ast
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rig.base import jit
from rig.engines.batch import run_experiment
from robot_sim_node.encoder import quantize_into

from helpers import BUAP, REPO

INFLUENCES = {"q0_dither_counts": 1.0, "friction_variation": 0.2, "torque_noise_frac": 0.02}

COMPARED = ("q", "qd", "tau_cmd", "tau_applied", "q_final")
CHILD = r"""
import json, sys
import numpy as np
from rig.base import jit
from rig.engines.batch import run_experiment

assert not jit.JIT and "numba" not in sys.modules
out = {}
for config, law in (("buap_45_45_90", "he1"), ("buap_45_45_90", "pd"), ("sanchez_2dof", "psi")):
    r = run_experiment(config, law=law, duration_s=2.0, seed=3, influences=json.loads(sys.argv[1]))
    out[f"{config}/{law}"] = {k: getattr(r, k).tobytes().hex() for k in json.loads(sys.argv[2])}
    out[f"{config}/{law}"]["final_tau_cmd"] = r.final_sample.tau_cmd.tobytes().hex()
print(json.dumps(out))
"""


def test_kernel_is_compiled_here():
    """make installs numba (requirements.txt): the rig runs the compiled kernels."""
    assert jit.JIT, "numba is not importable: the kernels run interpreted (slow)"


@pytest.mark.timeout(600)
def test_compiled_equals_interpreted_bit_for_bit():
    env = dict(os.environ, DD_RIG_NO_JIT="1")
    res = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(INFLUENCES), json.dumps(COMPARED)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    interpreted = json.loads(res.stdout)
    stuck_seen = False
    for key, arrays in interpreted.items():
        config, law = key.split("/")
        r = run_experiment(config, law=law, duration_s=2.0, seed=3, influences=INFLUENCES)
        assert r.final_sample.tau_cmd.tobytes().hex() == arrays.pop("final_tau_cmd"), f"{key}: final command"
        for name, hexbytes in arrays.items():
            assert getattr(r, name).tobytes().hex() == hexbytes, f"{key}: {name} differs"
        stuck_seen |= bool(np.any(r.qd[1:] == 0.0))
    assert stuck_seen, "no joint ever stuck: the stick-slip branches were not exercised"


def test_batch_loop_equals_the_node_objects_stepped_one_by_one():
    """run_loop ≡ Plant.step / BackwardDifference.update / Regulator.command / quantize, bitwise."""
    from controller_node.settings import regulator
    from encoder_node.estimator import BackwardDifference
    from rig.engines.experiment import prepare
    from robot_sim_node.dynamics import build_model
    from robot_sim_node.encoder import quantize
    from robot_sim_node.friction import Friction
    from robot_sim_node.influences import draw
    from robot_sim_node.plant import Plant

    r = run_experiment("buap_45_45_90", law="he2", duration_s=1.0, seed=5, influences=INFLUENCES)
    exp = prepare("buap_45_45_90", "he2", None)
    robot = exp.robot
    draws = draw(5, robot["counts_per_rev"], robot["torque_limit_nm"], **INFLUENCES)
    friction = draws.friction(Friction.from_dict(exp.plant["friction"], exp.plant["friction_scale"]))
    model = build_model(robot)
    model.gravity_nm = np.asarray(exp.plant["gravity_nm"])  # as robot_sim_node applies its gravity_nm
    plant = Plant(
        model,
        friction,
        robot["torque_limit_nm"],
        robot["sample_period_s"],
        exp.plant["substeps"],
        q0_rad=draws.q0_rad,
    )
    est = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])
    reg = regulator(exp.controller, robot)
    for k in range(r.n_samples):
        assert np.array_equal(plant.q, r.q[k]) and np.array_equal(plant.qd, r.qd[k]), f"state differs at k={k}"
        counts = quantize(plant.q, robot["counts_per_rev"])
        assert np.array_equal(counts, r.counts[k])
        q, v = est.update(counts)
        tau, raw = reg.command(q, v)
        assert np.array_equal(tau, r.tau_cmd[k]) and np.array_equal(raw, r.tau_raw[k]), f"command differs at k={k}"
        plant.step(draws.noisy_command(tau))
        assert np.array_equal(plant.tau_applied, r.tau_applied[k])
    assert np.array_equal(plant.q, r.q_final)
    # the final sample: the graph answers the plant's last counts (sensed, never applied)
    counts = quantize(plant.q, robot["counts_per_rev"])
    q, v = est.update(counts)
    tau, raw = reg.command(q, v)
    final = r.final_sample
    assert np.array_equal(final.counts, counts) and np.array_equal(final.q_est, q) and np.array_equal(final.qd_est, v)
    assert np.array_equal(final.tau_cmd, tau) and np.array_equal(final.tau_raw, raw)


def test_quantize_of_non_finite_or_huge_angles_is_zero_in_both_modes():
    """A diverged state (NaN, ±inf, beyond int64) reads count 0, compiled and interpreted alike."""
    from robot_sim_node.encoder import quantize

    q = np.array([math.nan, math.inf, -1e20])
    cpr = np.array(BUAP["counts_per_rev"], dtype=float)
    for fn in {quantize_into, jit.interpreted(quantize_into)}:
        got = np.full(3, 7, dtype=np.int64)
        fn(q, cpr, got)
        assert list(got) == [0, 0, 0]
    assert list(quantize(q, cpr.astype(np.int64))) == [0, 0, 0]


# -- the cache ------------------------------------------------------------------------------


def _project_imports(path: Path) -> set:
    """Top-level modules of this project that ``path`` imports (absolute and relative imports)."""
    tree = ast.parse(path.read_text())
    package = ".".join(path.relative_to(jit.SOURCE_ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.add(base)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.split(".")[0] in jit.KERNEL_PACKAGES}


def test_every_kernel_module_is_hashed_and_takes_constants_only_from_kernel_modules():
    """numba freezes the globals a kernel reads: every project module a kernel module imports must
    itself be in the hash, or a changed constant there could run stale code."""
    sources = jit.kernel_sources()
    names = {".".join(p.relative_to(jit.SOURCE_ROOT).with_suffix("").parts) for p in sources}
    assert {
        "rig.base.jit",
        "robot_sim_node.rigid_body",
        "robot_sim_node.stick_slip",
        "robot_sim_node.friction",
        "robot_sim_node.encoder",
        "encoder_node.estimator",
        "controller_node.laws",
        "rig.base.gravity",
        "rig.base.saturation",
        "rig.base.counter",
        "rig.engines.closed_loop",
    } <= names
    for path in sources:
        imported = _project_imports(path)
        assert imported <= names, f"{path.name} imports non-kernel project modules {sorted(imported - names)}"


def _copy_sources(dst: Path) -> Path:
    for pkg in jit.KERNEL_PACKAGES:
        shutil.copytree(jit.SOURCE_ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_cache_dir_changes_when_any_kernel_source_changes(tmp_path):
    """A changed callee in another module (friction, used inside stick_slip's RK4) names a new
    cache directory; a change outside the kernels does not."""
    root = _copy_sources(tmp_path)
    before = jit.sources_hash(root)
    assert before == jit.sources_hash(jit.SOURCE_ROOT)
    friction = root / "robot_sim_node" / "friction.py"
    friction.write_text(friction.read_text().replace("EXP_UNDERFLOW = 746.0", "EXP_UNDERFLOW = 745.0"))
    changed = jit.sources_hash(root)
    assert changed != before
    node = root / "robot_sim_node" / "node.py"
    node.write_text(node.read_text() + "\n# not a kernel\n")
    assert jit.sources_hash(root) == changed
    gravity = root / "rig" / "base" / "gravity.py"
    gravity.write_text(gravity.read_text() + "\n")
    assert jit.sources_hash(root) != changed


def test_numba_caches_in_the_hash_named_directory(tmp_path):
    """A child interpreter sets NUMBA_CACHE_DIR to <root>/<hash> before numba loads and writes its
    cache there, whatever NUMBA_CACHE_DIR it inherited."""
    child = (
        "import os, numba; from rig.base import jit; from robot_sim_node.encoder import quantize; "
        "quantize([0.1], [4096]); print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"
    )
    env = dict(os.environ, DD_RIG_CACHE_DIR=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "elsewhere"))
    env.pop("DD_RIG_NO_JIT", None)
    out = subprocess.run([sys.executable, "-c", child], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    expected = str(tmp_path / jit.sources_hash())
    assert out.stdout.split() == [expected, expected]
    assert list(Path(expected).rglob("*.nbi")), "numba wrote no cache index there"
    assert not (tmp_path / "elsewhere").exists()
