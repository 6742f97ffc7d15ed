"""``rig param get|set`` latency on a running graph (issue 14 §2): median and p95 over N calls.

    .venv/bin/python bench/param_latency.py [--calls 20] [--json latency.json]

Starts a realtime ``rig run --no-record`` long enough for the calls, waits until the
run is connected (its first ``rig param get`` answers), then times ``--calls`` calls of
``rig param get controller_node law`` and as many of ``rig param set controller_node
target_deg <its own value>`` (a set that changes nothing the arm feels), each the wall
time of the whole ``rig param`` process, as a user sees it. Prints one JSON object with
each call's time [s], the median and p95 of each kind and the load average.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rig.base.processes import pick_domain_id  # noqa: E402
from rig.engines.experiment import load_experiment  # noqa: E402
from rig.engines.launcher import DEFAULT_CONFIG  # noqa: E402

RIG = [sys.executable, "-m", "rig.cli"]


def timed(args: list) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.monotonic()
    done = subprocess.run([*RIG, *args], capture_output=True, text=True, check=False)
    return time.monotonic() - t0, done


def stats(values: list) -> dict:
    return {
        "calls_s": [round(v, 3) for v in values],
        "median_s": round(float(np.median(values)), 3),
        "p95_s": round(float(np.percentile(values, 95)), 3),
        "max_s": round(max(values), 3),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--run-s", type=float, default=120.0, help="length of the rig run the calls go to [s]")
    ap.add_argument("--timeout", type=float, default=5.0, help="rig param's --timeout [s]")
    ap.add_argument(
        "--start-wait", type=float, default=None, help="sleep this long for the run to start (a rig without the relay)"
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    domain = pick_domain_id()
    on_domain = ["--domain-id", str(domain)]
    d = [*on_domain, "--timeout", str(args.timeout)]
    run = subprocess.Popen(
        [*RIG, "run", "--duration", str(args.run_s), "--no-record", *on_domain],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        if args.start_wait is not None:
            time.sleep(args.start_wait)
        while args.start_wait is None:
            time.sleep(0.5)
            _, done = timed(["param", *d, "get", "robot_sim_node", "enabled"])
            if done.returncode == 0 and done.stdout.strip() == "true":
                break
            if time.monotonic() > deadline or run.poll() is not None:
                print("the run did not start", file=sys.stderr)
                return 1
        target = json.dumps(load_experiment(DEFAULT_CONFIG).controller["target_deg"])  # the run's own target
        gets, sets, failed = [], [], 0
        for _ in range(args.calls):
            t, done = timed(["param", *d, "get", "controller_node", "law"])
            gets.append(t)
            failed += done.returncode != 0
            t, done = timed(["param", *d, "set", "controller_node", "target_deg", target])
            sets.append(t)
            failed += done.returncode != 0
    finally:
        run.terminate()
        run.wait(timeout=60)
    result = {
        "get": stats(gets),
        "set": stats(sets),
        "failed": failed,
        "load": open("/proc/loadavg").read().split()[:3],
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
