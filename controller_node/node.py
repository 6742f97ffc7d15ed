"""controller_node: estimated state in, saturated torque out.

One command per accepted estimate, computed on its arrival (both modes): the rig's loop
computes the torque of sample k from sample k's reading, and a free-running timer would
instead race the estimate (its phase, random from run to run, decided whether a command
used sample k or k − 1: 89–95 % fresh in ``rig bench`` before this, 99+ % after).
``mode: realtime`` adds a 400 Hz timer that is the watchdog's clock (below). With
``trigger: timer`` (realtime only, controller_node/trigger.py) that timer, started
``trigger_phase_s`` after the first state, computes the command from the freshest state
not used yet instead.

Parameters (``controller_node/parameters.py``, ``docs/parameters.md``): ``robot``
(read-only), ``law``, ``target_deg`` and the gains ``<group>.<name>`` of
:data:`controller_node.parameters.GAIN_PARAMETERS`. A set is validated as a whole in the
on-set callback (each value against its row, then :func:`controller_node.settings.check`;
rejected with its reason, leaving the node as it was) and applied in the post-set
callback: the next sample uses it.

Guards (rig/base/guard.py): a state whose position or velocity has the wrong length, a NaN or
Inf, or beyond ``max_position_rad`` / ``max_speed_rad_s`` is dropped and counted. In
realtime, when no state has been accepted for ``state_timeout_samples`` of its own ticks,
the controller reports the stale input and counts each further tick as a withheld
command (it never re-sends a command from an old state), so the plant's watchdog takes
over; it commands again at the next fresh state. /diagnostics ~1 Hz.

User laws (controller_node/user_law.py, docs/your_controller.md): at start-up, before their
parameters are declared, the node loads every ``dd_rig.laws`` entry point and the laws its
``law`` and ``laws`` name (one that cannot be loaded: one line, exit 2); a runtime ``law`` set
chooses among those only. Each command goes through :class:`controller_node.guarded.Guard`:
a user law's torque that is not n finite numbers is withheld (reported on /diagnostics,
one log line per episode) and the node commands again when the law does.
"""

import json
import struct
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from rig.base import cdr, contract
from rig.base import switches as sw
from rig.base.errors import ConfigError
from rig.base.guard import Rejections, Watchdog, check_vector
from rig.base.timing import PeriodMeter
from rig.runtime.parameters import LiveParameters, declare, declare_rows, run_mode
from rig.runtime.ros_main import Diagnostics, HoldUntilMatched, WhenRead, log_rejection, run_node

from . import user_law
from .guarded import Guard
from .parameters import SETTINGS, TABLE
from .settings import check, describe, regulator
from .trigger import FreshState, mode_reason


