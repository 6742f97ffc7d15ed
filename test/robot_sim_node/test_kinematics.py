"""The arm's forward kinematics and its /tf bytes: against Pinocchio's FK of the same URDF, and rosbags' CDR."""

import struct

import numpy as np
import pytest

from rig.base import cdr
from rig.base.robots import load_robot
from robot_sim_node.kinematics import BASE_FRAME, buap_chain, quaternion_matrix, world_poses
from robot_sim_node.tf_message import TF_TYPE, TfEncoder, joint_state_position, string_message
from robot_sim_node.urdf import urdf_from_robot

BUAP = load_robot("buap_3dof")


def random_q(count, seed):
    """Joint angles [rad] spread over each joint's travel in the robot file."""
    rng = np.random.default_rng(seed)
    lo, hi = np.radians(BUAP["position_min_deg"]), np.radians(BUAP["position_max_deg"])
    return rng.uniform(lo, hi, size=(count, BUAP["n"]))


def test_link_frames_match_pinocchio_forward_kinematics_of_the_urdf():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(urdf_from_robot(BUAP))
    data = model.createData()
    chain = buap_chain(BUAP)
    frames = [j.child for j in chain]
    assert frames == ["link1", "link2", "link3", "tool0"]
    for q in random_q(200, seed=11):
        pin.framesForwardKinematics(model, data, q)
        poses = world_poses(chain, q)
        for frame in frames:
            placement = data.oMf[model.getFrameId(frame)]
            rotation, position = poses[frame]
            np.testing.assert_allclose(np.array(rotation), placement.rotation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.array(position), placement.translation, rtol=0, atol=1e-12)


def test_home_pose_hangs_straight_down():
    """q = 0: the tip is l2 + l3 below the shoulder (the robot file's lengths)."""
    _, tip = world_poses(buap_chain(BUAP), np.zeros(3))["tool0"]
    ph = BUAP["physical"]
    np.testing.assert_allclose(tip, [0.0, 0.0, -(ph["l2_m"] + ph["l3_m"])], atol=1e-15)


def test_link_rotations_are_orthonormal():
    for q in random_q(20, seed=3):
        poses = world_poses(buap_chain(BUAP), q)
        for rotation, _ in poses.values():
            r = np.array(rotation)
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(quaternion_matrix((0.0, 0.0, 0.0, 1.0)), np.eye(3))


def test_tf_bytes_equal_rosbags_serialisation_and_carry_the_truth_stamp():
    rosbags = pytest.importorskip("rosbags.typesys")
    store = rosbags.get_typestore(rosbags.Stores.ROS2_JAZZY)
    truth = cdr.JointStateEncoder(BUAP["joint_names"], (3, 3, 3))
    encoder = TfEncoder(BUAP)
    chain = buap_chain(BUAP)
    for i, q in enumerate(random_q(20, seed=4)):
        t_ns = 1_234_567_890_123 + 2_500_000 * i
        data = truth.encode(t_ns, q.tolist(), [0.5] * 3, [1.0] * 3)
        sec, nanosec, position = joint_state_position(data)
        assert (sec, nanosec) == divmod(t_ns, 1_000_000_000) and position == tuple(q)
        tf_bytes = encoder.from_joint_state(data)
        msg = store.deserialize_cdr(tf_bytes, TF_TYPE)
        assert store.serialize_cdr(msg, TF_TYPE) == tf_bytes
        assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [(j.parent, j.child) for j in chain]
        assert msg.transforms[0].header.frame_id == BASE_FRAME
        assert all((t.header.stamp.sec, t.header.stamp.nanosec) == (sec, nanosec) for t in msg.transforms)
        poses = world_poses(chain, q)
        # the chained transforms give the poses
        r, p = np.eye(3), np.zeros(3)
        for t in msg.transforms:
            tr, rot = t.transform.translation, t.transform.rotation
            p = p + r @ np.array([tr.x, tr.y, tr.z])
            r = r @ np.array(quaternion_matrix((rot.x, rot.y, rot.z, rot.w)))
            np.testing.assert_allclose(p, poses[t.child_frame_id][1], atol=1e-12)
            np.testing.assert_allclose(r, poses[t.child_frame_id][0], atol=1e-12)


def test_robot_description_string_message():
    rosbags = pytest.importorskip("rosbags.typesys")
    store = rosbags.get_typestore(rosbags.Stores.ROS2_JAZZY)
    urdf = urdf_from_robot(BUAP)
    assert store.deserialize_cdr(string_message(urdf), "std_msgs/msg/String").data == urdf


def test_malformed_joint_state_bytes_raise():
    with pytest.raises(ValueError):
        joint_state_position(b"\x00\x00\x00\x00" + b"\x00" * 40)  # big-endian header
    with pytest.raises(struct.error):
        joint_state_position(b"\x00\x01\x00\x00\x01\x00")
