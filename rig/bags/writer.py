"""Writing a rosbag2 bag directory with one MCAP file, from raw CDR bytes.

The MCAP file has profile ``ros2``; one ``ros2msg`` schema per type holding the full
definition (:func:`rig.bags.typesys.message_definition`); channels with ``cdr`` encoding
and the metadata keys ``offered_qos_profiles`` and ``topic_type_hash``; chunks closed
every :data:`rig.bags.container.CHUNK_INTERVAL_NS` of data; a ``rosbag2`` metadata record
with the serialized bag metadata, as rosbag2 writes it. ``metadata.yaml`` is written on
:meth:`BagWriter.close`: a bag directory with an ``.mcap`` but no ``metadata.yaml`` is
one whose writer did not finish (:func:`rig.bags.recovery.recover` rebuilds it).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from rig.bags.container import CHUNK_INTERVAL_NS, CHUNK_SIZE_BYTES, ChunkedWriter
from rig.bags.metadata import TopicInfo, bag_metadata, first_file_name, write_metadata
from rig.bags.qos import qos_dict
from rig.bags.typesys import message_definition, normalize_type, type_description_hash
from rig.base.errors import BagError

__all__ = ["BagWriter", "check_new_bag_dir"]

#: Who wrote the file (the MCAP header's library, before mcap's own identifier).
LIBRARY = "dd_rig.bag"
_COMPRESSION = {"zstd": "zstd", "lz4": "lz4", "none": "", "": ""}


def check_new_bag_dir(path: Path) -> None:
    """Raise BagError unless ``path`` is absent or an empty directory (where a new bag may go)."""
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise BagError(f"{path}: exists and is not an empty directory")


class BagWriter:
    """Write a rosbag2 bag directory with one MCAP file, from raw CDR bytes.

    Parameters
    ----------
    path : str or Path
        The bag directory; created; must not exist or be empty.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_interval_ns : int
        Close a chunk once it spans this much log time [ns].
    chunk_size : int
        ... or holds this many bytes.
    file_name : str, optional
        The MCAP file's name (default ``<dir name>_0.mcap``).

    Use :meth:`add_topic` (optional: :meth:`write` adds an unknown topic with defaults
    when given its type), :meth:`write`, then :meth:`close` (or a ``with`` block).
    """

    def __init__(self, path, compression: str = "zstd", chunk_interval_ns: int = CHUNK_INTERVAL_NS,
                 chunk_size: int = CHUNK_SIZE_BYTES, file_name: str | None = None):
        self.path = Path(path)
        check_new_bag_dir(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or first_file_name(self.path)
        self.compression = _COMPRESSION[compression]
        self._mcap = ChunkedWriter(self.path / self.file_name, "ros2", LIBRARY, self.compression,
                                   chunk_interval_ns, chunk_size)
        #: Extra ``custom_data`` entries (str → str) for metadata.yaml, e.g. the recorder's receipts.
        self.custom_data: dict[str, str] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.start_ns = None
        self.end_ns = None

    @property
    def closed(self) -> bool:
        return self._mcap.closed

    def add_topic(self, name: str, type_name: str, offered_qos_profiles=None, type_hash: str | None = None,
                  serialization_format: str = "cdr", definition: tuple[str, str] | None = None) -> None:
        """Declare a topic (once; a second call with the same name is ignored).

        ``offered_qos_profiles`` default to one :func:`rig.bags.qos.qos_dict`; ``type_hash``
        and ``definition`` (``(encoding, text)``) to the local type's.
        """
        if name in self.topics:
            return
        type_name = normalize_type(type_name)
        if type_name not in self._schemas:
            encoding, text = definition or message_definition(type_name)
            self._schemas[type_name] = self._mcap.register_schema(type_name, encoding, text.encode())
        qos = list(offered_qos_profiles) if offered_qos_profiles is not None else [qos_dict()]
        info = TopicInfo(name, type_name, 0, serialization_format, qos,
                         type_hash if type_hash is not None else type_description_hash(type_name))
        meta = {"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip() if qos else "",
                "topic_type_hash": info.type_description_hash}
        self._channels[name] = self._mcap.register_channel(name, serialization_format, self._schemas[type_name], meta)
        self.topics[name] = info
        self._sequence[name] = 0

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None,
              type_name: str | None = None) -> None:
        """Append one message (raw CDR bytes, stored as given); publish time defaults to the log time."""
        if topic not in self.topics:
            if type_name is None:
                raise BagError(f"topic {topic} was not added to the bag")
            self.add_topic(topic, type_name)
        t = int(log_time_ns)
        self._sequence[topic] += 1
        self._mcap.add_message(self._channels[topic], t, bytes(data),
                               int(publish_time_ns) if publish_time_ns is not None else t, self._sequence[topic])
        self.topics[topic].count += 1
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        self._mcap.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping of what was written so far."""
        return bag_metadata([self.file_name], self.topics.values(), self.start_ns or 0, self.end_ns or 0,
                            self.compression, custom_data=self.custom_data)

    def close(self) -> dict:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; returns the metadata."""
        if self.closed:
            return self.metadata()
        info = self.metadata()
        self._mcap.finish({"rosbag2": {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)}})
        write_metadata(self.path, info)
        return info

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
