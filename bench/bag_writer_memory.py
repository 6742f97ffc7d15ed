"""Memory the bag writer keeps while recording (docs/reliability.md, "Soak").

    .venv/bin/python bench/bag_writer_memory.py [--seconds 120]

Writes 8 topics of JointState at 400 Hz of simulated time through rig.bags.BagWriter
(0.25 s chunks, as the recorder does) and prints the Python memory traced every 30 s and
the allocation sites that hold the most at the end (tracemalloc). Not a test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rig.bags import BagWriter
from rig.base import cdr


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds to write")
    args = ap.parse_args(argv)
    enc = cdr.JointStateEncoder(["a", "b", "c"], (3, 3, 3))
    with tempfile.TemporaryDirectory() as d:
        w = BagWriter(Path(d) / "bag")
        topics = [f"/t{i}" for i in range(8)]
        for t in topics:
            w.add_topic(t, "sensor_msgs/msg/JointState", [])
        tracemalloc.start()
        rows, period_ns = [], 2_500_000
        for k in range(int(args.seconds * 400)):
            t_ns = k * period_ns
            data = enc.encode(t_ns, [0.1] * 3, [0.2] * 3, [0.3] * 3)
            for t in topics:
                w.write(t, t_ns, data, t_ns)
            if k % (400 * 30) == 0:
                rows.append((k / 400, tracemalloc.get_traced_memory()[0] / 1e6))
        rows.append((args.seconds, tracemalloc.get_traced_memory()[0] / 1e6))
        print("simulated s, traced MB:", [(s, round(m, 2)) for s, m in rows])
        for st in tracemalloc.take_snapshot().statistics("lineno")[:6]:
            print(st)
        w.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
