"""Sum py-spy's raw (collapsed) stacks per frame: where a node process spends its busy samples.

    py-spy record -p <pid> -d 12 -r 250 -f raw --nonblocking -o plant.txt   # py-spy from PyPI, root
    .venv/bin/python bench/pyspy_frames.py plant.txt [--top 25]

Each line of a raw file is ``frame;frame;…;frame count``. Prints, per file, the samples and
for the ``--top`` frames the share of samples that include the frame (inclusive) and that
end in it (self). py-spy drops idle samples, so the shares are of the busy time. Not a test.
"""

from __future__ import annotations

import argparse
import collections
import sys


def frames(path: str) -> tuple[int, collections.Counter, collections.Counter]:
    """(samples, inclusive count per frame, self count per frame) of one raw py-spy file."""
    inclusive, own, total = collections.Counter(), collections.Counter(), 0
    with open(path) as f:
        for line in f:
            stack, _, n = line.rstrip().rpartition(" ")
            if not stack:
                continue
            count, chain = int(n), stack.split(";")
            total += count
            own[chain[-1]] += count
            for frame in set(chain):
                inclusive[frame] += count
    return total, inclusive, own


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    for path in args.files:
        total, inclusive, own = frames(path)
        print(f"== {path}: {total} busy samples")
        for frame, c in inclusive.most_common(args.top):
            print(f"{100 * c / total:5.1f} % incl {100 * own[frame] / total:5.1f} % self  {frame[:140]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
