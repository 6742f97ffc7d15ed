"""Soak (issue 5 §7): a long realtime `rig run`, RSS of every process and loop latency over time.

    .venv/bin/python bench/soak.py --duration 1800 --every 60 --json soak.json

Runs ``rig run --duration D --json`` (realtime, HE1 to [45, 45, 90] deg, ``--record`` to
also record a bag) on a domain picked here, and joins that domain with a probe node that
takes, for every /encoder/counts message, the wall time until the next torque command
arrives (the loop latency seen from outside: estimator + controller + transport) and the
error of the truth against the target. Every ``--every`` s it
writes one row: t, RSS [kB] of each process of the run (found in /proc by name and
ROS_DOMAIN_ID), latency median / p99 / max [ms] of the window, the worst |error| [deg] of
the window, and the plant's watchdog trips and rejections (from /diagnostics). The JSON
ends with ``end_summary``: RSS start/end/max per process, latency of the first and last
window, the worst error in the second half, watchdog trips.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rig.base import contract  # noqa: E402
from rig.base.processes import apply_ros_env, pick_domain_id, rss_kb  # noqa: E402

NAMES = ("robot_sim_node", "encoder_node", "controller_node")


def processes(domain: int) -> dict:
    """name → pid of this run's processes (the nodes, the recorder)."""
    found = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = [a.decode(errors="replace") for a in (d / "cmdline").read_bytes().split(b"\0") if a]
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={domain}".encode() not in env or not cmd:
            continue
        for name in NAMES:
            if any(Path(a).name == name for a in cmd[:2]):
                found[name] = int(d.name)
        if "rig.bags.recorder" in cmd:
            found["recorder"] = int(d.name)
    return found


def summarize(rows) -> dict:
    """Start against end: RSS of each process (first and last row that has it, and the
    largest), latency of the first and last full window, watchdog trips, worst error late."""
    with_rss = [r for r in rows if r["rss_kb"]]
    names = sorted({n for r in with_rss for n in r["rss_kb"]})
    rss = {}
    for n in names:
        seen = [(r["t_s"], r["rss_kb"][n]) for r in with_rss if r["rss_kb"].get(n) is not None]
        if seen:
            rss[n] = {
                "start_kb": seen[0][1],
                "start_t_s": seen[0][0],
                "end_kb": seen[-1][1],
                "end_t_s": seen[-1][0],
                "max_kb": max(v for _, v in seen),
                "growth_kb": seen[-1][1] - seen[0][1],
            }
    lat = [r for r in rows if r["latency_ms"] and r["latency_ms"]["n"] > 100]
    out = {"rss": rss}
    if lat:
        out["latency_ms"] = {
            "start": {**lat[0]["latency_ms"], "t_s": lat[0]["t_s"]},
            "end": {**lat[-1]["latency_ms"], "t_s": lat[-1]["t_s"]},
            "worst_window_p99": max(r["latency_ms"]["p99"] for r in lat),
        }
    late = rows[len(rows) // 2 :]
    out["max_abs_error_deg_second_half"] = max((r["max_abs_error_deg"] for r in late), default=None)
    out["watchdog_trips_end"] = rows[-1]["watchdog_trips"] if rows else None
    out["rejected_end"] = rows[-1]["rejected"] if rows else None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument("--every", type=float, default=60.0)
    ap.add_argument("--record", action="store_true", help="record a bag too (default --no-record)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    domain = pick_domain_id()
    work = Path(tempfile.mkdtemp(prefix="bench_soak_"))
    target = np.radians([45.0, 45.0, 90.0])
    cmd = [
        sys.executable,
        "-m",
        "rig.cli",
        "run",
        "--json",
        "--duration",
        str(args.duration),
        "--domain-id",
        str(domain),
        "--log-dir",
        str(work / "logs"),
    ]
    cmd += ["--bag", str(work / "bag")] if args.record else ["--no-record"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    apply_ros_env(domain)
    rclpy.init()
    node = rclpy.create_node("soak_probe")
    w = {"pending": None, "lat": [], "err": 0.0, "diag": {}}

    def on_counts(_):
        if w["pending"] is None:
            w["pending"] = time.monotonic()

    def on_command(_):
        if w["pending"] is not None:
            w["lat"].append(time.monotonic() - w["pending"])
            w["pending"] = None

    def on_truth(m):
        w["err"] = max(w["err"], float(np.max(np.abs(np.degrees(target - np.asarray(m.position))))))

    def on_diag(m):
        for s in m.status:
            if s.name.startswith(contract.PLANT_NODE):
                w["diag"] = {kv.key: kv.value for kv in s.values}

    qos = contract.rig_qos()
    node.create_subscription(Int32MultiArray, contract.ENCODER_COUNTS, on_counts, qos)
    node.create_subscription(Float64MultiArray, contract.DEFAULT_COMMAND_TOPIC, on_command, qos)
    node.create_subscription(JointState, contract.TRUE_JOINT_STATES, on_truth, qos)
    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diag, 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    rows = []
    t0 = next_row = time.monotonic()
    try:
        while run.poll() is None:
            ex.spin_once(timeout_sec=0.01)
            now = time.monotonic()
            if now >= next_row:
                lat = np.asarray(w["lat"]) * 1e3
                rows.append(
                    {
                        "t_s": round(now - t0, 1),
                        "rss_kb": {n: rss_kb(p) for n, p in sorted(processes(domain).items())},
                        "latency_ms": None
                        if not len(lat)
                        else {
                            "n": len(lat),
                            "median": round(float(np.median(lat)), 3),
                            "p99": round(float(np.percentile(lat, 99)), 3),
                            "max": round(float(lat.max()), 3),
                        },
                        "max_abs_error_deg": round(w["err"], 4),
                        "watchdog_trips": w["diag"].get("watchdog_trips"),
                        "rejected": w["diag"].get("rejected"),
                    }
                )
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
                w["lat"], w["err"] = [], 0.0
                next_row += args.every
        out, err = run.communicate()
    except KeyboardInterrupt:  # Ctrl-C: stop the run, keep the rows measured so far
        out, err = "", "interrupted"
    except Exception as exc:  # rclpy's SIGINT handler shuts the context down first
        out, err = "", f"interrupted ({type(exc).__name__})"
    finally:
        if run.poll() is None:
            run.send_signal(2)
            run.wait(timeout=60)
        node.destroy_node()
        rclpy.try_shutdown()
    result = {
        "command": " ".join(["bench/soak.py", *(argv or sys.argv[1:])]),
        "domain_id": domain,
        "rig_run_exit": run.returncode,
        "end_summary": summarize(rows),
        "rows": rows,
    }
    try:
        result["summary"] = json.loads(out.strip().splitlines()[-1])
        result["summary"].pop("analysis", None)
    except (ValueError, IndexError):
        result["stderr"] = err[-2000:]
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)
    return run.returncode


if __name__ == "__main__":
    sys.exit(main())
