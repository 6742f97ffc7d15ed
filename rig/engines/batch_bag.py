"""A batch-engine run written as the bag a lockstep graph run records."""

from __future__ import annotations

import json

from rig.bags import BagWriter, Serializer, float64_array, joint_state, qos_dict, stamp as _stamp
from rig.base import contract


def write_result(result, path, start_ns: int = 0) -> str:
    """Write a batch-engine run (:class:`rig.engines.batch.Result`) as the bag a lockstep graph run records.

    Per sample k (log time = header stamp = ``start_ns + k·T``): ``/clock``,
    ``/encoder/counts``, ``/sim/joint_states`` (q_k, q̇_k, effort = the torque applied
    over the previous period, 0 at k = 0), ``/joint_states`` (the estimate), the
    controller's ``torque_command`` and ``torque_raw``; one ``status`` at k = 0; and a
    last ``/sim/joint_states`` with the state at t = N·T. Returns the bag path.
    """
    ser = Serializer()
    T_ns = int(round(result.period_s * 1e9))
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
        n = len(result.t)
        zero = [0.0] * len(names)
        for k in range(n + 1):
            t = start_ns + k * T_ns
            w.write(contract.CLOCK, t, ser("rosgraph_msgs/msg/Clock", {"clock": _stamp(t)}))
            if k == n:
                w.write(contract.TRUE_JOINT_STATES, t, ser("sensor_msgs/msg/JointState", joint_state(
                    t, names, result.q_final, result.qd_final, result.tau_applied[k - 1])))
                break
            w.write(contract.ENCODER_COUNTS, t, ser("std_msgs/msg/Int32MultiArray", {
                "layout": {"dim": [], "data_offset": 0}, "data": [int(c) for c in result.counts[k]]}))
            w.write(contract.TRUE_JOINT_STATES, t, ser("sensor_msgs/msg/JointState", joint_state(
                t, names, result.q[k], result.qd[k], result.tau_applied[k - 1] if k else zero)))
            w.write(contract.JOINT_STATES, t, ser("sensor_msgs/msg/JointState", joint_state(
                t, names, result.q_est[k], result.qd_est[k])))
            w.write(torque_topic, t, ser("std_msgs/msg/Float64MultiArray", float64_array(result.tau_cmd[k])))
            w.write(raw_topic, t, ser("std_msgs/msg/Float64MultiArray", float64_array(result.tau_raw[k])))
    return str(path)
