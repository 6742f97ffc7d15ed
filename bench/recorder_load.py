"""Recorder under load (issue 5 §6): the rig's topics at 400 Hz plus /bench/load at 5 kHz.

    .venv/bin/python bench/recorder_load.py --duration 600 --json bench_load.json

Starts, on a domain of its own (rig.base.processes.pick_domain_id), the plant (enabled),
estimator and controller, a recorder of every topic (``--all``), and a publisher of
std_msgs/UInt64 on /bench/load carrying its sequence number, at ``--rate`` Hz (bursts
every 10 ms, since a Python timer cannot fire every 0.2 ms). Every ``--every`` seconds it
samples the RSS of the recorder. At the end it stops the publisher (which prints how many
it published), drains and stops the recorder, then reads the bag:

* /bench/load: published (the publisher's count) vs recorded, and the gaps in the
  sequence numbers (lost = published - recorded; duplicates and reordering counted);
* /sim/joint_states and /encoder/counts: the truth's sample index k = stamp/T, so the
  missing k between the first and last recorded are what the recorder lost;
* every topic: the messages the recorder's callbacks received (its own count, kept in the
  bag's metadata.yaml, ``custom_data``) against the messages in the bag — what the recorder
  lost of what it received (``recorder_lost_of_received``), apart from what the middleware
  never delivered to it (published − received).

Prints one JSON object (and writes it with --json). Not a test (make test never runs it).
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

import numpy as np  # noqa: E402

from rig.bags import Bag, received_counts, start_recorder_process, stop_recorder_process, wait_recorder_ready  # noqa: E402
from rig.base import contract  # noqa: E402
from rig.base.processes import executable, pick_domain_id, ros_env, rss_kb, start, stop  # noqa: E402
from rig.base.robots import config_dir  # noqa: E402

LOAD_TOPIC = "/bench/load"

PUBLISHER = r"""
import signal, sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from std_msgs.msg import UInt64
rate = float(sys.argv[1]); burst_s = 0.01
rclpy.init()
node = rclpy.create_node("bench_load")
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
pub = node.create_publisher(UInt64, "/bench/load", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                                               history=HistoryPolicy.KEEP_LAST))
state = {"seq": 0, "t0": None}
def tick():
    now = time.monotonic()
    if state["t0"] is None:
        state["t0"] = now
    due = int((now - state["t0"]) * rate)
    while state["seq"] < due:
        pub.publish(UInt64(data=state["seq"])); state["seq"] += 1
stop = {"v": False}
signal.signal(signal.SIGINT, lambda *a: stop.update(v=True))
ex = EventsExecutor(); ex.add_node(node)
while pub.get_subscription_count() < 1 and not stop["v"]:
    ex.spin_once(timeout_sec=0.05)
node.create_timer(burst_s, tick)
while not stop["v"]:
    ex.spin_once(timeout_sec=0.05)
print(state["seq"], flush=True)
node.destroy_node(); rclpy.try_shutdown()
"""


def analyse_bag(bag_dir: Path, period_ns: int) -> dict:
    bag = Bag(bag_dir)
    out = {"topics": {name: info.count for name, info in bag.topics.items()}}
    # What the recorder's callbacks received (its own count, in metadata.yaml) against what
    # the bag holds: the recorder's own losses, apart from what DDS never delivered.
    received = received_counts(bag)
    out["received_by_recorder"] = received
    out["recorder_lost_of_received"] = (
        None if received is None else int(sum(max(0, n - out["topics"].get(t, 0)) for t, n in received.items()))
    )
    seqs = [m.data.data for m in bag.messages([LOAD_TOPIC], decode=True)]
    s = np.asarray(seqs, dtype=np.int64)
    uniq = np.unique(s)
    out["load"] = {
        "recorded": len(s),
        "unique": len(uniq),
        "duplicates": int(len(s) - len(uniq)),
        "reordered": int(np.sum(np.diff(s) < 0)) if len(s) > 1 else 0,
        "first_seq": int(uniq[0]) if len(uniq) else None,
        "last_seq": int(uniq[-1]) if len(uniq) else None,
        "missing_between_first_and_last": int(uniq[-1] - uniq[0] + 1 - len(uniq)) if len(uniq) else None,
    }
    ks = [
        round(contract.stamp_to_ns(m.data.header.stamp) / period_ns)
        for m in bag.messages([contract.TRUE_JOINT_STATES], decode=True)
    ]
    k = np.unique(np.asarray(ks, dtype=np.int64))
    # The braked plant repeats k while disabled; here it is enabled from the start.
    out["truth"] = {
        "recorded": len(ks),
        "distinct_k": len(k),
        "first_k": int(k[0]) if len(k) else None,
        "last_k": int(k[-1]) if len(k) else None,
        "missing_k_between_first_and_last": int(k[-1] - k[0] + 1 - len(k)) if len(k) else None,
    }
    out["loop"] = loop_accounting(bag)
    return out


def _between(times, first_ns: int, last_ns: int) -> int:
    return int(np.sum((times >= first_ns) & (times <= last_ns)))


def loop_accounting(bag) -> dict:
    """Did every sample go round the loop? Counts, estimates and commands the recorder got,
    each pair compared over the span where the recorder held both (log times: the plant
    starts before the estimator, the recorder subscribes to each topic as it appears), and
    each node's last /diagnostics report (what its guard dropped, by reason; watchdog trips)."""
    topics = {
        "counts": contract.ENCODER_COUNTS,
        "estimates": contract.JOINT_STATES,
        "commands": contract.DEFAULT_COMMAND_TOPIC,
    }
    times = {key: [] for key in topics}
    by_topic = {t: k for k, t in topics.items()}
    for m in bag.messages(list(topics.values())):
        times[by_topic[m.topic]].append(m.log_time_ns)
    t = {k: np.asarray(v, dtype=np.int64) for k, v in times.items()}
    out = {k: len(v) for k, v in t.items()}
    for src, dst in (("counts", "estimates"), ("estimates", "commands")):
        if len(t[dst]) and len(t[src]):
            # where the recorder held both topics (it subscribes to each as it appears)
            first, last = max(int(t[src][0]), int(t[dst][0])), min(int(t[src][-1]), int(t[dst][-1]))
            n_src, n_dst = _between(t[src], first, last), _between(t[dst], first, last)
            out[f"{dst}_short_of_{src}"] = n_src - n_dst
    out["last_diagnostics"] = _last_diagnostics(bag)
    return out


