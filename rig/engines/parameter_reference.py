"""``python -m rig.engines.parameter_reference [--check]``: write docs/parameters.md from the nodes' tables.

The reference is :func:`rig.base.params.markdown` of :data:`rig.engines.experiment.TABLES`
(plant, encoder, controller, in the order of the graph). ``--check`` writes nothing and
exits 1 when the committed file differs from the generated one (``test_parameters.py``
compares them too).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rig.base.params import markdown
from rig.engines.experiment import CONTROLLER, ESTIMATOR, PLANT, TABLES

#: The committed reference, relative to the source tree's root.
REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def reference() -> str:
    """The text of docs/parameters.md."""
    return markdown(TABLES[node] for node in (PLANT, ESTIMATOR, CONTROLLER))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rig.engines.parameter_reference", description=__doc__)
    parser.add_argument("--check", action="store_true", help="compare with the committed file, write nothing")
    parser.add_argument("--output", type=Path, default=REFERENCE, help=f"where to write (default {REFERENCE})")
    args = parser.parse_args(argv)
    text = reference()
    if args.check:
        same = args.output.is_file() and args.output.read_text() == text
        print(f"{args.output}: {'up to date' if same else 'differs from the tables: regenerate it'}")
        return 0 if same else 1
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
