"""rig/base/kernel.py: compiled (numba) and interpreted runs of one source give the same bits,
and the batch engine's loop is the nodes' objects stepped one by one.

The interpreted run is a child interpreter with ``DD_RIG_NO_JIT=1`` (the kernel then never
imports numba); it runs 2 s of a closed loop with every influence on and friction that
makes joints stick, so the stick–slip branches (mode search, crossing location, projection)
are all taken.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rig.base import kernel
from rig.engines.batch import run_experiment

REPO = Path(__file__).resolve().parent.parent
INFLUENCES = {"q0_dither_counts": 1.0, "friction_variation": 0.2, "torque_noise_frac": 0.02}

CHILD = r"""
import json, sys
import numpy as np
from rig.base import kernel
from rig.engines.batch import run_experiment
assert not kernel.JIT
out = {}
for config, law in (("buap_45_45_90", "he1"), ("buap_45_45_90", "pd"), ("sanchez_2dof", "psi")):
    r = run_experiment(config, law=law, duration_s=2.0, seed=3, influences=json.loads(sys.argv[1]))
    out[f"{config}/{law}"] = {k: getattr(r, k).tobytes().hex() for k in ("q", "qd", "tau_cmd", "tau_applied")}
print(json.dumps(out))
"""


def test_kernel_is_compiled_here():
    """make installs numba (requirements.txt): the rig runs the compiled kernel."""
    assert kernel.JIT, "numba is not importable: the kernel runs interpreted (slow)"


@pytest.mark.timeout(600)
def test_compiled_equals_interpreted_bit_for_bit():
    env = dict(os.environ, DD_RIG_NO_JIT="1")
    res = subprocess.run([sys.executable, "-c", CHILD, json.dumps(INFLUENCES)], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=540)
    assert res.returncode == 0, res.stderr[-2000:]
    interpreted = json.loads(res.stdout)
    stuck_seen = False
    for key, arrays in interpreted.items():
        config, law = key.split("/")
        r = run_experiment(config, law=law, duration_s=2.0, seed=3, influences=INFLUENCES)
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
    plant = Plant(build_model(robot), draws.friction(Friction.from_dict(exp.plant["friction"], exp.plant["friction_scale"])),
                  robot["torque_limit_nm"], robot["sample_period_s"], exp.plant["substeps"], q0_rad=draws.q0_rad)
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


def test_quantize_kernel_equals_numpy_form():
    from robot_sim_node.encoder import quantize

    rng = np.random.default_rng(1)
    cpr = np.array([2_621_440, 4_096_000, 4_096_000])
    for scale in (1e-6, 1.0, 1e3, 1e4):
        for _ in range(200):
            q = rng.normal(scale=scale, size=3)
            got = np.empty(3, dtype=np.int64)
            kernel.quantize(q, cpr.astype(np.float64), got)
            assert np.array_equal(got, quantize(q, cpr))


def test_quantize_of_non_finite_or_huge_angles_is_zero_in_both_modes():
    """A diverged state (NaN, ±inf, beyond int64) reads count 0, compiled and interpreted alike."""
    from robot_sim_node.encoder import quantize

    q = np.array([math.nan, math.inf, -1e20])
    cpr = np.array([2_621_440.0, 4_096_000.0, 4_096_000.0])
    fns = [kernel.quantize] + ([kernel.quantize.py_func] if kernel.JIT else [])
    for fn in fns:
        got = np.full(3, 7, dtype=np.int64)
        fn(q, cpr, got)
        assert list(got) == [0, 0, 0]
    assert list(quantize(q, cpr.astype(np.int64))) == [0, 0, 0]
