"""Swaps during a realtime run (issue 14 §1): watchdog trips and zero-torque samples around each swap.

    .venv/bin/python bench/swaps.py [--duration 10] [--every 2.0] [--json swaps.json]

Starts a realtime ``rig run --duration D --json`` (HE1 to the config's target, recorded
into a temporary bag) and, while it runs, swaps the law by ``rig param set
controller_node law X`` every ``--every`` s (pd, he2, pd, he1, ...), timing each call
(wall time of the whole ``rig param`` process). After the run it reads the bag: every
stretch of truth samples with an all-zero applied torque after the first torque is a
watchdog trip of the plant (its drives give exactly zero only then), and the samples of
the stretch are the zero-torque samples. A trip that starts within ``--window`` s after
a swap was issued is counted as the swap's. Prints one JSON object: the call times [s]
(median, p95, each), the trips (start time [s], samples) and the swaps' trips.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rig.bags import open_bag  # noqa: E402
from rig.base import contract  # noqa: E402
from rig.base.processes import pick_domain_id  # noqa: E402
from rig.runtime import param_relay  # noqa: E402

LAWS = ("pd", "he2", "pd", "he1")


def zero_stretches(bag_dir: Path, period_s: float) -> list:
    """(start t [s] from the first torque, samples) of every all-zero-torque stretch after the first torque."""
    efforts, stamps = [], []
    for m in open_bag(bag_dir).messages([contract.TRUE_JOINT_STATES], decode=True):
        efforts.append(list(m.data.effort))
        stamps.append(contract.stamp_to_ns(m.data.header.stamp))
    zero = ~np.any(np.asarray(efforts) != 0.0, axis=1)
    first = int(np.argmax(~zero))
    out, k = [], first
    while k < len(zero):
        if zero[k]:
            j = k
            while j < len(zero) and zero[j]:
                j += 1
            out.append(((stamps[k] - stamps[first]) / 1e9, j - k))
            k = j
        else:
            k += 1
    return out


def wait_started(rig: list, domain: int, run, timeout_s: float = 60.0) -> None:
    """Until the run's drives are enabled, asked through its relay only (a DDS call from a
    fresh process is what stalls the graph: it must not be what the bench measures). A rig
    without the relay (before issue 14): no socket within 20 s, then a fixed 8 s more."""
    deadline = time.monotonic() + timeout_s
    no_relay_after = time.monotonic() + 20.0
    last = None
    while time.monotonic() < deadline and run.poll() is None:
        if time.monotonic() > no_relay_after and not param_relay.socket_path(domain).exists():
            time.sleep(8.0)
            return
        if param_relay.socket_path(domain).exists():
            done = subprocess.run(
                [*rig, "param", "--domain-id", str(domain), "get", "robot_sim_node", "enabled"],
                capture_output=True,
                text=True,
                check=False,
            )
            if done.stdout.strip() == "true":
                return
            last = (done.returncode, done.stdout.strip(), done.stderr.strip())
        time.sleep(0.1)
    raise RuntimeError(f"the run did not start (last rig param get: {last}; rig run: {run.poll()})")


def p95(values) -> float:
    return float(np.percentile(values, 95)) if values else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=2.0, help="seconds between swaps")
    ap.add_argument("--first", type=float, default=1.0, help="seconds after the drives are enabled of the first swap")
    ap.add_argument("--window", type=float, default=1.0, help="a trip within this many s after a swap is its")
    ap.add_argument("--param-timeout", type=float, default=5.0, help="rig param's --timeout")
    ap.add_argument(
        "--start-wait", type=float, default=None, help="sleep this long for the run to start (a rig without the relay)"
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    domain = pick_domain_id()
    rig = [sys.executable, "-m", "rig.cli"]
    with tempfile.TemporaryDirectory(prefix="bench_swaps_") as tmp:
        bag = Path(tmp) / "bag"
        run = subprocess.Popen(
            [*rig, "run", "--duration", str(args.duration), "--domain-id", str(domain), "--bag", str(bag), "--json"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        t_start = time.monotonic()
        calls, issued, failures = [], [], []
        if args.start_wait is None:
            wait_started(rig, domain, run)
        else:
            time.sleep(args.start_wait)
        time.sleep(args.first)
        for law in LAWS:
            if run.poll() is not None:
                break
            t0 = time.monotonic()
            done = subprocess.run(
                [
                    *rig,
                    "param",
                    "--domain-id",
                    str(domain),
                    "--timeout",
                    str(args.param_timeout),
                    "set",
                    "controller_node",
                    "law",
                    law,
                ],
                capture_output=True,
                text=True,
                check=False,
            )
            calls.append(time.monotonic() - t0)
            failures += [done.stderr.strip()] if done.returncode else []
            issued.append(t0 - t_start)
            time.sleep(max(0.0, args.every - (time.monotonic() - t0)))
        out, err = run.communicate(timeout=120)
        if run.returncode != 0:
            print(err, file=sys.stderr)
            return 1
        summary = json.loads(out)
        stretches = zero_stretches(bag, 1.0 / 400)
    # A trip is the swap's when it starts within --window s after the switch the bag shows
    # (both times from the run's t = 0, its first torque).
    switches = [s["t_s"] for s in summary["analysis"]["switches"]]
    by_swap = [t for t, _ in stretches if any(0.0 <= t - ts <= args.window for ts in switches)]
    result = {
        "calls_s": [round(c, 3) for c in calls],
        "call_median_s": statistics.median(calls) if calls else None,
        "call_p95_s": p95(calls),
        "trips": [{"t_s": round(t, 4), "samples": n} for t, n in stretches],
        "trips_total": len(stretches),
        "trips_after_a_swap": len(by_swap),
        "zero_torque_samples": sum(n for _, n in stretches),
        "samples": summary.get("samples"),
        "analysis_switches": [
            {"t_s": s["t_s"], "from": s["from"], "to": s["to"]} for s in summary["analysis"]["switches"]
        ],
        "load": open("/proc/loadavg").read().split()[:3],
        "swaps": len(calls),
        "failed_calls": failures,
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
