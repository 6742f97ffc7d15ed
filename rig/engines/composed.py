"""The three rig nodes in one process under one executor, over real topics.

``python -m rig.engines.composed --ros-args --params-file FILE …`` (what ``rig run --composed``
starts): the composition of robot_sim_node, encoder_node and controller_node that a
ROS 2 component container would make, for faster lockstep runs. Only run as a program:
importing it imports rclpy and the nodes.
"""

import sys

from controller_node.node import ControllerNode
from encoder_node.node import EncoderNode
from rig.runtime.ros_main import run_nodes
from robot_sim_node.node import RobotSimNode


def build_nodes() -> list:
    """The plant, estimator and controller nodes, in the order they are added to the executor."""
    return [RobotSimNode(), EncoderNode(), ControllerNode()]


def main(args=None):
    sys.exit(run_nodes(build_nodes, args))


if __name__ == "__main__":
    main()
