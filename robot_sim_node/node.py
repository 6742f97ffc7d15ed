"""robot_sim_node: the emulated arm, its amplifiers and its encoder board.

``mode: realtime`` (default): every sample period (wall timer) it advances the physics
by exactly T under the latest valid command (zero-order hold; zero before the first
one) and publishes the encoder counts and the ground truth.
``mode: lockstep``: it publishes /clock, the truth and the counts of sample k, and steps
to k+1 only when the command computed from sample k arrives (the chain estimator →
controller answers every sample with exactly one command), as fast as the graph goes
or paced by ``rate_factor``. Sample 0 goes out once the drives are enabled and the
counts and command topics are matched, so no message falls into an unmatched topic.
``observers`` is the number of readers besides the graph's own (the recorder in
``rig run``) that every output waits for before it goes out (lockstep; realtime sample 0
without ``publish_braked``); /clock goes out only while someone reads it (no rig node
does). The truth is stamped with the simulated time k·T in both modes; after
``max_samples`` steps (0 = no limit) the plant stops stepping and, once sample N is out,
publishing: a run is samples 0…N, each once (no frozen tail).
In realtime with ``publish_braked`` (default) the braked plant publishes its held sample
every period (a test graph runs braked); without it (``rig run``) only the counts go out
while braked (the estimator and the controller already run, every connection is warm),
and the truth starts with sample 0 once the drives are enabled and every reader is
matched; the recorder leaves out what came before that first truth sample, so that a bag
holds no braked sample before the run.

Parameters (``robot_sim_node/parameters.py``, ``docs/parameters.md``): ``robot``,
``substeps``, ``friction_scale``, ``seed`` and the stochastic
influences ``q0_dither_counts``, ``friction_variation``, ``torque_noise_frac``
(read-only; see influences.py);
``enabled`` (drives on: with false the brake holds the arm where it is and the
physics does not advance, so ``rig run`` can start the experiment once the graph is
connected), ``command_topic`` and ``gravity_nm`` (the plant's true gravity
coefficients: a value other than the robot file's nominal one is a gravity
mismatch), settable while running.

Guards (rig/base/guard.py, docs/reliability.md): a command of the wrong length, with NaN or
Inf, or beyond ``command_limit_factor`` × the torque limit is dropped and counted; the
plant keeps the last valid command (as if the message had been lost). In realtime, after
``command_timeout_samples`` samples without a valid command the drives are disabled
(zero torque) until a valid command arrives. On /diagnostics (~1 Hz): the counts, the
watchdog, and every publisher on the command topic (more than one is reported). With
``strict_command_source`` every command is refused (reason ``source``) unless the command
topic has exactly one writer, of the node owning the topic, and it is the writer (DDS
endpoint GID) pinned when strict mode was set — a stray that takes the controller's name
after the controller died is a new GID, refused until strict mode is set again (graph
introspection; this rclpy cannot give a message's publisher GID under the EventsExecutor).
"""

import sys
import time

import numpy as np
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.validate_full_topic_name import validate_full_topic_name
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32MultiArray

from rig.base import cdr, contract
from rig.base import switches as sw
from rig.base.guard import Rejections, Watchdog, check_vector
from rig.base.timing import PeriodMeter
from rig.runtime.parameters import LiveParameters, declare, run_mode
from rig.runtime.ros_main import Diagnostics, WhenRead, log_rejection, run_node

from . import influences
from .dynamics import build_model
from .encoder import quantize
from .friction import Friction
from .parameters import TABLE
from .plant import Plant


