"""What a pure-Python user law costs per sample, in the controller node and in the batch engine
(docs/your_controller.md, "What it costs").

    .venv/bin/python bench/user_law_cost.py            # µs per sample: node callback's law call, batch loop
    .venv/bin/python bench/user_law_cost.py --graph    # also lockstep graph runs (starts ROS processes)

Node: what the controller node's state callback runs per sample to get its command
(``Guard.command``: the law, the checks, the saturation), timed in-process over 20,000 calls,
best of 3, for the built-in HE1 (compiled ``regulate``) and for examples/my_law.py (Python).
Batch: the wall time of a 5 s run (2000 samples) per sample, HE1 on the compiled loop against
the user law on the Python loop (rig/engines/python_loop.py), best of 3. ``--graph``: the wall
time of a 5 s lockstep graph run of each (rig.engines.lockstep), one each. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
EXAMPLE = "examples/my_law.py:FilteredPd"
CALLS = 20_000


def node_us(law: str) -> float:
    """µs per command of ``law`` as the node's callback computes it (best of 3)."""
    import numpy as np

    from controller_node.guarded import Guard
    from controller_node.settings import regulator
    from rig.engines.experiment import prepare

    exp = prepare("buap_45_45_90", law=law)
    reg, guard = regulator(exp.controller, exp.robot), Guard()
    q, qd = np.radians([10.0, 20.0, 30.0]), np.zeros(3)
    guard.command(reg, q, qd)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(CALLS):
            guard.command(reg, q, qd)
        best = min(best, (time.perf_counter() - t0) / CALLS)
    return best * 1e6


def batch_us(law: str) -> float:
    """µs per sample of a 5 s batch run of ``law`` (best of 3)."""
    from rig.engines.batch import run_experiment

    runs = [run_experiment("buap_45_45_90", law=law, duration_s=5.0) for _ in range(3)]
    return min(r.wall_s / r.n_samples for r in runs) * 1e6


def graph_s(law: str) -> float:
    from rig.engines import lockstep

    t0 = time.perf_counter()
    lockstep.run_experiment("buap_45_45_90", law=law, duration_s=5.0)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--graph", action="store_true", help="also time 5 s lockstep graph runs")
    args = p.parse_args()
    os.chdir(REPO)
    out = {"load_average": os.getloadavg()}
    for name, law in (("he1", "he1"), ("user_law", EXAMPLE)):
        out[f"node_{name}_us_per_sample"] = round(node_us(law), 2)
        out[f"batch_{name}_us_per_sample"] = round(batch_us(law), 2)
        if args.graph:
            out[f"lockstep_{name}_s_per_5s_run"] = round(graph_s(law), 2)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
