"""rosbag2's ``metadata.yaml`` (``rosbag2_bagfile_information`` version 9) and its topic entries.

A bag directory holds the MCAP file(s) and ``metadata.yaml``: storage ``mcap``, duration,
start, message counts, and per topic its name, type, serialisation format, the offered
QoS profiles (a YAML list with policy names) and the ``RIHS01_…`` type description hash.
The file is written when a bag is closed, atomically (a ``.tmp`` file renamed over it).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from rig.base.errors import BagError

__all__ = ["METADATA_FILE", "METADATA_VERSION", "TopicInfo", "bag_metadata", "dump_metadata", "first_file_name",
           "load_metadata", "write_metadata"]

#: rosbag2 metadata version written (Jazzy's).
METADATA_VERSION = 9
METADATA_FILE = "metadata.yaml"
_ROOT_KEY = "rosbag2_bagfile_information"


def first_file_name(bag_dir: Path) -> str:
    """The name of a bag directory's first storage file, as rosbag2 names it: ``<dir name>_0.mcap``."""
    return f"{Path(bag_dir).name}_0.mcap"


@dataclass
class TopicInfo:
    """One topic of a bag: its metadata entry and message count."""

    name: str
    type: str
    count: int = 0
    serialization_format: str = "cdr"
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""

    def metadata_entry(self) -> dict:
        """The ``topics_with_message_count`` item of this topic."""
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": list(self.offered_qos_profiles),
                "type_description_hash": self.type_description_hash,
            },
            "message_count": int(self.count),
        }


def bag_metadata(file_names: list[str], topics: Iterable[TopicInfo], start_ns: int, end_ns: int,
                 compression: str = "", file_counts: list[int] | None = None, custom_data: dict | None = None) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (version 9) of a bag.

    ``start_ns``/``end_ns`` are the log times [ns] of its first and last message (both 0
    when it has none); ``compression`` the MCAP chunk compression, recorded only in
    ``custom_data`` (rosbag2 records no bag-level compression for it).
    """
    topics = list(topics)
    count = sum(t.count for t in topics)
    if count == 0:
        start_ns = end_ns = 0
    duration_ns = max(0, end_ns - start_ns)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(count),
        "topics_with_message_count": [t.metadata_entry() for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(file_names),
        "files": [
            {"path": name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
             "duration": {"nanoseconds": int(duration_ns)},
             "message_count": int(file_counts[i] if file_counts else count)}
            for i, name in enumerate(file_names)
        ],
        "custom_data": ({**({"dd_rig.chunk_compression": compression} if compression else {}),
                         **(custom_data or {})} or None),
        "ros_distro": "jazzy",
    }


def dump_metadata(info: dict) -> str:
    """The text of ``metadata.yaml`` for the mapping ``info``."""
    return yaml.safe_dump({_ROOT_KEY: info}, sort_keys=False, default_flow_style=False)


def write_metadata(bag_dir: Path, info: dict) -> None:
    """Write ``bag_dir/metadata.yaml`` atomically (a ``.tmp`` file renamed over it)."""
    tmp = bag_dir / (METADATA_FILE + ".tmp")
    tmp.write_text(dump_metadata(info))
    tmp.replace(bag_dir / METADATA_FILE)


def load_metadata(path: Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a ``metadata.yaml``; raises BagError."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f"{path}: not readable as YAML ({str(exc).splitlines()[0]})") from None
    info = data.get(_ROOT_KEY) if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: no {_ROOT_KEY}")
    return info
