"""What the recorder records and reports, without rclpy: its settings, its topics, its receipts.

The recorder (:mod:`rig.bags.recorder`) subscribes to the fixed topics of
:mod:`rig.base.contract`, ``/parameter_events``, ``/rosout``, ``/diagnostics`` (not
with ``use_sim_time``: it is wall-timed) and the private topics of
every controller node (``…/torque_command``, ``…/torque_raw``, ``…/reference``,
``…/status``, found by graph discovery). When it finishes a bag it stores, under
:data:`RECEIVED_KEY` of ``metadata.yaml``'s ``custom_data``, how many messages its
callbacks received per topic (:func:`received_counts` reads them back).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from rig.base import contract, realtime

__all__ = ["BEFORE_START_KEY", "RECEIVED_KEY", "RecorderSettings", "default_output", "default_topics",
           "is_controller_topic", "is_latched_topic", "is_sample_topic", "received_counts"]

#: metadata.yaml custom_data key: JSON {topic: messages the recorder's callbacks received}.
RECEIVED_KEY = "dd_rig.recorder_received"
#: metadata.yaml custom_data key: JSON {topic: messages left out before the start topic's first one}.
BEFORE_START_KEY = "dd_rig.recorder_before_start"
EXTRA_TYPES = {
    contract.PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent",
    contract.ROSOUT: "rcl_interfaces/msg/Log",
}
CONTROLLER_SUFFIXES = {k.removeprefix("~/"): v for k, v in contract.CONTROLLER_TYPES.items()}


@dataclass
class RecorderSettings:
    """How a recorder runs.

    Attributes
    ----------
    output : str
        The bag directory to create.
    topics : list of str or None
        Record only these topics (None: the rig's, see :func:`default_topics`).
    all_topics : bool
        Record every topic of the graph.
    use_sim_time : bool
        Log times from ``/clock`` (lockstep runs) instead of wall time.
    status_file : str or None
        Keep the publishers matched and messages received per topic in this JSON file.
    quiet : bool
        No progress lines on stderr.
    ros_args : list of str
        Arguments for rclpy (after ``--ros-args``).
    discovery_period_s, flush_period_s, status_period_s : float
        Wall-time periods [s] of graph discovery, of flushing the bag to the OS and of
        the status file's update.
    robot : str or None
        A robot file (name or path): the bag also gets ``/tf`` derived from each truth message
        and the URDF on ``/robot_description`` (:class:`rig.bags.tf.ArmFrames`); None: neither.
    start_topic : str or None
        Leave out the messages of the sample topics (:func:`is_sample_topic`) that arrive
        before the first message on this topic (``rig run`` in realtime: the truth, which
        starts at the run's sample 0, while the braked plant's counts already run the
        estimator and the controller).
    rt_priority, cpu_affinity_mask : int
        Real-time scheduling of the recorder process when it records wall time
        (:mod:`rig.base.realtime`; 0: none); with ``use_sim_time`` nothing is requested.
    """

    output: str
    topics: list | None = None
    all_topics: bool = False
    use_sim_time: bool = False
    status_file: str | None = None
    quiet: bool = False
    ros_args: list = field(default_factory=list)
    discovery_period_s: float = 0.5
    flush_period_s: float = 0.1
    status_period_s: float = 0.05
    robot: str | None = None
    start_topic: str | None = None
    rt_priority: int = realtime.RECORDER_RT_PRIORITY
    cpu_affinity_mask: int = 0

    def realtime_request(self) -> realtime.Request:
        """What the recorder process asks the OS for (nothing when it records simulated time)."""
        return realtime.request_of(vars(self), realtime=not self.use_sim_time)

    def to_json(self) -> str:
        return json.dumps({**asdict(self), "output": str(self.output),
                           "status_file": None if self.status_file is None else str(self.status_file)})

    @classmethod
    def from_json(cls, text: str) -> RecorderSettings:
        return cls(**json.loads(text))


def default_topics(diagnostics: bool = False) -> dict[str, str]:
    """Topics subscribed from the start (name → type): the contract's, parameter events, rosout,
    the private topics of the default controller node, and with ``diagnostics`` /diagnostics.

    /diagnostics is wall-timed (each node reports about once a wall second): a realtime
    record holds it, a lockstep one (``use_sim_time``) leaves it out so that two lockstep
    bags of one run are the same bytes."""
    topics = dict(contract.TYPES)
    topics.update(EXTRA_TYPES)
    if diagnostics:
        topics[contract.DIAGNOSTICS] = contract.DIAGNOSTICS_TYPE
    for suffix, type_name in contract.CONTROLLER_TYPES.items():
        topics[contract.controller_topic(suffix)] = type_name
    return topics


def is_controller_topic(name: str, type_name: str) -> bool:
    """``/<ns>/<node>/torque_command`` etc. with the contract's type."""
    last = name.rsplit("/", 1)[-1]
    return name.count("/") >= 2 and CONTROLLER_SUFFIXES.get(last) == type_name


def is_sample_topic(name: str) -> bool:
    """A topic with one message per sample from the counts on: counts, estimate, a controller's torques."""
    last = name.rsplit("/", 1)[-1]
    return name in (contract.ENCODER_COUNTS, contract.JOINT_STATES) or (
        name.count("/") >= 2 and last in ("torque_command", "torque_raw")
    )


def is_latched_topic(name: str) -> bool:
    """A topic whose publishers are transient-local (a controller's status, ``/rosout``)."""
    return name.endswith("/" + contract.CONTROLLER_STATUS.removeprefix("~/")) or name == contract.ROSOUT


def default_output(law: str = "record", root: str | Path = "bags") -> Path:
    """``bags/<UTC stamp>_<law>`` (e.g. ``bags/20250101T120000Z_he1``)."""
    return Path(root) / f"{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}_{law}"


def received_counts(bag) -> dict | None:
    """{topic: messages received} that the recorder stored in a bag's metadata
    (a :class:`rig.bags.reader.Bag`), or None for a bag written without it."""
    text = ((bag.metadata or {}).get("custom_data") or {}).get(RECEIVED_KEY)
    return json.loads(text) if text else None
