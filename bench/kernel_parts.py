"""What one piece of the compiled kernels costs (docs/performance.md, "What changed").

    .venv/bin/python bench/kernel_parts.py            # ns per dynamics evaluation, RK4 step, plant step; ms per 5 s run
    .venv/bin/python bench/kernel_parts.py --count    # kernel calls per sample of a 5 s HE1 run (interpreted kernels)

Each piece is timed alone inside a compiled loop (no Python between calls), on the
BUAP arm's constants with viscous friction; best of 3. ``--count`` re-runs itself with
``DD_RIG_NO_JIT=1`` and wraps the kernels' functions (robot_sim_node.rigid_body and
robot_sim_node.stick_slip) with counters. Not a test.
"""

from __future__ import annotations

import collections
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

#: The counted functions; each is replaced where it is called from (its own module and stick_slip).
COUNTED = (
    "forward_dynamics",
    "constrained_dynamics",
    "mass_and_bias",
    "_solve_free",
    "_rk4",
    "_locate_crossing",
    "_project",
    "_mode",
    "_substep",
)


def count() -> dict:
    from rig.base.jit import JIT
    from rig.engines.batch import run_experiment
    from robot_sim_node import rigid_body, stick_slip

    assert not JIT
    calls = collections.Counter()
    for name in COUNTED:
        home = rigid_body if hasattr(rigid_body, name) else stick_slip
        fn = getattr(home, name)

        def wrapped(*a, _fn=fn, _name=name):
            calls[_name] += 1
            return _fn(*a)

        for module in {home, stick_slip}:
            if hasattr(module, name):
                setattr(module, name, wrapped)
    r = run_experiment("buap_45_45_90", duration_s=5.0)
    return {k: round(v / r.n_samples, 2) for k, v in sorted(calls.items())}


def timings() -> dict:
    import numba
    import numpy as np

    from rig.base.robots import load_robot
    from rig.engines.batch import run_experiment
    from robot_sim_node.dynamics import build_model
    from robot_sim_node.friction import FrictionRow
    from robot_sim_node.rigid_body import forward_dynamics
    from robot_sim_node.stick_slip import ROWS, _rk4, plant_step

    c = build_model(load_robot("buap_3dof")).kernel_constants()
    fr = np.zeros((len(FrictionRow), 3))
    fr[FrictionRow.FV], fr[FrictionRow.VS] = [6.84, 15.53, 0.81], 0.01
    rng = np.random.default_rng(0)
    Q, V, U = (rng.uniform(-2, 2, (100_000, 3)) for _ in range(3))

    @numba.njit
    def fd(c, Q, V, U):
        out, s = np.empty(3), 0.0
        for k in range(Q.shape[0]):
            forward_dynamics(0, c, Q[k], V[k], U[k], out)
            s += out[1]
        return s

    @numba.njit
    def rk4(c, fr, Q, V, U):
        work, stuck, d = np.empty((ROWS, 3)), np.zeros(3, dtype=np.bool_), np.ones(3)
        q1, qd1, s = np.empty(3), np.empty(3), 0.0
        for k in range(Q.shape[0]):
            _rk4(0, c, fr, Q[k], V[k], U[k], 0.0005, stuck, d, q1, qd1, work)
            s += q1[1]
        return s

    @numba.njit
    def step(c, fr, Q, V, U):
        lim, ta, q, qd, s = np.array([15.0, 50.0, 4.0]), np.empty(3), np.empty(3), np.empty(3), 0.0
        for k in range(Q.shape[0]):
            q[:] = Q[k]
            qd[:] = V[k]
            plant_step(0, c, fr, lim, 0.0025, 5, q, qd, U[k], ta)
            s += q[1]
        return s

    out = {}
    for name, fn in (("forward_dynamics_ns", fd), ("rk4_step_ns", rk4), ("plant_step_ns", step)):
        args = (c, Q, V, U) if fn is fd else (c, fr, Q, V, U)
        fn(*(a[:10] if isinstance(a, np.ndarray) and a.ndim == 2 else a for a in args))
        best = min(_timed(fn, args) for _ in range(3))
        out[name] = round(best / len(Q) * 1e9, 1)
    run_experiment("buap_45_45_90", duration_s=0.1)
    out["run_5s_ms"] = round(min(run_experiment("buap_45_45_90", duration_s=5.0).wall_s for _ in range(5)) * 1e3, 2)
    out["load_average"] = os.getloadavg()
    return out


def _timed(fn, args) -> float:
    t = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t


def main() -> int:
    if "--count" in sys.argv[1:]:
        if os.environ.get("DD_RIG_NO_JIT") != "1":
            return subprocess.call([sys.executable, __file__, "--count"], env=dict(os.environ, DD_RIG_NO_JIT="1"))
        print(count())
        return 0
    print(timings())
    return 0


if __name__ == "__main__":
    sys.exit(main())
