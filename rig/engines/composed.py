"""The three rig nodes in one process under one executor, over real topics.

``python -m rig.engines.composed --ros-args --params-file FILE …`` (what ``rig run --composed``
starts): the composition of robot_sim_node, encoder_node and controller_node that a
ROS 2 component container would make, for faster lockstep runs.
"""

import sys


def build_nodes():
    from controller_node.node import ControllerNode
    from encoder_node.node import EncoderNode
    from robot_sim_node.node import RobotSimNode

    return [RobotSimNode(), EncoderNode(), ControllerNode()]


def main(args=None):
    from rig.runtime.ros_main import run_nodes

    sys.exit(run_nodes(build_nodes, args))


if __name__ == "__main__":
    main()
