"""A batch-engine run written as the bag a lockstep graph run records."""

from __future__ import annotations

import json

from rig.bags import BagWriter, Serializer, float64_array, joint_state, qos_dict, stamp
from rig.bags.tf import ArmFrames
from rig.base import contract
from rig.base.errors import ConfigError
from rig.base.robots import load_robot


def arm_frames(robot_name: str) -> ArmFrames | None:
    """The ``/tf`` and ``/robot_description`` writer of a run's robot (None if its file is not found by name)."""
    try:
        frames = ArmFrames(load_robot(robot_name))
    except ConfigError:
        return None
    return frames if frames.enabled else None


def write_result(result, path, start_ns: int = 0) -> str:
    """Write a batch-engine run (:class:`rig.engines.batch.Result`) as the bag a lockstep graph run records.

    Per sample k = 0 … N (log time = header stamp = ``start_ns + k·T``): ``/clock``,
    ``/sim/joint_states`` (q_k, q̇_k, effort = the torque applied over the previous period,
    0 at k = 0; at k = N the final state), ``/encoder/counts``, ``/joint_states`` (the
    estimate), the controller's ``torque_command`` and ``torque_raw`` (at k = N those of
    :attr:`~rig.engines.batch.Result.final_sample`, when the result has one); one ``status``
    at k = 0, and one after the command of each switch's sample (``extra["switch_statuses"]``);
    with each truth its ``/tf`` and at k = 0 the URDF on ``/robot_description``
    (:class:`rig.bags.tf.ArmFrames`, as the recorder adds them). Returns the bag path.
    """
    ser = Serializer()
    frames = arm_frames(result.robot)
    names = list(result.joint_names)
    status_topic = contract.controller_topic(contract.CONTROLLER_STATUS)
    torque_topic = contract.controller_topic(contract.CONTROLLER_TORQUE)
    raw_topic = contract.controller_topic(contract.CONTROLLER_TORQUE_RAW)
    latched = [qos_dict(depth=1, durability="transient_local")]
    with BagWriter(path) as w:
        w.add_topic(contract.CLOCK, contract.TYPES[contract.CLOCK])
        for topic in (contract.ENCODER_COUNTS, contract.TRUE_JOINT_STATES, contract.JOINT_STATES):
            w.add_topic(topic, contract.TYPES[topic])
        w.add_topic(torque_topic, contract.CONTROLLER_TYPES[contract.CONTROLLER_TORQUE])
        w.add_topic(raw_topic, contract.CONTROLLER_TYPES[contract.CONTROLLER_TORQUE_RAW])
        w.add_topic(status_topic, contract.CONTROLLER_TYPES[contract.CONTROLLER_STATUS], latched)
        status = {"law": result.law, "target_deg": [float(v) for v in result.target_deg], "gains": result.gains}
        w.write(status_topic, start_ns, ser("std_msgs/msg/String", {"data": json.dumps(status)}))
        if frames is not None:
            frames.write_description(w, start_ns)
        n = len(result.t)
        zero = [0.0] * len(names)
        statuses = dict(result.extra.get("switch_statuses", ()))
        for k in range(n + 1):
            t = start_ns + contract.sample_time_ns(k, result.period_s)
            w.write(contract.CLOCK, t, ser("rosgraph_msgs/msg/Clock", {"clock": stamp(t)}))
            final = k == n
            q, qd = (result.q_final, result.qd_final) if final else (result.q[k], result.qd[k])
            truth = ser(
                "sensor_msgs/msg/JointState", joint_state(t, names, q, qd, result.tau_applied[k - 1] if k else zero)
            )
            w.write(contract.TRUE_JOINT_STATES, t, truth)
            if frames is not None:
                frames.write_tf(w, contract.TRUE_JOINT_STATES, truth, t)
            sample = result.final_sample if final else None
            if final and sample is None:
                break
            counts, q_est, qd_est, tau_cmd, tau_raw = (
                (sample.counts, sample.q_est, sample.qd_est, sample.tau_cmd, sample.tau_raw)
                if final
                else (result.counts[k], result.q_est[k], result.qd_est[k], result.tau_cmd[k], result.tau_raw[k])
            )
            w.write(
                contract.ENCODER_COUNTS,
                t,
                ser(
                    "std_msgs/msg/Int32MultiArray",
                    {"layout": {"dim": [], "data_offset": 0}, "data": [int(c) for c in counts]},
                ),
            )
            w.write(contract.JOINT_STATES, t, ser("sensor_msgs/msg/JointState", joint_state(t, names, q_est, qd_est)))
            w.write(torque_topic, t, ser("std_msgs/msg/Float64MultiArray", float64_array(tau_cmd)))
            w.write(raw_topic, t, ser("std_msgs/msg/Float64MultiArray", float64_array(tau_raw)))
            if k in statuses:
                w.write(status_topic, t, ser("std_msgs/msg/String", {"data": json.dumps(statuses[k])}))
    return str(path)
