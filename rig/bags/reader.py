"""Reading bags: rosbag2 MCAP bag directories and bare ``.mcap`` files, in pure Python.

:func:`open_bag` opens our bags, bags of ``ros2 bag record -s mcap`` and of rosbags'
Writer, and a bare ``.mcap`` file (or a directory holding one) without metadata. A file
whose writer did not finish (no summary: killed) is refused with a pointer to
``rig recover``. Errors a user can fix raise :class:`rig.base.errors.BagError`, whose
text is one line.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import NamedTuple

from mcap.reader import make_reader

from rig.bags.container import has_magic, is_complete, read_summary
from rig.bags.metadata import METADATA_FILE, TopicInfo, load_metadata
from rig.bags.qos import parse_qos
from rig.bags.serde import Decoders
from rig.bags.typesys import normalize_type
from rig.base.errors import BagError

__all__ = ["Bag", "BagMessage", "open_bag"]


class BagMessage(NamedTuple):
    """One message of a bag; ``data`` is the raw CDR bytes, or the decoded message when decode=True."""

    topic: str
    type: str
    log_time_ns: int
    data: object
    publish_time_ns: int = 0


def _bag_files(path: Path) -> tuple[Path, list[Path], dict | None]:
    """``(directory, MCAP files, metadata or None)`` of a bag directory or ``.mcap`` file; raises BagError."""
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if not path.is_dir():
        if path.suffix != ".mcap" and not has_magic(path):
            raise BagError(f"{path}: not a bag (neither a bag directory nor an .mcap file)")
        return path.parent, [path], None
    meta = path / METADATA_FILE
    if not meta.is_file():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path}: not a bag (no {METADATA_FILE} and no .mcap file)")
        return path, files, None
    metadata = load_metadata(meta)
    storage = metadata.get("storage_identifier", "")
    if storage != "mcap":
        raise BagError(f"{path}: storage {storage!r} is not supported (only mcap)")
    files = [path / r for r in metadata.get("relative_file_paths") or []]
    missing = [f for f in files if not f.is_file()]
    if missing:
        raise BagError(f"{missing[0]}: listed in {meta.name} but missing")
    if not files:
        raise BagError(f"{meta}: lists no files")
    if (metadata.get("compression_mode") or "").upper() == "FILE":
        raise BagError(f"{path}: file-compressed bags are not supported")
    return path, files, metadata


def truncated_error(path: Path, bag_dir: Path) -> BagError:
    """The error for an MCAP file whose writer did not finish."""
    return BagError(f"{path}: truncated MCAP file (its writer did not finish, e.g. killed); "
                    f"run `rig recover {bag_dir}` to rebuild a readable bag")


def _schema_type(schema) -> str:
    return normalize_type(schema.name) if schema is not None and schema.name else ""


class Bag:
    """A rosbag2 MCAP bag (directory) or a bare ``.mcap`` file, opened for reading.

    Attributes
    ----------
    path : Path
        What was opened (directory or file).
    files : list of Path
        The MCAP files, in order.
    metadata : dict or None
        ``rosbag2_bagfile_information`` from ``metadata.yaml`` (None for a bare file).
    topics : dict of str → TopicInfo
    start_ns, end_ns : int
        Log times [ns] of the first and last message.
    """

    def __init__(self, path):
        self.path = Path(path)
        if self.path.is_file() and self.path.name == METADATA_FILE:
            self.path = self.path.parent
        self.dir, self.files, self.metadata = _bag_files(self.path)
        for f in self.files:
            if not is_complete(f):
                raise truncated_error(f, self.dir if self.path.is_dir() else self.path)
        self._summaries = [read_summary(f, f"try `rig recover {self.dir}`") for f in self.files]
        self.topics = self._collect_topics()
        self.start_ns, self.end_ns = self._time_span()

    def _time_span(self) -> tuple[int, int]:
        """Log times of the first and last message: from the files' statistics, else the metadata."""
        stats = [s.statistics for s in self._summaries if s is not None and s.statistics is not None]
        counts = [s.message_count for s in stats]
        if stats and sum(counts):
            return (min(s.message_start_time for s, c in zip(stats, counts, strict=True) if c),
                    max(s.message_end_time for s, c in zip(stats, counts, strict=True) if c))
        if self.metadata:
            start_ns = int(self.metadata["starting_time"]["nanoseconds_since_epoch"])
            return start_ns, start_ns + int(self.metadata["duration"]["nanoseconds"])
        return 0, 0

    def _collect_topics(self) -> dict[str, TopicInfo]:
        """Topics from the files' channels and statistics, completed by metadata.yaml's entries."""
        topics: dict[str, TopicInfo] = {}
        for s in self._summaries:
            if s is None:
                continue
            counts = s.statistics.channel_message_counts if s.statistics else {}
            for cid, ch in s.channels.items():
                info = topics.setdefault(ch.topic, TopicInfo(
                    ch.topic, _schema_type(s.schemas.get(ch.schema_id)), 0, ch.message_encoding,
                    parse_qos(ch.metadata.get("offered_qos_profiles", "")), ch.metadata.get("topic_type_hash", "")))
                info.count += counts.get(cid, 0)
        counted = any(s is not None and s.statistics for s in self._summaries)
        for entry in (self.metadata or {}).get("topics_with_message_count") or []:
            tm = entry.get("topic_metadata", {})
            name = tm.get("name")
            if not name:
                continue
            info = topics.setdefault(name, TopicInfo(name, tm.get("type", ""), int(entry.get("message_count", 0))))
            info.type = tm.get("type") or info.type
            info.offered_qos_profiles = parse_qos(tm.get("offered_qos_profiles")) or info.offered_qos_profiles
            info.type_description_hash = tm.get("type_description_hash") or info.type_description_hash
            if not counted:
                info.count = int(entry.get("message_count", 0))
        return topics

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def topics_of_type(self, type_name: str) -> list[str]:
        """The topics of ``type_name`` (``pkg/Type`` or ``pkg/msg/Type``), sorted."""
        t = normalize_type(type_name)
        return sorted(name for name, info in self.topics.items() if info.type == t)

    def _file_messages(self, n: int, path: Path, f, wanted, decoders: Decoders | None):
        """``((log time, file index, sequence), BagMessage)`` of one file, in log-time order."""
        try:
            for schema, channel, message in make_reader(f).iter_messages(
                    topics=None if wanted is None else sorted(wanted), log_time_order=True):
                type_name = _schema_type(schema) or self.topics.get(channel.topic, TopicInfo(channel.topic, "")).type
                data = message.data if decoders is None else decoders(schema, type_name)(message.data)
                yield (message.log_time, n, message.sequence), BagMessage(
                    channel.topic, type_name, message.log_time, data, message.publish_time)
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise BagError(f"{path}: cannot read messages ({exc}); try `rig recover {self.dir}`") from None

    def messages(self, topics: Iterable[str] | None = None, decode: bool = False) -> Iterator[BagMessage]:
        """Messages in log-time order (across files): :class:`BagMessage` tuples.

        ``data`` is the raw CDR bytes, or with ``decode=True`` the decoded message
        (attribute access, e.g. ``msg.position``; decoded in pure Python from the
        bag's schema, or from the local definition of the type when the schema is empty).
        """
        wanted = None if topics is None else set(topics)
        decoders = Decoders() if decode else None
        handles = []
        try:
            iters = []
            for n, path in enumerate(self.files):
                handles.append(open(path, "rb"))
                iters.append(self._file_messages(n, path, handles[-1], wanted, decoders))
            for _, msg in heapq.merge(*iters, key=lambda item: item[0]):
                yield msg
        finally:
            for f in handles:
                f.close()


def open_bag(path) -> Bag:
    """Open a bag directory (rosbag2 MCAP) or a bare ``.mcap`` file for reading; raises BagError."""
    return Bag(path)
