"""The arm in 3D in a bag (and on the live server): ``/tf`` derived from the truth, ``/robot_description``.

Nothing on the rig's DDS graph publishes ``/tf``: whoever writes the rig's messages
somewhere else (the recorder, the batch engine's bag writer, ``rig live``) derives one
``tf2_msgs/msg/TFMessage`` from each ``/sim/joint_states`` it takes
(:class:`robot_sim_node.tf_message.TfEncoder`: the link transforms at the true q, stamped
as the truth), and puts the URDF (:func:`robot_sim_node.urdf.urdf_from_robot`) once on
``/robot_description``. So a bag opened in Foxglove shows the arm move, the plant's tick
pays nothing, and a lockstep bag's ``/tf`` is a function of its truth payloads (byte-identical
across runs). Pure Python (no rclpy).
"""

from __future__ import annotations

from rig.bags.qos import qos_dict
from rig.bags.typesys import DELIMITER, message_definition
from rig.base import contract
from robot_sim_node.tf_message import (
    ROBOT_DESCRIPTION_TOPIC,
    ROBOT_DESCRIPTION_TYPE,
    TF_DEFINITION,
    TF_TOPIC,
    TF_TYPE,
    string_message,
    tf_encoder_for,
)
from robot_sim_node.urdf import urdf_from_robot

__all__ = ["ArmFrames", "tf_message_definition"]


def tf_message_definition() -> tuple[str, str]:
    """``("ros2msg", full text)`` of tf2_msgs/msg/TFMessage, as rosbag2 concatenates it
    (tf2_msgs is not installed here: its one-line root, then geometry_msgs' definitions)."""
    encoding, text = message_definition("geometry_msgs/msg/TransformStamped")
    if encoding != "ros2msg":
        return "unknown", ""
    return "ros2msg", TF_DEFINITION + "\n" + DELIMITER + "MSG: geometry_msgs/TransformStamped\n" + text


class ArmFrames:
    """What a writer adds for the arm in 3D: ``/tf`` from each truth message, the URDF once.

    Parameters
    ----------
    robot : dict
        The robot file (:func:`rig.base.robots.load_robot`); a robot without a known chain
        (the 2-DOF one) gives an :class:`ArmFrames` that adds nothing (``enabled`` false).
    """

    #: The topics it adds: name → (type, durability of its offered QoS).
    TOPICS = {TF_TOPIC: (TF_TYPE, "volatile"), ROBOT_DESCRIPTION_TOPIC: (ROBOT_DESCRIPTION_TYPE, "transient_local")}

    def __init__(self, robot: dict):
        self.encoder = tf_encoder_for(robot)
        self.description = string_message(urdf_from_robot(robot)) if self.encoder is not None else b""

    @property
    def enabled(self) -> bool:
        return self.encoder is not None

    @staticmethod
    def definition(type_name: str) -> tuple[str, str]:
        """The ``ros2msg`` definition of one of :data:`TOPICS`' types."""
        return tf_message_definition() if type_name == TF_TYPE else message_definition(type_name)

    def tf_of(self, topic: str, data: bytes) -> bytes | None:
        """The ``/tf`` message of a truth message's CDR bytes (None for another topic, or when disabled)."""
        if self.encoder is None or topic != contract.TRUE_JOINT_STATES:
            return None
        return self.encoder.from_joint_state(data)

    def add_topics(self, writer) -> None:
        """Declare ``/tf`` and ``/robot_description`` in a :class:`rig.bags.writer.BagWriter` (if enabled)."""
        if self.encoder is None:
            return
        for name, (type_name, durability) in self.TOPICS.items():
            depth = 1 if durability == "transient_local" else contract.QOS_DEPTH
            writer.add_topic(
                name, type_name, [qos_dict(depth=depth, durability=durability)], definition=self.definition(type_name)
            )

    def write_description(self, writer, t_ns: int) -> None:
        """Write the URDF on ``/robot_description`` at log time ``t_ns`` [ns] (if enabled)."""
        if self.encoder is not None:
            self.add_topics(writer)
            writer.write(ROBOT_DESCRIPTION_TOPIC, t_ns, self.description, t_ns)

    def write_tf(self, writer, topic: str, data: bytes, t_ns: int) -> None:
        """Write the ``/tf`` of a truth message (``topic``, its CDR ``data``) at log time ``t_ns`` [ns]."""
        tf = self.tf_of(topic, data)
        if tf is not None:
            self.add_topics(writer)
            writer.write(TF_TOPIC, t_ns, tf, t_ns)
