"""The arm's link transforms as ``tf2_msgs/msg/TFMessage`` CDR bytes, derived from a joint-state message.

Who uses it: the recorder (``/tf`` beside each recorded ``/sim/joint_states``), the live
server (``rig live``) and the batch engine's bags. Nothing on the rig's DDS graph
publishes ``/tf``: the plant's 400 Hz tick stays as it is, and a bag's ``/tf`` is a
function of its truth payloads alone (so lockstep bags stay byte-identical across runs).

* :func:`joint_state_position` reads the stamp and q out of a ``sensor_msgs/JointState``'s
  CDR bytes (nothing else is decoded).
* :class:`TfEncoder` writes the transforms of :func:`robot_sim_node.kinematics.joint_transforms`
  at q, stamped as the joint state, as CDR (layout of ``rig/base/cdr.py``: version 1, little
  endian, zero padding), one ``geometry_msgs/TransformStamped`` per joint of the chain.
* :func:`string_message` is a ``std_msgs/String`` (``/robot_description``: the URDF).

``tf2_msgs`` is not among the rig's Python packages: :data:`TF_DEFINITION` is its one-line
root definition (``rig/bags/tf.py`` appends geometry_msgs' full text for a schema).
"""

from __future__ import annotations

import struct

from rig.base.cdr import _join, _Layout

from .kinematics import buap_chain, joint_transforms

TF_TOPIC = "/tf"
TF_TYPE = "tf2_msgs/msg/TFMessage"
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
ROBOT_DESCRIPTION_TYPE = "std_msgs/msg/String"
#: tf2_msgs/msg/TFMessage.msg (ROS 2 Jazzy).
TF_DEFINITION = "geometry_msgs/TransformStamped[] transforms\n"


def _string_at(data: bytes, pos: int) -> int:
    """Offset after the CDR string at ``pos`` (pos already 4-aligned from the payload start)."""
    (length,) = struct.unpack_from("<I", data, pos)
    return pos + 4 + length


def _align(pos: int, size: int) -> int:
    """``pos`` (offset in the message) moved to the next multiple of ``size`` from the end of the 4-byte header."""
    return 4 + -(-(pos - 4) // size) * size


def joint_state_position(data: bytes) -> tuple[int, int, tuple]:
    """(sec, nanosec, position [rad]) of a sensor_msgs/JointState's CDR bytes (little endian).

    Raises ValueError (struct.error) on bytes too short for what they announce.
    """
    if data[:2] != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    pos = _string_at(data, 12)  # header.frame_id
    pos = _align(pos, 4)
    (n_names,) = struct.unpack_from("<I", data, pos)
    pos += 4
    for _ in range(n_names):
        pos = _string_at(data, _align(pos, 4))
    pos = _align(pos, 4)
    (n,) = struct.unpack_from("<I", data, pos)
    pos = _align(pos + 4, 8)
    return sec, nanosec, struct.unpack_from(f"<{n}d", data, pos)


class TfEncoder:
    """CDR bytes of the arm's ``tf2_msgs/TFMessage`` at q (one TransformStamped per joint of the chain).

    Parameters
    ----------
    robot : dict
        A ``buap_3dof`` robot file (:func:`robot_sim_node.kinematics.buap_chain`).
    """

    def __init__(self, robot: dict):
        self.chain = buap_chain(robot)
        lay = _Layout()
        lay.u32(len(self.chain))
        for j in self.chain:
            lay.stamp()
            lay.string(j.parent)  # header.frame_id
            lay.string(j.child)  # child_frame_id
            lay.variable("7d", 56, 8)  # translation (x, y, z) [m], rotation (x, y, z, w)
        self._consts, self._structs = lay.finish()
        self.padding = tuple(lay.padding)

    def encode(self, sec: int, nanosec: int, q_rad) -> bytes:
        """The TFMessage stamped (sec, nanosec) with the link transforms at ``q_rad`` (shape (n,) [rad])."""
        values = []
        for _, _, origin, quat in joint_transforms(self.chain, q_rad):
            values += [(sec, nanosec), (*origin, *quat)]
        data = _join(self._consts, self._structs, values)
        return data + b"\0" * (-len(data) % 4)

    def from_joint_state(self, data: bytes) -> bytes:
        """The TFMessage of a sensor_msgs/JointState's CDR bytes (its stamp and position)."""
        sec, nanosec, q = joint_state_position(data)
        return self.encode(sec, nanosec, q)


def string_message(text: str) -> bytes:
    """CDR bytes of a std_msgs/String holding ``text``, padded to a multiple of 4."""
    raw = text.encode() + b"\0"
    data = b"\x00\x01\x00\x00" + struct.pack("<I", len(raw)) + raw
    return data + b"\0" * (-len(data) % 4)


def tf_encoder_for(robot: dict) -> TfEncoder | None:
    """The arm's TF encoder, or None for a robot whose chain is not known (the 2-DOF robot)."""
    return TfEncoder(robot) if robot.get("model") == "buap_3dof" else None
