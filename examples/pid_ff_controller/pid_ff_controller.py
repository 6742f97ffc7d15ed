#!/usr/bin/env python3
"""A controller node of your own: PID with gravity feedforward, beside the dd_rig emulator.

It uses rclpy, std_msgs, sensor_msgs, PyYAML and the rig's documented contract
(docs/architecture.md, "The controller contract") and nothing of the dd_rig code, so the
same steps hold for a node in C++ or any other language:

* subscribe to ``/joint_states`` (sensor_msgs/JointState: q [rad], q̇ [rad/s], one message
  per 2.5 ms sample), QoS reliable, keep last 10, volatile;
* answer each of them with one ``~/torque_command`` (std_msgs/Float64MultiArray: τ [N·m],
  one value per joint, finite, within the torque limits), same QoS;
* the plant takes it once it is told to: ``rig param set robot_sim_node command_topic
  /pid_ff_controller/torque_command``.

The law, per joint i, with e = q_d − q [rad]::

    τ_i = sat_i( ĝ_i(q) + Kp_i e_i + Ki_i ∫ e_i dt − Kd_i q̇_i ),   |τ_i| ≤ τmax_i

ĝ(q) = [0, a sin q2 + b sin(q2 + q3), b sin(q2 + q3)] with (a, b) = ``nominal_gravity_nm``
of the robot file; the integral advances by one sample period ``sample_period_s`` per
message and only while the output is not saturated (no windup). The robot file (a
YAML, ``robot_file`` parameter) gives the joint count, the limits, the period and (a, b).

Run it (from the repository, beside ``rig run`` or any graph on the same domain)::

    python examples/pid_ff_controller/pid_ff_controller.py --ros-args \
        --params-file examples/pid_ff_controller/params.yaml -p robot_file:=config/robots/buap_3dof.yaml
"""

from __future__ import annotations

import math
import sys

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

NODE_NAME = "pid_ff_controller"
#: The contract's QoS of every rig topic.
RIG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


class PidFeedforward:
    """The law, without ROS: one torque vector [N·m] per (q [rad], q̇ [rad/s]) sample.

    Parameters
    ----------
    robot : dict
        The robot file as YAML data (``joints.torque_limit_nm``, ``nominal_gravity_nm``,
        ``sample_period_s``).
    target_rad, kp_nm_per_rad, ki_nm_per_rad_s, kd_nms_per_rad : sequence of float, shape (n,)
    """

    def __init__(self, robot: dict, target_rad, kp_nm_per_rad, ki_nm_per_rad_s, kd_nms_per_rad):
        self.limit_nm = [float(v) for v in robot["joints"]["torque_limit_nm"]]
        self.a_nm, self.b_nm = (float(v) for v in robot["nominal_gravity_nm"])
        self.period_s = float(robot["sample_period_s"])
        n = len(self.limit_nm)
        for name, v in (("target", target_rad), ("kp", kp_nm_per_rad), ("ki", ki_nm_per_rad_s), ("kd", kd_nms_per_rad)):
            if len(v) != n:
                raise ValueError(f"{name}: {n} values expected, got {len(v)}")
        self.target_rad = list(target_rad)
        self.kp, self.ki, self.kd = list(kp_nm_per_rad), list(ki_nm_per_rad_s), list(kd_nms_per_rad)
        self.integral = [0.0] * n  # ∫ e dt [rad·s]

    def gravity_nm(self, q) -> list:
        """ĝ(q) of the 3-DOF arm [N·m]."""
        g3 = self.b_nm * math.sin(q[1] + q[2])
        return [0.0, self.a_nm * math.sin(q[1]) + g3, g3]

    def torque(self, q, qd) -> list:
        """τ [N·m] for this sample; advances the integral by one period where unsaturated."""
        g = self.gravity_nm(q)
        out = []
        for i, limit in enumerate(self.limit_nm):
            e = self.target_rad[i] - q[i]
            unsat = g[i] + self.kp[i] * e + self.ki[i] * self.integral[i] - self.kd[i] * qd[i]
            if abs(unsat) < limit:
                self.integral[i] += e * self.period_s
            out.append(max(-limit, min(limit, unsat)))
        return out


class PidFeedforwardNode(Node):
    """/joint_states in, ~/torque_command out: one command per estimate."""

    def __init__(self):
        super().__init__(NODE_NAME)
        robot_file = self.declare_parameter("robot_file", "config/robots/buap_3dof.yaml").value
        target_deg = self.declare_parameter("target_deg", [0.0, 0.0, 0.0]).value
        gains = [
            self.declare_parameter(name, [0.0, 0.0, 0.0]).value
            for name in ("kp_nm_per_rad", "ki_nm_per_rad_s", "kd_nms_per_rad")
        ]
        with open(robot_file) as f:
            robot = yaml.safe_load(f)
        self.law = PidFeedforward(robot, [math.radians(v) for v in target_deg], *gains)
        self.n = len(self.law.limit_nm)
        self.msg = Float64MultiArray()
        self.pub = self.create_publisher(Float64MultiArray, "~/torque_command", RIG_QOS)
        self.create_subscription(JointState, "/joint_states", self.on_state, RIG_QOS)
        self.get_logger().info(f"target {list(target_deg)} deg; commands on {self.pub.topic_name}")

    def on_state(self, msg: JointState) -> None:
        if len(msg.position) != self.n or len(msg.velocity) != self.n:
            return  # malformed: no command (the plant holds the last one, then its watchdog takes over)
        tau = self.law.torque(list(msg.position), list(msg.velocity))
        if all(math.isfinite(t) for t in tau):
            self.msg.data = tau
            self.pub.publish(self.msg)


def main(args=None) -> int:
    rclpy.init(args=args)
    node = PidFeedforwardNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
