"""encoder_node: encoder counts in, estimated joint states (rad, rad/s) out.

Parameters: ``robot`` (read-only; the counts per revolution and T come from its file),
``mode`` (realtime | lockstep). Each counts message is one sample: it is converted and
published at once. The estimate is stamped with the node's clock in realtime, and
with k·T (k = samples received) in lockstep, so that a lockstep run's payloads are
the same bytes every time.
"""

import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32MultiArray

from rig import contract
from rig.robots import load_robot
from rig.ros_main import HoldUntilMatched, declare_lockstep, run_node

from .estimator import BackwardDifference


class EncoderNode(Node):
    def __init__(self):
        super().__init__(contract.ESTIMATOR_NODE)
        name = self.declare_parameter(
            "robot", "buap_3dof", ParameterDescriptor(description="robot file", read_only=True)).value
        robot = load_robot(name)
        self.lockstep, observers, qos = declare_lockstep(self)
        self.n = robot["n"]
        self.estimator = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])
        self.pub = self.create_publisher(JointState, contract.JOINT_STATES, qos)
        self.out = HoldUntilMatched(self, self.pub, 1 + observers) if self.lockstep else self.pub
        self.k = 0
        self.create_subscription(Int32MultiArray, contract.ENCODER_COUNTS, self._on_counts, qos)
        self.msg = JointState(name=list(robot["joint_names"]))

    def _on_counts(self, msg):
        if len(msg.data) != self.n:
            return
        q, v = self.estimator.update(msg.data)
        m = self.msg
        if self.lockstep:
            contract.ns_to_stamp(round(self.k * self.estimator.period_s * 1e9), m.header.stamp)
        else:
            m.header.stamp = self.get_clock().now().to_msg()
        self.k += 1
        m.position, m.velocity = q.tolist(), v.tolist()
        self.out.publish(m)


def main(args=None):
    sys.exit(run_node(EncoderNode, args))


if __name__ == "__main__":
    main()