class RobotSimNode(Node):
    def __init__(self):
        super().__init__(contract.PLANT_NODE)
        robot, values = declare(self, TABLE)
        self.robot = robot
        _, self.observers, qos = run_mode(values)
        self.mode = values["mode"]
        self.rate_factor, self.max_samples = values["rate_factor"], values["max_samples"]
        self.publish_braked = values["publish_braked"]
        self._sample0_out = self._run_over = False
        model = build_model(robot)
        model.gravity_nm = np.asarray(values["gravity_nm"], dtype=float)
        sizes = {name: values[name] for name in influences.NAMES}
        self.draws = influences.draw(values["seed"], robot["counts_per_rev"], robot["torque_limit_nm"], **sizes)
        friction = self.draws.friction(Friction.from_dict(robot["friction"], values["friction_scale"]))
        self.plant = Plant(
            model,
            friction,
            robot["torque_limit_nm"],
            robot["sample_period_s"],
            values["substeps"],
            q0_rad=self.draws.q0_rad,
        )
        self.plant.warm()
        self.command = np.zeros(robot["n"])
        self.command_bound = values["command_limit_factor"] * np.asarray(robot["torque_limit_nm"], dtype=float)
        self.rejections = Rejections()
        self.watchdog = Watchdog(values["command_timeout_samples"] if self.mode == "realtime" else 0)
        self._publishers_seen = 1
        self.strict = values["strict_command_source"]
        self._sources_ok = True
        self.enabled = values["enabled"]
        self.qos = qos
        self.pub_counts = self.create_publisher(Int32MultiArray, contract.ENCODER_COUNTS, qos)
        self.pub_truth = self.create_publisher(JointState, contract.TRUE_JOINT_STATES, qos)
        self.sub_command = None
        self._init_switches(values)
        self._subscribe(values["command_topic"])
        n = robot["n"]
        # The 400 Hz messages as CDR bytes (rig/base/cdr.py: no per-message conversion in rclpy).
        self.enc_counts = cdr.MultiArrayEncoder(n, "int32")
        self.enc_truth = cdr.JointStateEncoder(robot["joint_names"], (n, n, n))
        self.settings = LiveParameters(self, TABLE, robot, values, check=self._check_values, apply=self._apply)
        # Realtime: the timer's own period error, measured in the node (rig/base/timing.py).
        self.meter = PeriodMeter(robot["sample_period_s"], "timer") if self.mode == "realtime" else None
        self.diagnostics = Diagnostics(self, f"{contract.PLANT_NODE}: command input", self._report, meter=self.meter)
        self._source_timer = self.create_timer(
            0.1, self._watch_sources, clock=RclClock(clock_type=ClockType.STEADY_TIME)
        )
        if self.mode == "realtime":
            self.create_timer(robot["sample_period_s"], self._on_tick)
        else:
            self.pub_clock = self.create_publisher(Clock, contract.CLOCK, qos)
            # /clock only while read (the bag, a node on sim time): no rig node reads it.
            self.out_clock, self.enc_clock = WhenRead(self.pub_clock), cdr.ClockEncoder()
            self.started = False
            self._pace = None
            # Wall timers: the plant is the source of simulated time, never its follower.
            self._wall = RclClock(clock_type=ClockType.STEADY_TIME)
            self._start_timer = self.create_timer(0.02, self._lockstep_start, clock=self._wall)

    def _subscribe(self, topic):
        """Take commands from ``topic``: make before break. The first topic at once; a new one
        is subscribed while the old one still drives the arm, and becomes the source with its
        first command (so no sample goes without one); a topic the schedule subscribed at
        start becomes it at once, with the latest command it already holds."""
        topic = topic if topic.startswith("/") else "/" + topic
        if topic == self._active:
            self._pending = None
        elif topic in self._standby:
            self._activate(topic)
            latest = self._standby_msg.pop(topic, None)
            if latest is not None:
                command, reason = check_vector(latest.data, self.robot["n"], self.command_bound)
                self.command = self.command if reason else command
        elif self.sub_command is None:
            self._standby[topic] = self._command_subscription(topic)
            self._activate(topic)
        else:
            self._pending = topic
            self._standby[topic] = self._command_subscription(topic)

    def _command_subscription(self, topic):
        def on_message(msg):
            if topic == self._active:
                self._on_command(msg)
            elif topic == self._pending:
                self._activate(topic)
                self._on_command(msg)
            else:
                self._standby_msg[topic] = msg

        return self.create_subscription(Float64MultiArray, topic, on_message, self.qos)

    def _activate(self, topic):
        """``topic``'s subscription becomes the command source; the old one is dropped."""
        old, self.sub_command = self.sub_command, self._standby.pop(topic)
        self._active, self._pending = topic, None
        if old is not None:
            self.destroy_subscription(old)
        self._sources_ok = False
        self._pinned_gid = None
        self._source_problem = ""
        self._writers_seen, self._writers_counted = {}, 0
        self._check_sources()

    def _init_switches(self, values):
        """The plant's entries of the schedule; a scheduled command topic is subscribed now."""
        self._standby, self._standby_msg, self._active, self._pending = {}, {}, None, None
        period = self.robot["sample_period_s"]
        entries = sw.of_node(sw.parse_schedule(values["switches"]), contract.PLANT_NODE)
        self._schedule = []
        for e in entries:
            row = TABLE.get(e.name)
            value = sw.typed(e.value, row.type if row is not None else None)
            if e.name == "command_topic":
                value = value if value.startswith("/") else "/" + value
                self._standby[value] = self._command_subscription(value)
            self._schedule.append((e.sample(period), e, value))

    def _apply_switches(self):
        """Before the step from sample k: the entries due at k, through the node's own set."""
        while self._schedule and self.plant.k >= self._schedule[0][0]:
            _, entry, value = self._schedule.pop(0)
            result = self.set_parameters([Parameter(entry.name, value=value)])[0]
            if not result.successful:
                self.get_logger().error(f"switch {entry.text} refused: {result.reason}")

    def _watch_sources(self):
        """10 Hz: strict mode's check, and a warning for each new writer beside the topic's owner."""
        if self.strict:
            self._check_sources()
        n = self.sub_command.get_publisher_count()
        if n == self._writers_counted:
            return
        self._writers_counted = n
        topic = self.sub_command.topic_name
        owner = topic.rsplit("/", 1)[0]
        for name, gid in self._command_writers():
            if "_NODE_NAME_UNKNOWN_" in name:  # discovery has the writer, not yet its node's name
                self._writers_counted = -1  # look again at the next check
                continue
            if gid in self._writers_seen:
                continue
            self._writers_seen[gid] = name
            if name != owner or sum(v == owner for v in self._writers_seen.values()) > 1:
                what = "refused (strict)" if self.strict else "obeyed like the controller's"
                self.get_logger().warning(
                    f"another writer on {topic}: {name} (GID {gid[:16]}…); its commands are {what}"
                )

    def _command_writers(self):
        """(node, endpoint GID as hex) of every writer on the command topic, sorted."""
        topic = self.sub_command.topic_name
        return sorted(
            (f"{i.node_namespace.rstrip('/')}/{i.node_name}", bytes(i.endpoint_gid).hex())
            for i in self.get_publishers_info_by_topic(topic)
        )

    def _command_publishers(self):
        return [name for name, _ in self._command_writers()]

    def _arm_strict(self):
        """Strict mode set (again): forget the pinned writer; the next rightful one is pinned."""
        self._pinned_gid = None
        self._check_sources()

    def _check_sources(self):
        """Strict mode: the only writer on the command topic must be the node owning it
        (``/<ns>/<node>/torque_command`` belongs to ``/<ns>/<node>``), and the very writer
        (GID) seen first since strict mode was set. Re-checked at 10 Hz and whenever the
        number of matched publishers changes."""
        owner = self.sub_command.topic_name.rsplit("/", 1)[0]
        self._owner = owner
        self._matched = self.sub_command.get_publisher_count()
        writers = self._command_writers()
        # the graph must show every matched writer (right after a match it may not yet)
        ok = [name for name, _ in writers] == [owner] and self._matched == len(writers)
        problem = "" if ok else ("no writer" if not writers else "not only the owner")
        if ok and self.strict:
            gid = writers[0][1]
            if self._pinned_gid is None:
                self._pinned_gid = gid
            elif gid != self._pinned_gid:
                ok, problem = (
                    False,
                    f"the writer of {owner} changed (GID {gid[:16]}… is not the pinned {self._pinned_gid[:16]}…)",
                )
        self._sources_ok, self._source_problem = ok, problem

    def _on_command(self, msg):
        command, reason = check_vector(msg.data, self.robot["n"], self.command_bound)
        if self.strict and not reason:
            if self.sub_command.get_publisher_count() != self._matched:
                self._check_sources()
            if not self._sources_ok:
                reason = "source"
        if reason:
            log_rejection(self, self.rejections, "command", reason)
            return
        self.rejections.accept()
        self.command = command
        if self.watchdog.feed():
            self.get_logger().warning("commands are back: drives enabled again", throttle_duration_sec=1.0)
        if self.mode == "lockstep" and self.started and self._may_step():
            self.plant.step(self.draws.noisy_command(self.command))
            if self.rate_factor > 0:
                self._pace_until(self._wall0 + self.plant.t_s / self.rate_factor)
            else:
                self._publish_sample()

    def _may_step(self):
        if self._schedule and self.enabled:
            self._apply_switches()
        return self.enabled and (self.max_samples == 0 or self.plant.k < self.max_samples)

    def _on_tick(self):
        self.meter.tick()
        if not self._tick_runs():
            return
        if self.watchdog.tick():
            self.get_logger().error(
                f"no valid command for {self.watchdog.since} samples: drives disabled (zero torque); "
                f"{self.watchdog.trips} trips so far",
                throttle_duration_sec=1.0,
            )
        may_step = self._may_step()  # (a switch due now applies first)
        command = self.command * 0.0 if self.watchdog.tripped else self.command
        if may_step:
            self.plant.step(self.draws.noisy_command(command))
        self._publish_sample()

    def _tick_runs(self) -> bool:
        """Realtime: whether this tick steps (and publishes) a sample of the run.

        Braked: only with ``publish_braked`` (the held sample again). Once enabled, the first
        tick publishes sample 0 when the outputs are matched (without ``publish_braked``) and
        steps nothing; after sample N nothing more goes out and the watchdog rests.
        """
        if not self.enabled:
            if self.publish_braked:
                self._publish_sample()
            elif not self._sample0_out:
                self._publish_counts()  # the estimator and controller run on the braked counts
            return False
        if not self._sample0_out:
            if self.publish_braked or self._outputs_matched():
                self._sample0_out = True
                if self.plant.k == 0 and not self.publish_braked:
                    self._publish_sample()
                    return False
            else:
                return False
        if self.max_samples and self.plant.k >= self.max_samples:
            if not self._run_over:
                self._run_over = True
                self.diagnostics.publish()  # the final account of the run, at once
            return False
        return True

    def _outputs_matched(self) -> bool:
        """The counts and truth writers matched by every reader, and a command writer matched."""
        return (
            self.pub_counts.get_subscription_count() >= 1 + self.observers
            and self.pub_truth.get_subscription_count() >= self.observers
            and self.sub_command.get_publisher_count() >= 1
        )

    def _report(self):
        topic = self.sub_command.topic_name
        pubs = self._command_publishers()
        if len(pubs) > 1 and len(pubs) != self._publishers_seen:
            self.get_logger().warning(f"{len(pubs)} publishers on {topic}: {', '.join(pubs)}")
        self._publishers_seen = len(pubs)
        values = {
            "command_topic": topic,
            "command_publishers": len(pubs),
            "command_publisher_nodes": " ".join(pubs),
            "drive_enabled": self.enabled,
            "strict_command_source": self.strict,
            "strict_pinned_gid": self._pinned_gid or "",
            "command_writers_seen": " ".join(sorted(set(self._writers_seen.values()))),
            **self.rejections.values(),
            **self.watchdog.values(),
        }
        if self.watchdog.tripped:
            extra = f"; {len(pubs)} publishers on {topic}: {' '.join(pubs)}" if len(pubs) > 1 else ""
            if self.strict and self._source_problem.startswith("the writer"):
                extra += f"; {self._source_problem}"
            return (
                2,
                f"no valid command for {self.watchdog.since} samples: drives disabled (zero torque){extra}",
                values,
            )
        if len(pubs) > 1 or (self.strict and pubs and pubs != [self._owner]):
            what = "refused (strict)" if self.strict else "accepted"
            return 1, f"{len(pubs)} publishers on the command topic {topic}: {' '.join(pubs)}; commands {what}", values
        if self.strict and self._source_problem.startswith("the writer"):
            return (
                1,
                f"{self._source_problem}: commands refused (strict); set strict_command_source again "
                "to accept the new writer",
                values,
            )
        if self.rejections.total:
            return (
                1,
                f"{self.rejections.total} malformed commands dropped (last: {self.rejections.last_reason})",
                values,
            )
        return 0, "ok", values

    def _publish_sample(self):
        p = self.plant
        t_ns = contract.sample_time_ns(p.k, self.plant.dt_s)
        if self.mode == "lockstep":
            self.out_clock.publish(self.enc_clock.encode(t_ns))
        self.pub_truth.publish(self.enc_truth.encode(t_ns, p.q.tolist(), p.qd.tolist(), p.tau_applied.tolist()))
        self._publish_counts()

    def _publish_counts(self):
        self.pub_counts.publish(self.enc_counts.encode(quantize(self.plant.q, self.robot["counts_per_rev"]).tolist()))

    def _lockstep_start(self):
        if self.enabled and self._outputs_matched() and self.pub_clock.get_subscription_count() >= self.observers:
            self._start_timer.cancel()
            self.started = True
            self._wall0 = time.monotonic()
            self._publish_sample()

    def _pace_until(self, wall_s):
        delay = wall_s - time.monotonic()
        if delay <= 0:
            self._publish_sample()
            return

        def fire():
            self._pace.cancel()
            self.destroy_timer(self._pace)
            self._publish_sample()

        self._pace = self.create_timer(delay, fire, clock=self._wall)

    @staticmethod
    def _check_values(values):
        """The plant's rule beyond its table: the command topic must be a valid topic name."""
        topic = values["command_topic"]
        try:
            validate_full_topic_name(topic if topic.startswith("/") else "/" + topic)
        except (InvalidTopicNameException, AttributeError) as exc:
            return f"command_topic: {exc}"
        return None

    def _apply(self, values, names):
        """Post-set: the new command topic, true gravity, drive state or strict mode, at once."""
        if "command_topic" in names:
            self._subscribe(values["command_topic"])
            self.get_logger().info(f"commands now from {values['command_topic']}")
        if "gravity_nm" in names:
            self.plant.model.gravity_nm = np.asarray(values["gravity_nm"], dtype=float)
        if "enabled" in names:
            self.enabled = values["enabled"]
        if "strict_command_source" in names:
            self.strict = values["strict_command_source"]
            self._arm_strict()


def main(args=None):
    sys.exit(run_node(RobotSimNode, args))


if __name__ == "__main__":
    main()
