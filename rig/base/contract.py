"""The rig's topic contract: the one place that spells topic names, QoS and joint names.

Every node, the recorder, the player and the analysis import their names from here;
nothing else in the project spells a topic name. This module imports nothing of the
project and no ROS package at import time (the QoS helper imports rclpy lazily), so the
pure cores and the offline analysis may use it too.

Topics (all absolute unless marked ``~`` = private to the node that publishes it):

========================  ==========================  =========================================
name                      type                        meaning
========================  ==========================  =========================================
``/encoder/counts``       std_msgs/Int32MultiArray    raw encoder counts of sample k (plant)
``/joint_states``         sensor_msgs/JointState      estimated q [rad], q̇ [rad/s] (estimator)
``/sim/joint_states``     sensor_msgs/JointState      ground truth q, q̇, effort = applied τ [N·m]
``~/torque_command``      std_msgs/Float64MultiArray  saturated torque command [N·m] (controller)
``~/torque_raw``          std_msgs/Float64MultiArray  command before saturation [N·m]
``~/status``              std_msgs/String             JSON: law, gains, sample (controller)
``/clock``                rosgraph_msgs/Clock         simulated time (lockstep only)
``/diagnostics``          diagnostic_msgs/            every node, ~1 Hz: rejected inputs, watchdogs,
                          DiagnosticArray             publishers on the command topic (not a rig topic:
                                                      never recorded by default, never in a payload)
========================  ==========================  =========================================
"""

from __future__ import annotations

ENCODER_COUNTS = "/encoder/counts"
JOINT_STATES = "/joint_states"
TRUE_JOINT_STATES = "/sim/joint_states"
CLOCK = "/clock"
PARAMETER_EVENTS = "/parameter_events"
ROSOUT = "/rosout"
DIAGNOSTICS = "/diagnostics"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"

# Private (``~/``) topics of a controller node; the full name is /<namespace>/<node>/<suffix>.
CONTROLLER_TORQUE = "~/torque_command"
CONTROLLER_TORQUE_RAW = "~/torque_raw"
CONTROLLER_STATUS = "~/status"

# Default node names (the executables' names, as ``ros2 run dd_rig <name>`` starts them).
PLANT_NODE = "robot_sim_node"
ESTIMATOR_NODE = "encoder_node"
CONTROLLER_NODE = "controller_node"

#: The command topic the plant listens to unless its ``command_topic`` parameter says otherwise.
DEFAULT_COMMAND_TOPIC = f"/{CONTROLLER_NODE}/torque_command"

TYPES = {
    ENCODER_COUNTS: "std_msgs/msg/Int32MultiArray",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    TRUE_JOINT_STATES: "sensor_msgs/msg/JointState",
    CLOCK: "rosgraph_msgs/msg/Clock",
}
CONTROLLER_TYPES = {
    CONTROLLER_TORQUE: "std_msgs/msg/Float64MultiArray",
    CONTROLLER_TORQUE_RAW: "std_msgs/msg/Float64MultiArray",
    CONTROLLER_STATUS: "std_msgs/msg/String",
}

#: Depth of the keep-last history of every rig topic (realtime): 250 ms of samples. A reliable
#: keep-last writer drops its oldest unacknowledged sample once the history is full, so a
#: reader (the estimator, the controller, the recorder) starved for longer than depth × T
#: loses samples: with 10 (25 ms, until 2026-12-15) a 5 kHz load beside the rig cost the
#: loop 1.6 % of its samples (bench/recorder_load.py, docs/performance.md).
QOS_DEPTH = 100
#: In lockstep the graph runs far faster than real time: a deeper history lets slower
#: observers (recorder, monitor) fall this many samples behind without losing one.
LOCKSTEP_QOS_DEPTH = 2000


def controller_topic(suffix: str, node_name: str = CONTROLLER_NODE, namespace: str = "/") -> str:
    """Full name of a controller's private topic, e.g. ``/controller_node/torque_command``."""
    ns = namespace.rstrip("/")
    return f"{ns}/{node_name}/{suffix.removeprefix('~/')}"


def rig_qos(depth: int = QOS_DEPTH):
    """QoS of every rig topic: reliable, keep last ``depth``, volatile."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


#: Nanoseconds per second: a builtin_interfaces/Time (or Duration) is (sec, nanosec) of this.
NS_PER_S = 1_000_000_000


def split_ns(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of integer nanoseconds, as builtin_interfaces/Time holds them (0 ≤ nanosec < 10⁹)."""
    return divmod(int(t_ns), NS_PER_S)


def sample_time_ns(k: int, period_s: float) -> int:
    """The time of sample k, round(k · T · 10⁹) [ns] from the run's start: the stamp of sample k
    in lockstep (the plant's /clock and truth, the estimator's estimate) and in a batch run's bag."""
    return round(k * period_s * NS_PER_S)


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time → integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(t_ns: int, stamp) -> None:
    """Fill a builtin_interfaces/Time in place from integer nanoseconds."""
    stamp.sec, stamp.nanosec = split_ns(t_ns)
