"""controller_node: estimated state in, saturated torque out.

One command per accepted estimate, computed on its arrival (both modes): the rig's loop
computes the torque of sample k from sample k's reading, and a free-running timer would
instead race the estimate (its phase, random from run to run, decided whether a command
used sample k or k − 1: 89–95 % fresh in ``rig bench`` before this, 99+ % after).
``mode: realtime`` adds a 400 Hz timer that is the watchdog's clock (below).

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
import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from rig.base import cdr, contract
from rig.base.errors import ConfigError
from rig.base.guard import Rejections, Watchdog, check_vector
from rig.base.timing import PeriodMeter
from rig.runtime.parameters import LiveParameters, declare, declare_rows, run_mode
from rig.runtime.ros_main import Diagnostics, HoldUntilMatched, log_rejection, run_node

from . import user_law
from .guarded import Guard
from .parameters import SETTINGS, TABLE
from .settings import check, describe, regulator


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
        reason = check(values, self.robot)
        if reason:
            name, _, problem = reason.partition(": ")
            raise ConfigError("parameters of " + self.get_fully_qualified_name(), name, problem)
        self.regulator = regulator(values, self.robot)
        self.regulator.warm()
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
        if self.lockstep:
            self.out_torque = HoldUntilMatched(self, self.pub_torque, 1 + observers)
            self.out_raw = HoldUntilMatched(self, self.pub_raw, observers)
        else:
            self.out_torque, self.out_raw = self.pub_torque, self.pub_raw
            self.create_timer(self.robot["sample_period_s"], self._on_timer)
        # Realtime: the period error of the state callback (the law's beat), measured in the node.
        self.meter = None if self.lockstep else PeriodMeter(self.robot["sample_period_s"], "state callback")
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
        if self.meter is not None:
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
        if self.watchdog.feed():
            self.get_logger().warning("state is fresh again: commanding", throttle_duration_sec=1.0)
        # The law runs on every accepted state, as the rig's loop runs on every encoder
        # reading: the command of sample k leaves as soon as sample k's state is in.
        self._on_tick()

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
        out = self.guard.command(self.regulator, self.q, self.qd)
        if out is None:  # a user law gave no usable torque: withheld, the plant's watchdog takes over
            return
        tau, raw = out
        self.out_raw.publish(self.enc.encode(raw.tolist()))
        self.out_torque.publish(self.enc.encode(tau.tolist()))

    @property
    def values(self) -> dict:
        """The law's settings in force (``law``, ``target_deg``, every gain)."""
        return {name: self.settings.values[name] for name in (*SETTINGS, *(r.name for r in user_law.rows()))}

    def _apply(self, values, names):
        """Post-set: the next sample uses the new law, target and gains."""
        old_law = self.regulator.law
        self.regulator = regulator(values, self.robot)
        if values["law"] != old_law:
            self.get_logger().info(f"law {old_law} -> {values['law']}")
        self._publish_status()

    def _publish_status(self):
        self.pub_status.publish(String(data=json.dumps(describe(self.values))))


def main(args=None):
    sys.exit(run_node(ControllerNode, args))


if __name__ == "__main__":
    main()
