"""encoder_node: encoder counts in, estimated joint states (rad, rad/s) out.

Parameter: ``robot`` (read-only; the counts per revolution and T come from its file).
Each counts message is one sample: it is converted and published at once.
"""

import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32MultiArray

from rig import contract
from rig.robots import load_robot
from rig.ros_main import run_node

from .estimator import BackwardDifference


class EncoderNode(Node):
    def __init__(self):
        super().__init__(contract.ESTIMATOR_NODE)
        name = self.declare_parameter(
            "robot", "buap_3dof", ParameterDescriptor(description="robot file", read_only=True)).value
        robot = load_robot(name)
        self.n = robot["n"]
        self.estimator = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])
        qos = contract.rig_qos()
        self.pub = self.create_publisher(JointState, contract.JOINT_STATES, qos)
        self.create_subscription(Int32MultiArray, contract.ENCODER_COUNTS, self._on_counts, qos)
        self.msg = JointState(name=list(robot["joint_names"]))

    def _on_counts(self, msg):
        if len(msg.data) != self.n:
            return
        q, v = self.estimator.update(msg.data)
        m = self.msg
        m.header.stamp = self.get_clock().now().to_msg()
        m.position, m.velocity = q.tolist(), v.tolist()
        self.pub.publish(m)


def main(args=None):
    sys.exit(run_node(EncoderNode, args))


if __name__ == "__main__":
    main()
