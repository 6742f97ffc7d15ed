"""rig.analysis.anomalies on a synthetic bag whose anomalies are known: the plant's reports on
/diagnostics (watchdog trips, dropped commands, the writers it saw) and the commands on the
command topic that the controller did not send (not the saturation of one of its raw torques),
with the truth samples that applied one."""

from __future__ import annotations

import numpy as np

from rig.analysis.anomalies import PLANT_STATUS, anomalies, anomaly_lines
from rig.bags import BagWriter, Serializer, float64_array, joint_state, open_bag
from rig.base import contract
from rig.base.robots import load_robot

ROBOT = load_robot("buap_3dof")
LIMITS = np.array(ROBOT["torque_limit_nm"])
T_NS = round(ROBOT["sample_period_s"] * 1e9)
CONTROLLER = "/" + contract.CONTROLLER_NODE
RAW = contract.controller_topic(contract.CONTROLLER_TORQUE_RAW)
CMD = contract.DEFAULT_COMMAND_TOPIC
STRAY_NM = LIMITS.tolist()
N = 40
#: Samples the stray's command is applied in, and the stray's messages (two per such sample).
STRAY_SAMPLES = range(10, 16)
TRIPS, DROPPED = 2, {"nonfinite": 3, "source": 0}


def diagnostics(t_ns, writers):
    values = {"watchdog_trips": TRIPS, "rejected": sum(DROPPED.values()), "command_writers_seen": " ".join(writers)}
    values.update({f"rejected_{k}": v for k, v in DROPPED.items()})
    status = {
        "level": 1,
        "name": PLANT_STATUS,
        "message": "x",
        "hardware_id": "/robot_sim_node",
        "values": [{"key": k, "value": str(v)} for k, v in values.items()],
    }
    return {"header": {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": ""}, "status": [status]}


def write_bag(path):
    ser = Serializer()
    with BagWriter(path) as w:
        for k in range(N + 1):
            t = k * T_NS
            raw = np.array([20.0, -60.0, 1.0]) * (1 + k / N)  # beyond the limits on joints 1 and 2
            own = np.clip(raw, -LIMITS, LIMITS)
            stray = k in STRAY_SAMPLES
            effort = STRAY_NM if stray else own
            w.write(
                contract.TRUE_JOINT_STATES,
                t,
                ser("sensor_msgs/msg/JointState", joint_state(t, ROBOT["joint_names"], [0.0] * 3, [0.0] * 3, effort)),
                type_name="sensor_msgs/msg/JointState",
            )
            w.write(
                RAW,
                t + 1,
                ser("std_msgs/msg/Float64MultiArray", float64_array(raw)),
                type_name="std_msgs/msg/Float64MultiArray",
            )
            w.write(
                CMD,
                t + 2,
                ser("std_msgs/msg/Float64MultiArray", float64_array(own)),
                type_name="std_msgs/msg/Float64MultiArray",
            )
            if stray:
                for dt in (3, 4):
                    w.write(
                        CMD,
                        t + dt,
                        ser("std_msgs/msg/Float64MultiArray", float64_array(STRAY_NM)),
                        type_name="std_msgs/msg/Float64MultiArray",
                    )
        w.write(
            contract.DIAGNOSTICS,
            N * T_NS + 5,
            ser(contract.DIAGNOSTICS_TYPE, diagnostics(N * T_NS, [CONTROLLER, "/stray"])),
            type_name=contract.DIAGNOSTICS_TYPE,
        )
    return path


def test_anomalies_count_the_strays_commands_and_read_the_plants_last_report(tmp_path):
    a = anomalies(open_bag(write_bag(tmp_path / "bag")), CONTROLLER, LIMITS)
    assert a["diagnostics"] and a["watchdog_trips"] == TRIPS
    assert a["commands_dropped"] == sum(DROPPED.values()) and a["dropped_by_reason"] == DROPPED
    assert a["command_writers"] == sorted([CONTROLLER, "/stray"]) and a["extra_writers"] == ["/stray"]
    assert a["foreign_commands"] == 2 * len(STRAY_SAMPLES)
    assert a["samples_applying_foreign"] == len(STRAY_SAMPLES)
    text = "\n".join(anomaly_lines(a))
    assert f"watchdog trips:    {TRIPS}" in text and "dropped commands:  3" in text
    assert f"/stray: {2 * len(STRAY_SAMPLES)} commands not the controller's" in text


def test_a_clean_bag_has_no_anomaly_lines(tmp_path):
    path = tmp_path / "bag"
    ser = Serializer()
    with BagWriter(path) as w:
        w.write(
            RAW,
            1,
            ser("std_msgs/msg/Float64MultiArray", float64_array([1.0, 2.0, 3.0])),
            type_name="std_msgs/msg/Float64MultiArray",
        )
        w.write(
            CMD,
            2,
            ser("std_msgs/msg/Float64MultiArray", float64_array([1.0, 2.0, 3.0])),
            type_name="std_msgs/msg/Float64MultiArray",
        )
    a = anomalies(open_bag(path), CONTROLLER, LIMITS)
    assert a == {"diagnostics": False, "foreign_commands": 0, "samples_applying_foreign": 0}
    assert anomaly_lines(a) == []
