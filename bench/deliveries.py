"""DDS deliveries per sample of a running ``rig run``: every per-sample topic × its matched readers.

    .venv/bin/python bench/deliveries.py --mode lockstep --composed --no-record
    .venv/bin/python bench/deliveries.py --mode realtime

Starts ``rig run`` (the ``rig`` of this Python's environment, so ``PYTHONPATH`` picks the
tree) on a domain of its own with the given options and a long duration, waits until the
truth is being published and every sample topic has its graph reader, then counts, from a
node of its own that subscribes to nothing, the readers of each rig topic that has a
publisher (rclpy ``count_subscribers``: the graph's own reader, the run's monitor, the
recorder, a node's /clock subscription). Each reader of a topic published once per sample
is one delivery per sample. Prints one JSON object; stops the run. Not a test.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rig.base import contract  # noqa: E402
from rig.base.processes import apply_ros_env, executable, pick_domain_id  # noqa: E402
from rig.engines import graph  # noqa: E402
from rig.engines.monitor import READ_IN_GRAPH  # noqa: E402

#: The topics a rig run publishes once per sample (/clock in lockstep only).
SAMPLE_TOPICS = (*graph.SAMPLE_TOPICS, contract.CLOCK)


def count(node, settle_s: float) -> dict:
    """Readers of every sample topic with a publisher, once the counts stop changing for ``settle_s``."""
    last, since = None, time.monotonic()
    while True:
        by_topic = {t: node.count_subscribers(t) for t in SAMPLE_TOPICS if node.count_publishers(t) >= 1}
        ready = all(by_topic.get(t, 0) >= 1 for t in READ_IN_GRAPH)
        if by_topic != last or not ready:
            last, since = by_topic, time.monotonic()
        elif time.monotonic() - since >= settle_s:
            return {"total": sum(by_topic.values()), "by_topic": by_topic}
        time.sleep(0.1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="lockstep")
    ap.add_argument("--composed", action="store_true")
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--settle", type=float, default=2.0, help="seconds the counts must hold still [s]")
    args = ap.parse_args(argv)
    import rclpy

    domain = pick_domain_id()
    cmd = [executable("rig"), "run", "--mode", args.mode, "--duration", "600", "--domain-id", str(domain)]
    cmd += ["--composed"] * args.composed + ["--no-record"] * args.no_record
    run = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    apply_ros_env(domain)
    rclpy.init()
    try:
        node = rclpy.create_node("bench_deliveries")
        result = {"command": " ".join(["rig", *cmd[1:]]), **count(node, args.settle)}
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        run.send_signal(signal.SIGINT)
        try:
            run.wait(timeout=30)
        except subprocess.TimeoutExpired:
            run.kill()
            run.wait()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
