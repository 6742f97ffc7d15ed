"""rosbag2 bags in MCAP storage, in pure Python: what ``ros2 bag record -s mcap`` writes on Jazzy.

Modules, by concern (each with its ``__all__``), bottom to top:

- :mod:`~rig.bags.container` — the MCAP container: chunked writing, completeness,
  summary, salvage of a truncated file (knows nothing of ROS);
- :mod:`~rig.bags.metadata` — rosbag2's ``metadata.yaml`` (version 9) and topic entries;
- :mod:`~rig.bags.qos` — offered QoS profiles as bags hold them, to and from rclpy;
- :mod:`~rig.bags.typesys` — type names, full ``ros2msg`` definitions, ``RIHS01`` hashes;
- :mod:`~rig.bags.serde` — CDR encoding of plain values, decoding with a bag's schemas;
- :mod:`~rig.bags.writer`, :mod:`~rig.bags.reader`, :mod:`~rig.bags.recovery`,
  :mod:`~rig.bags.info` — writing, reading, recovering and summarising a bag;
- :mod:`~rig.bags.recording` — the recorder's settings, topics and receipts;
  :mod:`~rig.bags.recorder_process` — the recorder as a child process of a launcher.

The two ROS nodes, :mod:`rig.bags.recorder` and :mod:`rig.bags.player`, import rclpy and
are imported by name; everything exported here imports without rclpy. Errors a user can
fix raise :class:`rig.base.errors.BagError`, whose text is one line.
"""

from rig.bags.container import CHUNK_INTERVAL_NS
from rig.bags.info import bag_info
from rig.bags.metadata import METADATA_FILE, TopicInfo, bag_metadata
from rig.bags.qos import parse_qos, qos_dict
from rig.bags.reader import Bag, BagMessage, open_bag
from rig.bags.recorder_process import (
    ESSENTIAL_TOPICS,
    recorder_command,
    recorder_status,
    start_recorder_process,
    stop_recorder_process,
    wait_recorder_ready,
)
from rig.bags.recording import RECEIVED_KEY, RecorderSettings, default_output, received_counts
from rig.bags.recovery import RecoverReport, recover
from rig.bags.serde import Serializer, float64_array, joint_state, stamp
from rig.bags.typesys import message_definition, normalize_type, type_description_hash
from rig.bags.writer import BagWriter

__all__ = [
    "CHUNK_INTERVAL_NS", "ESSENTIAL_TOPICS", "METADATA_FILE", "RECEIVED_KEY", "Bag", "BagMessage", "BagWriter",
    "RecorderSettings", "RecoverReport", "Serializer", "TopicInfo", "bag_info",
    "bag_metadata", "default_output", "float64_array", "joint_state", "message_definition", "normalize_type",
    "open_bag", "parse_qos", "qos_dict", "received_counts", "recorder_command", "recorder_status", "recover",
    "stamp", "start_recorder_process", "stop_recorder_process", "type_description_hash", "wait_recorder_ready",
]