def _last_diagnostics(bag) -> dict:
    """Each node's last /diagnostics values (accepted, rejected, by reason, watchdog)."""
    last = {}
    keys = ("accepted", "rejected", "rejected_jump", "rejected_length", "watchdog_trips", "samples_since_input")
    for m in bag.messages([contract.DIAGNOSTICS], decode=True):
        for status in m.data.status:
            values = {kv.key: kv.value for kv in status.values}
            last[status.name.split(":")[0]] = {k: values[k] for k in keys if k in values}
    return last


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of load (default 600)")
    ap.add_argument("--rate", type=float, default=5000.0, help="rate of /bench/load [Hz] (default 5000)")
    ap.add_argument("--every", type=float, default=10.0, help="RSS sample period [s]")
    ap.add_argument("--json", type=Path, help="also write the result here")
    ap.add_argument("--keep", type=Path, help="keep the bag here (default: a temp folder, deleted)")
    args = ap.parse_args(argv)

    domain = pick_domain_id()
    env = ros_env(domain)
    work = Path(tempfile.mkdtemp(prefix="bench_load_"))
    bag_dir = args.keep or work / "bag"
    cfg = str(config_dir() / "buap_45_45_90.yaml")
    children, rec, pub = [], None, None
    result = {
        "command": " ".join(["bench/recorder_load.py", *(argv or sys.argv[1:])]),
        "domain_id": domain,
        "duration_s": args.duration,
        "rate_hz": args.rate,
    }
    try:
        rec_log = open(work / "recorder.log", "wb")
        rec = start_recorder_process(bag_dir, env=env, all_topics=True, stdout=rec_log, stderr=rec_log)
        for node in (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE):
            children.append(
                start(
                    node,
                    [executable(node), "--ros-args", "--params-file", cfg, "-p", "enabled:=true"]
                    if node == contract.PLANT_NODE
                    else [executable(node), "--ros-args", "--params-file", cfg],
                    env,
                    work,
                )
            )
        wait_recorder_ready(rec, received=True, spin=lambda s: time.sleep(s))
        pub = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER, str(args.rate)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        rss = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.duration:
            rss.append(
                {
                    "t_s": round(time.monotonic() - t0, 1),
                    "recorder_kb": rss_kb(rec.pid),
                    **{c.name + "_kb": rss_kb(c.popen.pid) for c in children},
                }
            )
            dead = [f"{c.name} (exit code {c.popen.returncode})" for c in children if not c.alive()]
            dead += [f"recorder (exit code {rec.returncode})"] if rec.poll() is not None else []
            if dead:
                result["error"] = f"died: {dead}"
                break
            time.sleep(min(args.every, max(0.0, args.duration - (time.monotonic() - t0))))
        pub.send_signal(2)
        out, _err = pub.communicate(timeout=30)
        result["load_published"] = int(out.strip().splitlines()[-1]) if out.strip() else None
        time.sleep(2.0)  # let the recorder write what DDS already delivered (bench, not a test)
        stop(children)
        stop_recorder_process(rec)
        rec = None
        result["rss"] = rss
        result["bag"] = analyse_bag(bag_dir, round(2.5e-3 * 1e9))
        lp, lr = result["load_published"], result["bag"]["load"]["unique"]
        result["load_lost"] = None if lp is None else lp - lr
    finally:
        if pub is not None and pub.poll() is None:
            pub.kill()
            pub.wait()
        stop(children)
        if rec is not None:
            stop_recorder_process(rec)
    if args.keep is None:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0 if "error" not in result else 1


if __name__ == "__main__":
    sys.exit(main())
