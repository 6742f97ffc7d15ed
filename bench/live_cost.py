"""What a live Foxglove view costs the 400 Hz loop (issue 13 §3): `rig bench` realtime, without and with it.

    .venv/bin/python bench/live_cost.py [--realtime-s 15] [--max-rate 50] [--json out.json]

Runs ``rig bench --only realtime --realtime-s S --json`` twice in one sitting on one
domain: first alone, then with ``rig live`` serving that domain and a WebSocket client
(``foxglove.sdk.v1``) subscribed to every advertised channel, as Foxglove would be.
Prints one JSON object: per case the fresh fraction, the sample-to-command latency, the
late periods per node, the CPU per node, the messages the client got, and the load
average before each case.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from websockets.sync.client import connect

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rig.base.processes import pick_domain_id, ros_env  # noqa: E402

RIG = [sys.executable, "-m", "rig.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client(threading.Thread):
    """A WebSocket client that subscribes to every channel the server advertises and counts messages."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.messages, self.channels, self.stop = port, 0, set(), threading.Event()

    def run(self):
        deadline = time.monotonic() + 60
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"], max_size=None)
                break
            except OSError:
                if time.monotonic() > deadline:
                    return
                time.sleep(0.2)
        with ws:
            while not self.stop.is_set():
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    self._on_text(ws, json.loads(frame))
                else:
                    self.messages += 1

    def _on_text(self, ws, msg: dict):
        if msg.get("op") != "advertise":
            return
        new = [c["id"] for c in msg["channels"] if c["id"] not in self.channels]
        self.channels |= set(new)
        if new:
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in new]}))


def figures(bench: dict) -> dict:
    """The loop's figures of one `rig bench --json` realtime section."""
    rt = bench["realtime"]
    keys = ("fresh_fraction", "latency_p50_us", "latency_p99_us", "late_periods", "period_error_p99_us")
    out = {k: rt.get(k) for k in keys}
    out["late_periods_per_node"] = {n: v.get("late_periods") for n, v in rt.get("node_side", {}).items()}
    out["cpu_percent"] = rt.get("cpu_percent")
    return out


def bench_once(domain: int, seconds: float) -> dict:
    out = subprocess.run(
        [*RIG, "bench", "--only", "realtime", "--realtime-s", str(seconds), "--domain-id", str(domain), "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--realtime-s", type=float, default=15.0)
    ap.add_argument("--max-rate", type=float, default=None, help="rig live --max-rate (default: its own)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    domain, port = pick_domain_id(), free_port()
    result = {"load_before_without": open("/proc/loadavg").read().split()[:3]}
    result["without"] = figures(bench_once(domain, args.realtime_s))
    result["load_before_with"] = open("/proc/loadavg").read().split()[:3]
    rate = [] if args.max_rate is None else ["--max-rate", str(args.max_rate)]
    live = subprocess.Popen(
        [*RIG, "live", "--domain-id", str(domain), "--port", str(port), *rate],
        env=ros_env(domain),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    client = Client(port)
    client.start()
    try:
        result["with_live"] = figures(bench_once(domain, args.realtime_s))
    finally:
        client.stop.set()
        client.join(timeout=5)
        live.send_signal(2)
        try:
            live.wait(timeout=20)
        except subprocess.TimeoutExpired:
            live.kill()
            live.wait()
    result["client"] = {"messages": client.messages, "channels": len(client.channels)}
    result["max_rate_hz"] = args.max_rate
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
