"""``rig play BAG``: republish a bag with its recorded timing (as ``ros2 bag play``).

Every message goes out as the raw CDR bytes stored in the bag, on its recorded topic,
with the QoS its publishers offered (reliable unless they were all best effort;
transient-local when they all were, so the controller status stays latched). Message i
is published at wall time start + (t_i − t_0) / rate.

``--clock`` publishes ``/clock`` (rosgraph_msgs/Clock) with the bag's time before each
message with a new log time, so that nodes with ``use_sim_time`` run against the
replay (e.g. the encoder counts of a run replayed into another estimator or controller);
a recorded ``/clock`` is then not replayed. ``--loop`` repeats the bag; the clock keeps
increasing across repetitions (each one is shifted by the bag's duration plus one
sample period), because sim-time nodes do not expect time to jump back.
"""

from __future__ import annotations

import sys
import time

from rig.base import contract


def _qos_for(info):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = info.offered_qos_profiles or []
    best_effort = profiles and all(p.get("reliability") == "best_effort" for p in profiles)
    latched = profiles and all(p.get("durability") == "transient_local" for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _msg_class(type_name: str):
    import importlib

    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


def play(path, rate: float = 1.0, clock: bool = False, topics=None, loop: bool = False, delay_s: float = 0.5,
         wait_for_subscribers: bool = False, wait_timeout_s: float = 10.0, quiet: bool = False) -> int:
    """Play a bag (see the module docstring); returns the exit code. rclpy is initialised here."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from rig.bags.bag import open_bag
    from rig.base.errors import BagError

    if not rate > 0:
        print(f"rig: error: --rate must be > 0, got {rate}", file=sys.stderr)
        return 2
    try:
        bag = open_bag(path)
    except BagError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    selected = [t for t in bag.topics if bag.topics[t].count > 0]
    if topics:
        missing = [t for t in topics if t not in bag.topics]
        if missing:
            print(f"rig: error: {bag.path}: no topic {missing[0]} in the bag "
                  f"(it has {', '.join(sorted(bag.topics))})", file=sys.stderr)
            return 2
        selected = [t for t in selected if t in topics]
    if clock:
        selected = [t for t in selected if t != contract.CLOCK]
    if not selected:
        print(f"rig: error: {bag.path}: nothing to play", file=sys.stderr)
        return 2
    try:
        classes = {t: _msg_class(bag.topics[t].type) for t in selected}
    except (ImportError, AttributeError, ValueError) as exc:
        print(f"rig: error: cannot publish a type of the bag ({exc})", file=sys.stderr)
        return 2

    rclpy.init()
    node = None
    sent = 0
    try:
        from rclpy.node import Node

        node = Node("rig_player")
        pubs = {t: node.create_publisher(classes[t], t, _qos_for(bag.topics[t])) for t in selected}
        clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock

            from rclpy.qos import QoSProfile, ReliabilityPolicy
            clock_pub = node.create_publisher(Clock, contract.CLOCK, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
            clock_msg = Clock()
        if wait_for_subscribers:
            deadline = time.monotonic() + wait_timeout_s
            while rclpy.ok() and any(p.get_subscription_count() == 0 for p in pubs.values()):
                if time.monotonic() > deadline:
                    lonely = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
                    print(f"rig play: no subscriber on {', '.join(lonely)} after {wait_timeout_s:g} s; playing anyway",
                          file=sys.stderr)
                    break
                time.sleep(0.02)
        if delay_s > 0:
            time.sleep(delay_s)
        period_ns = int(1e9 * 0.0025)
        shift = 0
        if not quiet:
            print(f"playing {bag.path}: {sum(bag.topics[t].count for t in selected)} messages on "
                  f"{len(selected)} topics at rate {rate:g}" + (" with /clock" if clock else ""),
                  file=sys.stderr, flush=True)
        while True:
            wall0 = time.monotonic()
            t_first = None
            last_clock = None
            for m in bag.messages(selected):
                if not rclpy.ok():
                    break
                if t_first is None:
                    t_first = m.log_time_ns
                due = wall0 + (m.log_time_ns - t_first) / 1e9 / rate
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                t = m.log_time_ns + shift
                if clock_pub is not None and t != last_clock:
                    contract.ns_to_stamp(t, clock_msg.clock)
                    clock_pub.publish(clock_msg)
                    last_clock = t
                pubs[m.topic].publish(bytes(m.data))
                sent += 1
            if not loop or not rclpy.ok():
                break
            shift += bag.duration_ns + period_ns
        # Reliable readers may still be owed a resend: leave only once they acknowledged
        # everything (or after 5 s), so a recorder of the replay gets every message.
        from rclpy.duration import Duration

        for pub in pubs.values():
            if rclpy.ok():
                pub.wait_for_all_acked(Duration(seconds=5))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if not quiet:
        print(f"published {sent} messages", file=sys.stderr)
    return 0


def cmd_play(args) -> int:
    return play(args.bag, args.rate, args.clock, args.topics, args.loop, args.delay,
                args.wait_for_subscribers, args.wait_timeout, args.quiet)


def register(subparsers) -> None:
    p = subparsers.add_parser("play", help="republish a bag with its recorded timing",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--clock", action="store_true", help="publish /clock from the bag's time")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    p.add_argument("--delay", type=float, default=0.5, metavar="S",
                   help="seconds to wait after creating the publishers, for discovery (default 0.5)")
    p.add_argument("--wait-for-subscribers", action="store_true",
                   help="first wait until every topic has a subscriber (at most --wait-timeout s)")
    p.add_argument("--wait-timeout", type=float, default=10.0, metavar="S", help="(default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cmd_play)


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m rig.bags.player")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["play", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
