"""``rig play BAG``: republish a bag with its recorded timing, as ``ros2 bag play`` (:mod:`rig.bags.player`)."""

from __future__ import annotations


def cmd_play(args) -> int:
    from rig.bags.player import play  # rclpy

    return play(
        args.bag,
        args.rate,
        args.clock,
        args.topics,
        args.loop,
        args.delay,
        args.wait_for_subscribers,
        args.wait_timeout,
        args.quiet,
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "play",
        help="republish a bag with its recorded timing",
        description="``rig play BAG``: republish a bag with its recorded timing (as ``ros2 bag play``).",
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--clock", action="store_true", help="publish /clock from the bag's time")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    p.add_argument(
        "--delay",
        type=float,
        default=0.5,
        metavar="S",
        help="seconds to wait after creating the publishers, for discovery (default 0.5)",
    )
    p.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="first wait until every topic has a subscriber (at most --wait-timeout s)",
    )
    p.add_argument("--wait-timeout", type=float, default=10.0, metavar="S", help="(default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cmd_play)
