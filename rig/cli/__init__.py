"""The ``rig`` command: what ros2 launch / param / bag would do on a full ROS install.

Each subcommand lives in its own module, which exposes ``register(subparsers)``
(adding its parser and ``set_defaults(func=...)``; ``func(args) -> int``): argparse and
printing only, the work is done by the layers below. Modules keep heavy imports (rclpy,
matplotlib, numba) inside their functions so that ``rig --help`` stays fast. Errors a
user can fix end with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rig.base.errors import RigError

#: Modules that add subcommands, in the order ``rig --help`` lists them.
COMMAND_MODULES = (
    "rig.cli.run",  # run
    "rig.cli.param",  # param get|set
    "rig.cli.record",  # record
    "rig.cli.play",  # play
    "rig.cli.bag",  # info, recover
    "rig.cli.analyze",  # analyze, compare
    "rig.cli.reproduce",  # reproduce
    "rig.cli.calibrate",  # calibrate
    "rig.cli.sweep",  # sweep
    "rig.cli.bench",  # bench
    "rig.cli.live",  # live
)


#: Commands whose parser alone is built when they are the one run: ``rig param`` answers
#: through a run's relay in tens of ms, which importing every command (numba: ~0.5 s) would undo.
SOLO_COMMANDS = {"param": "rig.cli.param"}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of the module ``only`` alone."""
    parser = argparse.ArgumentParser(prog="rig", description="Run, record and analyse the emulated dd_rig.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        if only is None or name == only:
            importlib.import_module(name).register(sub)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(SOLO_COMMANDS.get(argv[0]) if argv else None).parse_args(argv)
    try:
        code = args.func(args)
    except RigError as exc:  # a malformed config, bag, spec …: one line, exit 2
        print(f"rig: error: {exc}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)


if __name__ == "__main__":
    main()
