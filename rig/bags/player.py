"""Republishing a bag with its recorded timing (``rig play``, as ``ros2 bag play``).

Every message goes out as the raw CDR bytes stored in the bag, on its recorded topic,
with the QoS its publishers offered (:func:`rig.bags.qos.replay_profile`: reliable unless
they were all best effort; transient-local when they all were, so the controller status
stays latched). Message i is published at wall time start + (t_i − t_0) / rate.

With ``clock``, ``/clock`` (rosgraph_msgs/Clock) is published with the bag's time before
each message with a new log time, so that nodes with ``use_sim_time`` run against the
replay (e.g. the encoder counts of a run replayed into another estimator or controller);
a recorded ``/clock`` is then not replayed. ``loop`` repeats the bag; the clock keeps
increasing across repetitions (each one is shifted by the bag's duration plus one
sample period of the rig), because sim-time nodes do not expect time to jump back.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rig.bags.qos import replay_profile
from rig.bags.reader import Bag, open_bag
from rig.base import contract
from rig.base.errors import BagError
from rig.base.robots import ROBOTS, load_robot
from rig.runtime.messages import message_class

__all__ = ["Player", "play", "select_topics"]

NODE_NAME = "rig_player"
#: How long a publisher waits at the end for reliable readers to acknowledge everything [s].
ACK_TIMEOUT_S = 5.0


def select_topics(bag: Bag, topics=None, clock: bool = False) -> list[str]:
    """The topics of ``bag`` to play: those with messages, only ``topics`` if given, never ``/clock``
    when the player publishes its own. Raises BagError for a topic not in the bag or nothing to play."""
    selected = [t for t in bag.topics if bag.topics[t].count > 0]
    if topics:
        missing = [t for t in topics if t not in bag.topics]
        if missing:
            raise BagError(f"{bag.path}: no topic {missing[0]} in the bag (it has {', '.join(sorted(bag.topics))})")
        selected = [t for t in selected if t in topics]
    if clock:
        selected = [t for t in selected if t != contract.CLOCK]
    if not selected:
        raise BagError(f"{bag.path}: nothing to play")
    return selected


class Player:
    """A node with one publisher per played topic (and ``/clock`` with ``clock``); rclpy must be initialised."""

    def __init__(self, bag: Bag, selected: list[str], classes: dict, clock: bool):
        self.bag = bag
        self.selected = selected
        self.node = Node(NODE_NAME)
        self.pubs = {t: self.node.create_publisher(classes[t], t, replay_profile(bag.topics[t].offered_qos_profiles))
                     for t in selected}
        self.clock_pub = self.node.create_publisher(
            Clock, contract.CLOCK, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)) if clock else None
        self._clock_msg = Clock()
        #: Messages published so far.
        self.sent = 0
        #: Shift of the bag's time per repetition [ns]: its duration plus one sample period of the rig.
        self.loop_shift_ns = bag.duration_ns + int(round(load_robot(ROBOTS[0])["sample_period_s"] * 1e9))

    def wait_for_subscribers(self, timeout_s: float) -> None:
        """Until every publisher has a subscriber, at most ``timeout_s`` (then a warning on stderr)."""
        deadline = time.monotonic() + timeout_s
        while rclpy.ok() and any(p.get_subscription_count() == 0 for p in self.pubs.values()):
            if time.monotonic() > deadline:
                lonely = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
                print(f"rig play: no subscriber on {', '.join(lonely)} after {timeout_s:g} s; playing anyway",
                      file=sys.stderr)
                return
            time.sleep(0.02)

    def play_once(self, rate: float, shift_ns: int) -> None:
        """Publish the bag once at ``rate`` × its timing, its time shifted by ``shift_ns`` (counted in :attr:`sent`)."""
        wall0 = time.monotonic()
        t_first = last_clock = None
        for m in self.bag.messages(self.selected):
            if not rclpy.ok():
                break
            if t_first is None:
                t_first = m.log_time_ns
            wait_s = wall0 + (m.log_time_ns - t_first) / 1e9 / rate - time.monotonic()
            if wait_s > 0:
                time.sleep(wait_s)
            t_ns = m.log_time_ns + shift_ns
            if self.clock_pub is not None and t_ns != last_clock:
                contract.ns_to_stamp(t_ns, self._clock_msg.clock)
                self.clock_pub.publish(self._clock_msg)
                last_clock = t_ns
            self.pubs[m.topic].publish(bytes(m.data))
            self.sent += 1

    def wait_acked(self) -> None:
        """Reliable readers may still be owed a resend: return once they acknowledged everything
        (or after :data:`ACK_TIMEOUT_S` per topic), so that a recorder of the replay gets every message."""
        for pub in self.pubs.values():
            if rclpy.ok():
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))


def _prepare(path, rate: float, topics, clock: bool):
    """``(bag, selected topics, message classes)``; raises BagError for what the user can fix."""
    if not rate > 0:
        raise BagError(f"--rate must be > 0, got {rate}")
    bag = open_bag(path)
    selected = select_topics(bag, topics, clock)
    try:
        classes = {t: message_class(bag.topics[t].type) for t in selected}
    except LookupError as exc:
        raise BagError(f"cannot publish a type of the bag ({exc})") from None
    return bag, selected, classes


def play(path, rate: float = 1.0, clock: bool = False, topics=None, loop: bool = False, delay_s: float = 0.5,
         wait_for_subscribers: bool = False, wait_timeout_s: float = 10.0, quiet: bool = False) -> int:
    """Play a bag (see the module docstring); returns the exit code. rclpy is initialised here."""
    try:
        bag, selected, classes = _prepare(path, rate, topics, clock)
    except BagError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    rclpy.init()
    player = None
    try:
        player = Player(bag, selected, classes, clock)
        if wait_for_subscribers:
            player.wait_for_subscribers(wait_timeout_s)
        if delay_s > 0:
            time.sleep(delay_s)
        if not quiet:
            print(f"playing {bag.path}: {sum(bag.topics[t].count for t in selected)} messages on "
                  f"{len(selected)} topics at rate {rate:g}" + (" with /clock" if clock else ""),
                  file=sys.stderr, flush=True)
        shift_ns = 0
        while True:
            player.play_once(rate, shift_ns)
            if not loop or not rclpy.ok():
                break
            shift_ns += player.loop_shift_ns
        player.wait_acked()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if player is not None:
            player.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if not quiet:
        print(f"published {player.sent if player is not None else 0} messages", file=sys.stderr)
    return 0
