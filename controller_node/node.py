"""controller_node: estimated state in, saturated torque out.

One command per accepted estimate, computed on its arrival (both modes): the rig's loop
computes the torque of sample k from sample k's reading, and a free-running timer would
instead race the estimate (its phase, random from run to run, decided whether a command
used sample k or k − 1: 89–95 % fresh in ``rig bench`` before this, 99+ % after).
``mode: realtime`` adds a 400 Hz timer that is the watchdog's clock (below).

Parameters: ``robot`` (read-only), ``law``, ``target_deg`` and the gains
``<group>.<name>`` of :data:`controller_node.settings.GAIN_PARAMETERS`. A set is
validated as a whole in the on-set callback (rejected with its reason, leaving the
node as it was) and applied in the post-set callback: the next sample uses it.

Guards (rig/base/guard.py): a state whose position or velocity has the wrong length, a NaN or
Inf, or beyond ``max_position_rad`` / ``max_speed_rad_s`` is dropped and counted. In
realtime, when no state has been accepted for ``state_timeout_samples`` of its own ticks,
the controller reports the stale input and counts each further tick as a withheld
command (it never re-sends a command from an old state), so the plant's watchdog takes
over; it commands again at the next fresh state. /diagnostics ~1 Hz.
"""

import json
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from rig.base import cdr, contract
from rig.base.robots import load_robot
from rig.base.errors import ConfigError
from rig.base.guard import Rejections, Watchdog, check_vector
from rig.runtime.ros_main import Diagnostics, HoldUntilMatched, declare_lockstep, log_rejection, run_node
from rig.base.timing import PeriodMeter

from .settings import GAIN_PARAMETERS, check, describe, regulator


class ControllerNode(Node):
    def __init__(self):
        super().__init__(contract.CONTROLLER_NODE)
        robot_name = self.declare_parameter(
            "robot", "buap_3dof", ParameterDescriptor(description="robot file name", read_only=True)).value
        self.robot = load_robot(robot_name)
        n = self.robot["n"]
        self.declare_parameter("law", "he1", ParameterDescriptor(description="control law"))
        self.declare_parameter("target_deg", [0.0] * n, ParameterDescriptor(description="q_d [deg]"))
        for name in GAIN_PARAMETERS:
            self.declare_parameter(name, [0.0] * n, ParameterDescriptor(description=f"gain {name}, per joint"))
        self.lockstep, observers, qos = declare_lockstep(self)
        ro = dict(read_only=True)
        self.max_q = self.declare_parameter("max_position_rad", 1e4, ParameterDescriptor(
            description="drop states with |q| beyond this", **ro, floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=1e9)])).value
        self.max_qd = self.declare_parameter("max_speed_rad_s", 1e3, ParameterDescriptor(
            description="drop states with |q̇| beyond this", **ro, floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=1e9)])).value
        timeout = self.declare_parameter("state_timeout_samples", 20, ParameterDescriptor(
            description="realtime: withhold commands when the state is older than this many samples (0: off)",
            **ro, integer_range=[IntegerRange(from_value=0, to_value=1_000_000)])).value
        self.rejections = Rejections()
        self.watchdog = Watchdog(0 if self.lockstep else timeout)
        self.withheld = 0
        self.values = {name: self.get_parameter(name).value for name in ("law", "target_deg", *GAIN_PARAMETERS)}
        reason = check(self.values, self.robot)
        if reason:
            raise ConfigError("parameters of " + self.get_fully_qualified_name(), "-", reason)
        self.regulator = regulator(self.values, self.robot)
        self.regulator.warm()
        self._pending = None
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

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
        self.diagnostics = Diagnostics(self, f"{contract.CONTROLLER_NODE}: state input", self._report,
                                       meter=self.meter)
        self._publish_status()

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
            self.get_logger().error(f"state stale for {self.watchdog.since} samples: withholding commands; "
                                    f"{self.watchdog.trips} times so far", throttle_duration_sec=1.0)
        if self.watchdog.tripped:
            self.withheld += 1

    def _report(self):
        values = {**self.rejections.values(), **self.watchdog.values(), "commands_withheld": self.withheld}
        if self.watchdog.tripped:
            return 2, f"state stale for {self.watchdog.since} samples: commands withheld", values
        if self.rejections.total:
            return 1, f"{self.rejections.total} malformed states dropped (last: {self.rejections.last_reason})", \
                values
        return 0, "ok", values

    def _on_tick(self):
        if self.q is None:
            return
        tau, raw = self.regulator.command(self.q, self.qd)
        self.out_raw.publish(self.enc.encode(raw.tolist()))
        self.out_torque.publish(self.enc.encode(tau.tolist()))

    def _validate(self, params):
        proposed = dict(self.values)
        for p in params:
            if p.name in proposed:
                proposed[p.name] = p.value
        reason = check(proposed, self.robot)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self._pending = (proposed, regulator(proposed, self.robot))
        return SetParametersResult(successful=True)

    def _apply(self, params):
        if self._pending is None:
            return
        old_law = self.values["law"]
        self.values, self.regulator = self._pending
        self._pending = None
        if self.values["law"] != old_law:
            self.get_logger().info(f"law {old_law} -> {self.values['law']}")
        self._publish_status()

    def _publish_status(self):
        self.pub_status.publish(String(data=json.dumps(describe(self.values))))


def main(args=None):
    sys.exit(run_node(ControllerNode, args))


if __name__ == "__main__":
    main()
