"""``rig record``: record the rig's topics into a rosbag2/MCAP bag until Ctrl-C (:mod:`rig.bags.recorder`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rig.bags import RecorderSettings, default_output


def cmd_record(args) -> int:
    from rig.bags.recorder import record  # rclpy

    output = Path(args.output) if args.output else default_output()
    return record(
        RecorderSettings(
            str(output),
            args.topics,
            args.all,
            args.use_sim_time,
            args.status_file,
            args.quiet,
            args.ros_args or [],
            robot=None if args.robot == "none" else args.robot,
        )
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "record",
        help="record the rig's topics into a rosbag2/MCAP bag",
        description="Record every rig topic (and /parameter_events, /rosout) until "
        "Ctrl-C, into a rosbag2 bag with MCAP storage.",
    )
    p.add_argument("--output", "-o", metavar="DIR", help="bag directory to create (default bags/<UTC stamp>_record)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="record only these topics")
    p.add_argument("--all", action="store_true", help="record every topic of the graph")
    p.add_argument("--use-sim-time", action="store_true", help="log times from /clock (lockstep runs)")
    p.add_argument(
        "--robot", default="buap_3dof", help="add the arm's /tf and /robot_description for this robot (none: off)"
    )
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--status-file", metavar="FILE", help="keep the publishers matched per topic in this JSON file")
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, dest="ros_args", help="arguments for rclpy")
    p.set_defaults(func=cmd_record)