class ControllerNode(Node):
    def __init__(self):
        super().__init__(contract.CONTROLLER_NODE)
        self.robot, values = self._declare_with_user_laws()
        self.lockstep, observers, qos = run_mode(values)
        self.max_q, self.max_qd = values["max_position_rad"], values["max_speed_rad_s"]
        self.rejections = Rejections()
        self.watchdog = Watchdog(0 if self.lockstep else values["state_timeout_samples"])
        self.withheld = 0
        self.guard = Guard(self._say)
        reason = check(values, self.robot) or _trigger_reason(values, self.lockstep)
        if reason:
            name, _, problem = reason.partition(": ")
            raise ConfigError("parameters of " + self.get_fully_qualified_name(), name, problem)
        self.regulator = regulator(values, self.robot)
        self.regulator.warm()
        self._init_switches(values)
        self.settings = LiveParameters(
            self, TABLE, self.robot, values, check=lambda proposed: check(proposed, self.robot), apply=self._apply
        )

        self.pub_torque = self.create_publisher(Float64MultiArray, contract.CONTROLLER_TORQUE, qos)
        self.pub_raw = self.create_publisher(Float64MultiArray, contract.CONTROLLER_TORQUE_RAW, qos)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_status = self.create_publisher(String, contract.CONTROLLER_STATUS, latched)
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_state, qos)
        self.q = self.qd = None
        self.enc = cdr.MultiArrayEncoder(self.robot["n"], "float64")  # rig/base/cdr.py
        # torque_raw goes out only while someone reads it (the bag): no reader in the loop.
        hold = self.lockstep and observers
        self.out_raw = HoldUntilMatched(self, self.pub_raw, observers) if hold else WhenRead(self.pub_raw)
        if self.lockstep:
            self.out_torque = HoldUntilMatched(self, self.pub_torque, 1 + observers)
        else:
            self.out_torque = self.pub_torque
            self.watchdog_timer = self.create_timer(self.robot["sample_period_s"], self._on_timer)
        # trigger timer: the freshest state waits for the controller's own beat (controller_node/trigger.py)
        self.fresh = FreshState() if values["trigger"] == "timer" else None
        self.trigger_phase_s, self.trigger_timer = values["trigger_phase_s"], None
        # Realtime: the period error of the law's beat (state callback or trigger timer), measured in the node.
        beat = "state callback" if self.fresh is None else "trigger timer"
        self.meter = None if self.lockstep else PeriodMeter(self.robot["sample_period_s"], beat)
        self.diagnostics = Diagnostics(self, f"{contract.CONTROLLER_NODE}: state input", self._report, meter=self.meter)
        self._publish_status()

    def _declare_with_user_laws(self):
        """Declare the table; load the entry points and the user laws ``law`` and ``laws`` name (start-up
        is the only time a law is imported: controller_node/user_law.py) and declare their parameters."""
        where = "parameters of " + self.get_fully_qualified_name()
        user_law.load_entry_points(where)
        robot, values = declare(self, TABLE.opened())
        user_law.load_named(values, where)
        values.update(declare_rows(self, user_law.rows(), robot))
        return robot, values

    def _say(self, level, text):
        """The one log line of a user law's fault episode (controller_node/guarded.py)."""
        if level == "error":  # rclpy: one severity per call site
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)

    def _on_state(self, msg):
        if self.meter is not None and self.fresh is None:
            self.meter.tick()
        n = self.robot["n"]
        q, reason = check_vector(msg.position, n, self.max_q)
        if q is not None:
            qd, reason = check_vector(msg.velocity, n, self.max_qd)
        if reason:
            log_rejection(self, self.rejections, "state", reason)
            return
        self.rejections.accept()
        self.q, self.qd = q, qd
        self._stamp_ns = contract.stamp_to_ns(msg.header.stamp)
        if self._schedule and self._switch_due(self._stamp_ns):
            self._switch()
        if self.watchdog.feed():
            self.get_logger().warning("state is fresh again: commanding", throttle_duration_sec=1.0)
        if self.fresh is not None:
            self._hold_for_timer(q, qd)
            return
        # The law runs on every accepted state, as the rig's loop runs on every encoder
        # reading: the command of sample k leaves as soon as sample k's state is in.
        self._on_tick()

    def _hold_for_timer(self, q, qd):
        """trigger timer: keep the state for the next beat; the first one starts the beat,
        ``trigger_phase_s`` from now (a one-shot timer, then the 400 Hz one, which also
        clocks the watchdog from then on)."""
        self.fresh.put(q, qd)
        if self.trigger_timer is None:
            self.trigger_timer = self.create_timer(max(self.trigger_phase_s, 1e-6), self._start_beat)

    def _start_beat(self):
        self.destroy_timer(self.trigger_timer)
        self.destroy_timer(self.watchdog_timer)
        self.trigger_timer = self.create_timer(self.robot["sample_period_s"], self._on_beat)
        self._on_beat()

    def _on_beat(self):
        """trigger timer: the command from the freshest state not used yet, if there is one."""
        self.meter.tick()
        self._on_timer()
        state = self.fresh.take()
        if state is not None and not self.watchdog.tripped:
            self._command(*state)

    def _on_timer(self):
        """Realtime: the watchdog's 400 Hz clock. No state for state_timeout_samples ticks is
        reported (ERROR on /diagnostics); every tick without one after that counts as a
        withheld command (the controller never re-sends a command from an old state)."""
        if self.watchdog.tick():
            self.get_logger().error(
                f"state stale for {self.watchdog.since} samples: withholding commands; "
                f"{self.watchdog.trips} times so far",
                throttle_duration_sec=1.0,
            )
        if self.watchdog.tripped:
            self.withheld += 1

    def _report(self):
        values = {**self.rejections.values(), **self.watchdog.values(), "commands_withheld": self.withheld}
        values.update(self.guard.values())
        if self.fresh is not None:
            values.update(self.fresh.values())
        if self.guard.report() is not None:
            return (*self.guard.report(), values)
        if self.watchdog.tripped:
            return 2, f"state stale for {self.watchdog.since} samples: commands withheld", values
        if self.rejections.total:
            return 1, f"{self.rejections.total} malformed states dropped (last: {self.rejections.last_reason})", values
        return 0, "ok", values

    def _on_tick(self):
        if self.q is None:
            return
        self._command(self.q, self.qd)

    def _command(self, q, qd):
        out = self.guard.command(self.regulator, q, qd)
        if out is None:  # a user law gave no usable torque: withheld, the plant's watchdog takes over
            return
        tau, raw = out
        self.out_raw.publish(self.enc.encode(raw.tolist()))
        self.out_torque.publish(self.enc.encode(tau.tolist()))
        if self._status_due:
            self._publish_status(self._stamp_ns)

    @property
    def values(self) -> dict:
        """The law's settings in force (``law``, ``target_deg``, every gain)."""
        return {name: self.settings.values[name] for name in (*SETTINGS, *(r.name for r in user_law.rows()))}

    def _apply(self, values, names):
        """Post-set: the next sample uses the new law, target and gains (a regulator the
        schedule built before the run, or one built now: a few µs, no compilation); the
        status, stamped with that sample's state, goes out with its command."""
        if not set(names) & set(self.values):  # the law's settings, a user law's rows included
            return
        old_law = self.regulator.law
        prebuilt, self._prebuilt = self._prebuilt, None
        self.regulator = prebuilt if prebuilt is not None else regulator(values, self.robot)
        if values["law"] != old_law:
            self._log_later(f"law {old_law} -> {values['law']}")
        self._status_due = True

    def _publish_status(self, stamp_ns=None):
        """The settings in force; ``stamp_ns``: the stamp of the first state they act on."""
        status = describe(self.values)
        if stamp_ns is not None:
            status["stamp_ns"] = int(stamp_ns)
        self._status_due = False
        self.pub_status.publish(String(data=json.dumps(status)))

    # -- the switch schedule (rig/base/switches.py) -------------------------------------

    def _init_switches(self, values):
        """The controller's entries of ``switches``, each with its regulator built (and warm) now."""
        self._status_due, self._prebuilt, self._stamp_ns = False, None, 0
        self._logs = [f"switch schedule: {values['switches'] or 'none'}"]  # the first line warms the logger
        self.create_timer(1.0, self._flush_logs, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._plant_k = -1
        try:
            entries = sw.of_node(sw.parse_schedule(values["switches"]), contract.CONTROLLER_NODE)
        except ValueError as exc:
            raise ConfigError("parameters of " + self.get_fully_qualified_name(), "switches", str(exc)) from None
        period = self.robot["sample_period_s"]
        settings, self._schedule = dict(values), []
        for e in entries:
            row = TABLE.get(e.name)
            value = sw.typed(e.value, row.type if row else None)
            settings[e.name] = value
            reason = check(settings, self.robot) if row and e.name in SETTINGS else f"{e.name}: not a setting"
            if reason:
                raise ConfigError("parameters of " + self.get_fully_qualified_name(), "switches", reason)
            built = regulator(settings, self.robot)
            built.warm()
            self._schedule.append((e.sample(period), e, value, built))
        if self._schedule and not self.lockstep:
            # Realtime: the estimate has a wall stamp; the plant's sample counter is the
            # stamp k·T of its truth topic, read raw (8 bytes of the header, no decoding).
            self.create_subscription(
                JointState,
                contract.TRUE_JOINT_STATES,
                self._on_plant_sample,
                contract.rig_qos(contract.QOS_DEPTH),
                raw=True,
            )

    def _on_plant_sample(self, data: bytes) -> None:
        sec, nanosec = struct.unpack_from("<iI", data, 4)  # CDR: 4-byte encapsulation, then header.stamp
        self._plant_k = round((sec * 1_000_000_000 + nanosec) / (self.robot["sample_period_s"] * 1e9))

    def _switch_due(self, stamp_ns: int) -> bool:
        """Whether the next entry is due at this state: lockstep, its stamp is k·T, due from
        k ≥ K; realtime, once the plant has published sample K (its truth stamped K·T)."""
        if self.lockstep:
            return stamp_ns >= contract.sample_time_ns(self._schedule[0][0], self.robot["sample_period_s"])
        return self._plant_k >= self._schedule[0][0]

    def _switch(self):
        """Apply the due entry to the state just accepted, through the node's own set (no service)."""
        t0 = time.perf_counter()
        _, entry, value, built = self._schedule.pop(0)
        self._prebuilt = built
        result = self.set_parameters([Parameter(entry.name, value=value)])[0]
        if not result.successful:
            self._prebuilt = None
            self._log_later(f"switch {entry.text} refused: {result.reason}")
            return
        where = f"state stamped {self._stamp_ns} ns" if self.lockstep else f"plant's sample {self._plant_k}"
        self._log_later(f"switch {entry.text} at the {where} ({1e3 * (time.perf_counter() - t0):.2f} ms)")

    def _log_later(self, text: str) -> None:
        """Log from the 1 Hz timer, not from the sample path: rclpy's logger finds its caller
        with ``inspect`` (it reads source files: 0.2–0.4 ms a line, 27–50 ms the first time
        from a callback, which stalled the 400 Hz loop past the plant's watchdog)."""
        self._logs.append(text)

    def _flush_logs(self) -> None:
        logs, self._logs = self._logs, []
        for text in logs:
            self.get_logger().info(text)


def _trigger_reason(values, lockstep):
    reason = mode_reason(values["trigger"], lockstep)
    return f"trigger: {reason}" if reason else None


def main(args=None):
    sys.exit(run_node(ControllerNode, args))


if __name__ == "__main__":
    main()
