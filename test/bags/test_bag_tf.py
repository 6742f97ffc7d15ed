"""Bags carry the arm in 3D: /tf (one TFMessage per truth, the link frames at the true q) and the URDF
on /robot_description; rosbags opens them (a batch bag here; the recorder's in test/system/)."""

import math

import numpy as np
import pytest

from rig.base import contract
from rig.engines.batch import run_experiment
from robot_sim_node.kinematics import buap_chain, joint_transforms
from robot_sim_node.urdf import urdf_from_robot

from helpers import BUAP


def test_a_batch_bag_has_tf_of_every_truth_and_the_urdf_readable_by_rosbags(tmp_path):
    highlevel = pytest.importorskip("rosbags.highlevel")
    r = run_experiment("buap_45_45_90", law="he1", duration_s=0.1)
    path = r.to_bag(tmp_path / "run")
    chain = buap_chain(BUAP)
    with highlevel.AnyReader([tmp_path / "run"]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
        assert by_topic["/tf"].msgcount == by_topic[contract.TRUE_JOINT_STATES].msgcount == r.n_samples + 1
        (description,) = [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([by_topic["/robot_description"]])
        ]
        assert description.data == urdf_from_robot(BUAP)
        truth = [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([by_topic[contract.TRUE_JOINT_STATES]])
        ]
        tfs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([by_topic["/tf"]])]
    for js, tf in zip(truth, tfs, strict=True):
        expected = joint_transforms(chain, js.position)
        assert len(tf.transforms) == len(expected)
        for t, (parent, child, origin, quat) in zip(tf.transforms, expected, strict=True):
            assert (t.header.frame_id, t.child_frame_id) == (parent, child)
            assert (t.header.stamp.sec, t.header.stamp.nanosec) == (js.header.stamp.sec, js.header.stamp.nanosec)
            tr, rot = t.transform.translation, t.transform.rotation
            assert (tr.x, tr.y, tr.z) == origin and (rot.x, rot.y, rot.z, rot.w) == quat
    # the last elbow transform: a turn of the final q3 about y
    rot = tfs[-1].transforms[2].transform.rotation
    assert 2 * math.atan2(rot.y, rot.w) == pytest.approx(float(r.q_final[2]), abs=1e-12)
    assert str(path).endswith("run") and np.all(np.isfinite(r.q_final))
