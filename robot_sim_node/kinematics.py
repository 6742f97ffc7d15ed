"""Forward kinematics of the 3-DOF arm: the link frames from q, as the URDF's chain. Pure Python (math only).

The chain (docs/model.md §1, ``robot_sim_node/urdf.py`` writes the same table into the URDF):

==========  ===========  ===========  =======================  ========
joint       parent       child        origin in parent [m]     axis
==========  ===========  ===========  =======================  ========
base        base_link    link1        (0, 0, 0)                z
shoulder    link1        link2        (0, 0, 0)                y
elbow       link2        link3        (0, 0, −l2)              y
tool        link3        tool0        (0, 0, −l3)              fixed
==========  ===========  ===========  =======================  ========

The transform of each child frame in its parent frame (what a ``tf2_msgs/TFMessage``
carries, parent = ``header.frame_id``, child = ``child_frame_id``) is the joint's origin
translation followed by a rotation of q_i about its axis::

    T_parent_child(q_i) = Trans(origin) · Rot(axis, q_i),    quaternion (x, y, z, w) = (sin(q_i/2)·axis, cos(q_i/2))

and a frame's pose in ``base_link`` is the product along the chain (:func:`world_poses`).
``test/robot_sim_node/test_kinematics.py`` checks both against Pinocchio's forward
kinematics of the URDF generated from the same robot file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The root frame of the arm (the transforms' ``header.frame_id`` of the first joint).
BASE_FRAME = "base_link"
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class ChainJoint:
    """One joint of the chain: a revolute joint (``axis`` "x"/"y"/"z", ``index`` into q) or a fixed one.

    Attributes
    ----------
    name, parent, child : str
        Joint name (the robot file's joint name, or ``tool``) and the frames it connects.
    origin_m : tuple of float, shape (3,)
        The child frame's origin in the parent frame at q_i = 0 [m].
    axis : str or None
        Rotation axis in the parent frame ("x", "y", "z"), None for a fixed joint.
    index : int or None
        Which q_i turns it (None for a fixed joint).
    """

    name: str
    parent: str
    child: str
    origin_m: tuple
    axis: str | None
    index: int | None

    @property
    def axis_xyz(self) -> tuple:
        """The unit axis as a vector (URDF's ``<axis xyz=...>``)."""
        return _AXES[self.axis]


def buap_chain(robot: dict) -> tuple:
    """The chain of the 3-DOF arm of a ``buap_3dof`` robot file (module docstring's table).

    Parameters
    ----------
    robot : dict
        The robot file (:func:`rig.base.robots.load_robot`): ``joint_names`` (3),
        ``physical`` (``l2_m``, ``l3_m`` [m]).

    Returns
    -------
    tuple of ChainJoint, length 4 (three revolute joints, then the fixed ``tool``).
    """
    if robot.get("model") != "buap_3dof":
        raise ValueError(f"the chain is the buap_3dof arm's, got model {robot.get('model')!r}")
    l2_m, l3_m = float(robot["physical"]["l2_m"]), float(robot["physical"]["l3_m"])
    base, shoulder, elbow = robot["joint_names"]
    return (
        ChainJoint(base, BASE_FRAME, "link1", (0.0, 0.0, 0.0), "z", 0),
        ChainJoint(shoulder, "link1", "link2", (0.0, 0.0, 0.0), "y", 1),
        ChainJoint(elbow, "link2", "link3", (0.0, 0.0, -l2_m), "y", 2),
        ChainJoint("tool", "link3", "tool0", (0.0, 0.0, -l3_m), None, None),
    )


def joint_transforms(chain, q_rad) -> list:
    """Each child frame in its parent frame at joint angles ``q_rad``.

    Parameters
    ----------
    chain : tuple of ChainJoint
    q_rad : sequence of float, shape (n,)
        Joint angles [rad].

    Returns
    -------
    list of (parent, child, translation (3,) [m], quaternion (x, y, z, w)), one per joint of the chain:
    T = Trans(origin) · Rot(axis, q_i), quaternion (sin(q_i/2)·axis, cos(q_i/2)) (identity if fixed).
    """
    out = []
    for j in chain:
        if j.index is None:
            quat = (0.0, 0.0, 0.0, 1.0)
        else:
            half = 0.5 * float(q_rad[j.index])
            s = math.sin(half)
            ax, ay, az = j.axis_xyz
            quat = (ax * s, ay * s, az * s, math.cos(half))
        out.append((j.parent, j.child, j.origin_m, quat))
    return out


def quaternion_matrix(quat) -> list:
    """The 3×3 rotation matrix (rows) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = quat
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def world_poses(chain, q_rad) -> dict:
    """Every frame's pose in ``base_link``: {frame: (R (3×3 rows), p (3,) [m])}, the product along the chain.

    R_child = R_parent · R_joint, p_child = p_parent + R_parent · origin.
    """
    poses = {BASE_FRAME: ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], (0.0, 0.0, 0.0))}
    for parent, child, origin, quat in joint_transforms(chain, q_rad):
        r_parent, p_parent = poses[parent]
        r_joint = quaternion_matrix(quat)
        r_child = [[sum(r_parent[i][k] * r_joint[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        p_child = tuple(p_parent[i] + sum(r_parent[i][k] * origin[k] for k in range(3)) for i in range(3))
        poses[child] = (r_child, p_child)
    return poses
