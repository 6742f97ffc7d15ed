"""rosbag2 bags in MCAP storage: writer, reader and recovery, in pure Python (no rclpy).

A bag is what ``ros2 bag record -s mcap`` writes on Jazzy: a directory holding

- ``metadata.yaml`` — ``rosbag2_bagfile_information`` **version 9** (storage ``mcap``,
  duration, start, counts, per topic its type, ``cdr``, the offered QoS profiles as a
  YAML list with policy names, and the ``RIHS01_…`` type description hash);
- ``<name>_0.mcap`` — profile ``ros2``; one ``ros2msg`` schema per type holding the full
  concatenated definition exactly as rosbag2's ``LocalMessageDefinitionSource`` builds it
  (the type's ``.msg`` text, then each dependency, depth first in sorted order, after a
  line of 80 ``=`` and ``MSG: pkg/Type``); channels with ``cdr`` encoding and the
  metadata keys ``offered_qos_profiles`` and ``topic_type_hash``; zstd-compressed chunks;
  a ``rosbag2`` metadata record with the serialized bag metadata, as rosbag2 writes it.

The writer stores the CDR bytes it is given, unchanged (the recorder passes the bytes of
raw subscriptions). It closes a chunk as soon as it holds :data:`CHUNK_INTERVAL_NS` of
data (and the recorder flushes on a wall timer too), so a process killed with SIGKILL
loses at most that much; :func:`recover` rebuilds a complete bag from what is left.
``metadata.yaml`` is written when the bag is closed: a bag directory with an ``.mcap``
but no ``metadata.yaml`` is one whose writer did not finish.

The reader (:func:`open_bag`) opens our bags, bags of ``ros2 bag record -s mcap`` and of
rosbags' Writer, and a bare ``.mcap`` file (or a directory holding one) without
metadata. Errors a user can fix raise :class:`BagError`, whose text is one line.
"""

from __future__ import annotations

import heapq
import importlib
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import yaml

from rig.base.errors import BagError

#: rosbag2 metadata version written (Jazzy's).
METADATA_VERSION = 9
#: A chunk is closed once it spans this much log time (and on :meth:`BagWriter.flush`).
CHUNK_INTERVAL_NS = 250_000_000
#: ... or holds this many bytes, whichever comes first.
CHUNK_SIZE_BYTES = 4 * 1024 * 1024
METADATA_FILE = "metadata.yaml"
MCAP_MAGIC = b"\x89MCAP0\r\n"
DELIMITER = "=" * 80 + "\n"
LIBRARY = "dd_rig.bag"

#: rmw's "infinite" duration as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
ZERO = {"sec": 0, "nsec": 0}


# --------------------------------------------------------------------------------------
# Message definitions and type hashes
# --------------------------------------------------------------------------------------

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
# The regular expression rosbag2 uses to find the field types of a .msg text.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → ``(pkg, "msg", Type)``."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"not a ROS type name: {type_name!r}")


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` → ``pkg/msg/Type`` (the form rosbag2 and rclpy use for topic types)."""
    pkg, ns, name = split_type(type_name)
    return f"{pkg}/{ns}/{name}"


def _share_roots() -> list[Path]:
    roots = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots.append(Path(sys.prefix) / "share")
    roots.append(Path(sys.base_prefix) / "share")
    roots.extend(sorted(Path("/opt/ros").glob("*/share")))
    return roots


def _interface_file(type_name: str, ext: str) -> Path | None:
    pkg, ns, name = split_type(type_name)
    for root in _share_roots():
        path = root / pkg / ns / f"{name}{ext}"
        if path.is_file():
            return path
    return None


def _rclpy_class(type_name: str):
    pkg, ns, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        return None


_IDL_TO_MSG = {"double": "float64", "float": "float32", "long double": "float64", "boolean": "bool",
               "octet": "byte", "int8": "int8", "uint8": "uint8", "int16": "int16", "uint16": "uint16",
               "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64",
               "char": "char", "string": "string", "wstring": "wstring"}


def _msg_text_from_class(type_name: str) -> str | None:
    """A .msg text rebuilt from the rclpy class's field table (fallback; loses constants and comments)."""
    cls = _rclpy_class(type_name)
    if cls is None or not hasattr(cls, "get_fields_and_field_types"):
        return None
    lines = []
    for fname, ftype in cls.get_fields_and_field_types().items():
        bound = ""
        m = re.fullmatch(r"sequence<(.+?)(?:, (\d+))?>", ftype)
        if m:
            ftype, bound = m.group(1), f"[<={m.group(2)}]" if m.group(2) else "[]"
        m = re.fullmatch(r"(.+)\[(\d+)\]", ftype)
        if m:
            ftype, bound = m.group(1), f"[{m.group(2)}]"
        m = re.fullmatch(r"(w?string)<(\d+)>", ftype)
        if m:
            ftype = f"{m.group(1)}<={m.group(2)}"
        elif ftype in _IDL_TO_MSG:
            ftype = _IDL_TO_MSG[ftype]
        elif "/" in ftype:
            p, _, n = split_type(ftype)
            ftype = f"{p}/{n}"
        lines.append(f"{ftype}{bound} {fname}")
    return "\n".join(lines) + "\n"


def _msg_text(type_name: str) -> str | None:
    path = _interface_file(type_name, ".msg")
    if path is not None:
        return path.read_text()
    return _msg_text_from_class(type_name)


def message_definition(type_name: str) -> tuple[str, str]:
    """Full concatenated definition of ``type_name`` as rosbag2 stores it: ``(encoding, text)``.

    The encoding is ``ros2msg``; ``("unknown", "")`` when no definition is found.
    Follows rosbag2's ``LocalMessageDefinitionSource::get_full_text``: the root text,
    then every dependency not seen yet (sorted names, depth first), each preceded by
    ``"\\n" + "="*80 + "\\nMSG: pkg/Type\\n"``.
    """
    seen: set[str] = set()

    def deps(text: str, pkg: str) -> list[str]:
        out = set()
        for m in _MSG_FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVES:
                continue
            out.add(t if "/" in t else f"{pkg}/{t}")
        return sorted(out)

    def full(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"definition of {type_name} nests too deeply")
        text = _msg_text(name)
        if text is None:
            raise LookupError(name)
        result = text
        for dep in deps(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + full(dep, depth - 1)
        return result

    try:
        return "ros2msg", full(type_name, 50)
    except (LookupError, ValueError):
        pass
    try:  # rosbags (a test dependency) knows the common types
        from rosbags.typesys import Stores, get_typestore

        text, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(normalize_type(type_name), ros_version=2)
        return "ros2msg", text
    except Exception:  # noqa: BLE001 - any failure means "no definition"
        return "unknown", ""


def type_description_hash(type_name: str) -> str:
    """``RIHS01_…`` hash of ``type_name``: from the package's type description JSON, else rosbags; or ""."""
    full = normalize_type(type_name)
    path = _interface_file(full, ".json")
    if path is not None:
        try:
            for entry in json.loads(path.read_text()).get("type_hashes", []):
                if entry.get("type_name") == full:
                    return entry["hash_string"]
        except (OSError, ValueError, KeyError, TypeError):
            pass
    try:
        from rosbags.typesys import Stores, get_typestore

        return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(full)
    except Exception:  # noqa: BLE001
        return ""


# --------------------------------------------------------------------------------------
# QoS profiles (the dict form of metadata version 9)
# --------------------------------------------------------------------------------------

def qos_dict(history="keep_last", depth=10, reliability="reliable", durability="volatile",
             deadline=None, lifespan=None, liveliness="automatic", liveliness_lease_duration=None,
             avoid_ros_namespace_conventions=False) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it."""
    return {
        "history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
        "deadline": dict(deadline or INFINITE), "lifespan": dict(lifespan or INFINITE),
        "liveliness": liveliness, "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def _parse_qos(value) -> list[dict]:
    """Offered QoS profiles from metadata (v9 list, or the v4–v8 YAML string with integer policies)."""
    if not value:
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    names = {
        "history": ["system_default", "keep_last", "keep_all", "unknown"],
        "reliability": ["system_default", "reliable", "best_effort", "unknown", "best_available"],
        "durability": ["system_default", "transient_local", "volatile", "unknown", "best_available"],
        "liveliness": ["system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
                       "best_available"],
    }
    out = []
    for item in value:
        if not isinstance(item, dict):
            continue
        item = dict(item)
        for key, table in names.items():
            v = item.get(key)
            if isinstance(v, int) and 0 <= v < len(table):
                item[key] = table[v]
        out.append(item)
    return out


# --------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------

@dataclass
class TopicInfo:
    """One topic of a bag."""

    name: str
    type: str
    count: int = 0
    serialization_format: str = "cdr"
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""

    def metadata_entry(self) -> dict:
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
    """The ``rosbag2_bagfile_information`` mapping (version 9) of a single-file bag."""
    topics = list(topics)
    count = sum(t.count for t in topics)
    if count == 0:
        start_ns = end_ns = 0
    duration = max(0, end_ns - start_ns)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(count),
        "topics_with_message_count": [t.metadata_entry() for t in topics],
        # Chunk compression is internal to MCAP: rosbag2 records no bag-level compression for it.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(file_names),
        "files": [
            {"path": name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
             "duration": {"nanoseconds": int(duration)},
             "message_count": int(file_counts[i] if file_counts else count)}
            for i, name in enumerate(file_names)
        ],
        "custom_data": ({**({"dd_rig.chunk_compression": compression} if compression else {}),
                         **(custom_data or {})} or None),
        "ros_distro": "jazzy",
    }


def dump_metadata(info: dict) -> str:
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False, default_flow_style=False)


class BagWriter:
    """Write a rosbag2 bag directory with one MCAP file, from raw CDR bytes.

    Parameters
    ----------
    path : str or Path
        The bag directory; created; must not exist or be empty.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_interval_ns : int
        Close a chunk once it spans this much log time.

    Use :meth:`add_topic` (optional: :meth:`write` adds an unknown topic with defaults
    when given its type), :meth:`write`, then :meth:`close` (or a ``with`` block).
    """

    def __init__(self, path, compression: str = "zstd", chunk_interval_ns: int = CHUNK_INTERVAL_NS,
                 chunk_size: int = CHUNK_SIZE_BYTES, file_name: str | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"{self.path}: exists and is not an empty directory")
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f"{self.path.name}_0.mcap"
        self.compression = {"zstd": "zstd", "lz4": "lz4", "none": "", "": ""}[compression]
        ctype = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}[self.compression]
        self._file = open(self.path / self.file_name, "wb")
        self._mcap = Writer(self._file, chunk_size=chunk_size, compression=ctype)
        from mcap.writer import LIBRARY_IDENTIFIER
        self._mcap.start(profile="ros2", library=f"{LIBRARY}; {LIBRARY_IDENTIFIER}")
        self._file.flush()
        self.chunk_interval_ns = int(chunk_interval_ns)
        #: Extra ``custom_data`` entries (str → str) for metadata.yaml, e.g. the recorder's receipts.
        self.custom_data: dict[str, str] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._chunk_t0 = None
        self._sequence: dict[str, int] = {}
        self.start_ns = None
        self.end_ns = None
        self.closed = False

    # -- topics -------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles=None, type_hash: str | None = None,
                  serialization_format: str = "cdr", definition: tuple[str, str] | None = None) -> None:
        """Declare a topic (once; a second call with the same name is ignored)."""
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

    # -- messages -----------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None,
              type_name: str | None = None) -> None:
        """Append one message (raw CDR bytes, stored as given)."""
        if topic not in self.topics:
            if type_name is None:
                raise BagError(f"topic {topic} was not added to the bag")
            self.add_topic(topic, type_name)
        t = int(log_time_ns)
        if self._chunk_t0 is not None and abs(t - self._chunk_t0) >= self.chunk_interval_ns:
            self.flush()
        if self._chunk_t0 is None:
            self._chunk_t0 = t
        self._sequence[topic] += 1
        self._mcap.add_message(self._channels[topic], log_time=t, data=bytes(data),
                               publish_time=int(publish_time_ns) if publish_time_ns is not None else t,
                               sequence=self._sequence[topic] & 0xFFFFFFFF)
        self.topics[topic].count += 1
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        if self.closed:
            return
        self._mcap.flush()
        self._chunk_t0 = None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self) -> dict:
        return bag_metadata([self.file_name], self.topics.values(), self.start_ns or 0, self.end_ns or 0,
                            self.compression, custom_data=self.custom_data)

    def close(self) -> dict:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; returns the metadata."""
        if self.closed:
            return self.metadata()
        info = self.metadata()
        text = dump_metadata(info)
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        tmp = self.path / (METADATA_FILE + ".tmp")
        tmp.write_text(text)
        tmp.replace(self.path / METADATA_FILE)
        self.closed = True
        return info

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# --------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------

class BagMessage(NamedTuple):
    topic: str
    type: str
    log_time_ns: int
    data: object  # bytes, or the decoded message when decode=True
    publish_time_ns: int = 0


def _is_complete_mcap(path: Path) -> bool:
    """True when the file starts and ends with the MCAP magic (its writer finished it)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(8)
            if head != MCAP_MAGIC:
                raise BagError(f"{path}: not an MCAP file")
            if size < 16:
                return False
            f.seek(-8, os.SEEK_END)
            tail = f.read(8)
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None
    return tail == MCAP_MAGIC


def _truncated(path: Path, bag_dir: Path) -> BagError:
    return BagError(f"{path}: truncated MCAP file (its writer did not finish, e.g. killed); "
                    f"run `rig recover {bag_dir}` to rebuild a readable bag")


def _decoder_for(schema, type_name: str, cache: dict):
    """A function bytes → decoded message, from the schema's ros2msg text (else our local definition)."""
    key = (schema.id if schema is not None else None, type_name)
    if key in cache:
        return cache[key]
    from mcap_ros2._dynamic import generate_dynamic

    fn = None
    candidates = []
    if schema is not None and schema.encoding == "ros2msg" and schema.data:
        candidates.append((schema.name, schema.data.decode()))
    enc, text = message_definition(type_name)
    if enc == "ros2msg":
        candidates.append((type_name, text))
    for name, text in candidates:
        try:
            table = generate_dynamic(name, text)
        except Exception:  # noqa: BLE001 - try the next definition
            continue
        fn = table.get(name) or table.get(normalize_type(name))
        if fn is not None:
            break
    if fn is None:
        raise BagError(f"no message definition for {type_name}: cannot decode it")
    cache[key] = fn
    return fn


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
        Log times of the first and last message.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.metadata = None
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or directory")
        if self.path.is_file() and self.path.name == METADATA_FILE:
            self.path = self.path.parent
        if self.path.is_dir():
            self.dir = self.path
            meta = self.path / METADATA_FILE
            if meta.is_file():
                self.metadata = self._load_metadata(meta)
                storage = self.metadata.get("storage_identifier", "")
                if storage != "mcap":
                    raise BagError(f"{self.path}: storage {storage!r} is not supported (only mcap)")
                rel = self.metadata.get("relative_file_paths") or []
                self.files = [self.path / r for r in rel]
                missing = [f for f in self.files if not f.is_file()]
                if missing:
                    raise BagError(f"{missing[0]}: listed in {meta.name} but missing")
                if not self.files:
                    raise BagError(f"{meta}: lists no files")
                if (self.metadata.get("compression_mode") or "").upper() == "FILE":
                    raise BagError(f"{self.path}: file-compressed bags are not supported")
            else:
                self.files = sorted(self.path.glob("*.mcap"))
                if not self.files:
                    raise BagError(f"{self.path}: not a bag (no {METADATA_FILE} and no .mcap file)")
        else:
            self.dir = self.path.parent
            if self.path.suffix != ".mcap" and not self._magic_ok(self.path):
                raise BagError(f"{self.path}: not a bag (neither a bag directory nor an .mcap file)")
            self.files = [self.path]
        for f in self.files:
            if not _is_complete_mcap(f):
                raise _truncated(f, self.dir if self.path.is_dir() else self.path)
        self._summaries = [self._summary(f) for f in self.files]
        self.topics = self._collect_topics()
        stats = [s.statistics for s in self._summaries if s is not None and s.statistics is not None]
        counts = [s.message_count for s in stats]
        if stats and sum(counts):
            self.start_ns = min(s.message_start_time for s, c in zip(stats, counts) if c)
            self.end_ns = max(s.message_end_time for s, c in zip(stats, counts) if c)
        elif self.metadata:
            self.start_ns = int(self.metadata["starting_time"]["nanoseconds_since_epoch"])
            self.end_ns = self.start_ns + int(self.metadata["duration"]["nanoseconds"])
        else:
            self.start_ns = self.end_ns = 0

    @staticmethod
    def _magic_ok(path: Path) -> bool:
        try:
            with open(path, "rb") as f:
                return f.read(8) == MCAP_MAGIC
        except OSError:
            return False

    @staticmethod
    def _load_metadata(meta: Path) -> dict:
        try:
            data = yaml.safe_load(meta.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise BagError(f"{meta}: not readable as YAML ({str(exc).splitlines()[0]})") from None
        info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
        if not isinstance(info, dict):
            raise BagError(f"{meta}: no rosbag2_bagfile_information")
        return info

    def _summary(self, path: Path):
        from mcap.reader import make_reader

        try:
            with open(path, "rb") as f:
                return make_reader(f).get_summary()
        except Exception as exc:  # noqa: BLE001 - a damaged summary
            raise BagError(f"{path}: damaged MCAP summary ({exc}); try `rig recover {self.dir}`") from None

    def _collect_topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for s in self._summaries:
            if s is None:
                continue
            counts = s.statistics.channel_message_counts if s.statistics else {}
            for cid, ch in s.channels.items():
                schema = s.schemas.get(ch.schema_id)
                type_name = normalize_type(schema.name) if schema is not None and schema.name else ""
                info = topics.setdefault(ch.topic, TopicInfo(
                    ch.topic, type_name, 0, ch.message_encoding,
                    _parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                    ch.metadata.get("topic_type_hash", "")))
                info.count += counts.get(cid, 0)
        if self.metadata:
            for entry in self.metadata.get("topics_with_message_count") or []:
                tm = entry.get("topic_metadata", {})
                name = tm.get("name")
                if not name:
                    continue
                info = topics.setdefault(name, TopicInfo(name, tm.get("type", ""), int(entry.get("message_count", 0))))
                info.type = tm.get("type") or info.type
                info.offered_qos_profiles = _parse_qos(tm.get("offered_qos_profiles")) or info.offered_qos_profiles
                info.type_description_hash = tm.get("type_description_hash") or info.type_description_hash
                if not any(s is not None and s.statistics for s in self._summaries):
                    info.count = int(entry.get("message_count", 0))
        return topics

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def topics_of_type(self, type_name: str) -> list[str]:
        t = normalize_type(type_name)
        return sorted(name for name, info in self.topics.items() if info.type == t)

    def messages(self, topics: Iterable[str] | None = None, decode: bool = False) -> Iterator[BagMessage]:
        """Messages in log-time order (across files): :class:`BagMessage` tuples.

        ``data`` is the raw CDR bytes, or with ``decode=True`` the decoded message
        (attribute access, e.g. ``msg.position``; decoded in pure Python from the
        bag's schema, or from the local definition of the type when the schema is empty).
        """
        from mcap.reader import make_reader

        wanted = None if topics is None else set(topics)
        iters = []
        handles = []
        cache: dict = {}
        try:
            for n, path in enumerate(self.files):
                f = open(path, "rb")
                handles.append(f)
                reader = make_reader(f)

                def gen(reader=reader, n=n, path=path):
                    try:
                        for schema, channel, message in reader.iter_messages(
                                topics=None if wanted is None else sorted(wanted), log_time_order=True):
                            type_name = normalize_type(schema.name) if schema is not None and schema.name \
                                else self.topics.get(channel.topic, TopicInfo(channel.topic, "")).type
                            data = message.data
                            if decode:
                                data = _decoder_for(schema, type_name, cache)(data)
                            yield (message.log_time, n, message.sequence), BagMessage(
                                channel.topic, type_name, message.log_time, data, message.publish_time)
                    except BagError:
                        raise
                    except Exception as exc:  # noqa: BLE001
                        raise BagError(f"{path}: cannot read messages ({exc}); "
                                       f"try `rig recover {self.dir}`") from None
                iters.append(gen())
            for _, msg in heapq.merge(*iters, key=lambda item: item[0]):
                yield msg
        finally:
            for f in handles:
                f.close()


def open_bag(path) -> Bag:
    """Open a bag directory (rosbag2 MCAP) or a bare ``.mcap`` file for reading; raises BagError."""
    return Bag(path)


# --------------------------------------------------------------------------------------
# Recovery
# --------------------------------------------------------------------------------------

@dataclass
class RecoverReport:
    path: Path
    rebuilt: bool
    message_count: int
    topics: dict
    start_ns: int
    end_ns: int
    backup: Path | None
    note: str


def _salvage(path: Path):
    """Schemas, channels and messages of every complete record of a (possibly truncated) MCAP file."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, messages = {}, {}, []
    error = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 31).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except Exception as exc:  # noqa: BLE001 - the truncation point
            error = exc
    return schemas, channels, messages, error


def recover(path, keep_backup: bool = True) -> RecoverReport:
    """Rebuild a complete bag from a directory (or ``.mcap``) whose writer was killed.

    Every message of every complete chunk is kept; the partial chunk at the end of the
    file is lost (at most :data:`CHUNK_INTERVAL_NS` of data). The MCAP file is rewritten
    in place (the damaged one is kept as ``<file>.truncated`` unless ``keep_backup`` is
    false) and ``metadata.yaml`` written. A bag that is already complete is left alone,
    except that a missing ``metadata.yaml`` is rebuilt from its MCAP file.
    """
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if p.is_dir():
        files = sorted(p.glob("*.mcap"))
        meta = p / METADATA_FILE
        if meta.is_file():
            info = Bag._load_metadata(meta)
            files = [p / r for r in info.get("relative_file_paths") or []] or files
        if not files:
            raise BagError(f"{p}: not a bag (no .mcap file)")
        if len(files) > 1:
            raise BagError(f"{p}: holds {len(files)} MCAP files; recover handles one")
        mcap_path, bag_dir = files[0], p
    else:
        mcap_path, bag_dir = p, p.parent
        meta = bag_dir / METADATA_FILE
    with open(mcap_path, "rb") as f:
        if f.read(8) != MCAP_MAGIC:
            raise BagError(f"{mcap_path}: not an MCAP file")
    complete = _is_complete_mcap(mcap_path)
    if complete:
        bag = Bag(mcap_path)
        if not meta.is_file():
            topics = list(bag.topics.values())
            text = dump_metadata(bag_metadata([mcap_path.name], topics, bag.start_ns, bag.end_ns))
            meta.write_text(text)
            note = f"{mcap_path.name} is complete; wrote {METADATA_FILE}"
        else:
            note = "bag is complete; nothing to recover"
        return RecoverReport(bag_dir, False, bag.message_count, {t.name: t.count for t in bag.topics.values()},
                             bag.start_ns, bag.end_ns, None, note)

    schemas, channels, messages, error = _salvage(mcap_path)
    tmp_dir = bag_dir / ".recover.tmp"
    if tmp_dir.exists():
        for child in tmp_dir.iterdir():
            child.unlink()
        tmp_dir.rmdir()
    writer = BagWriter(tmp_dir, file_name=mcap_path.name)
    for ch in channels.values():
        schema = schemas.get(ch.schema_id)
        type_name = normalize_type(schema.name) if schema is not None else ""
        definition = (schema.encoding, schema.data.decode()) if schema is not None else ("unknown", "")
        writer.add_topic(ch.topic, type_name, _parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                         ch.metadata.get("topic_type_hash", ""), ch.message_encoding, definition)
    messages.sort(key=lambda m: m.log_time)
    for m in messages:
        ch = channels.get(m.channel_id)
        if ch is None:
            continue
        writer.write(ch.topic, m.log_time, m.data, m.publish_time)
    writer.close()
    backup = None
    if keep_backup:
        backup = mcap_path.with_name(mcap_path.name + ".truncated")
        mcap_path.replace(backup)
    (tmp_dir / mcap_path.name).replace(mcap_path)
    if p.is_dir() or meta.is_file():  # a bare .mcap elsewhere gets no metadata.yaml next to it
        (tmp_dir / METADATA_FILE).replace(meta)
    else:
        (tmp_dir / METADATA_FILE).unlink()
    tmp_dir.rmdir()
    return RecoverReport(bag_dir, True, writer.message_count, {t.name: t.count for t in writer.topics.values()},
                         writer.start_ns or 0, writer.end_ns or 0, backup,
                         "kept every complete record; the file was cut off after them" if error
                         else "the file had no summary; every record kept")


# --------------------------------------------------------------------------------------
# Serialising without rclpy (synthetic bags, batch runs)
# --------------------------------------------------------------------------------------

class Serializer:
    """CDR-encode plain values (dicts, lists, numbers) of any type with a local definition.

    Pure Python (mcap_ros2's encoder on the rosbag2 definition text); the padding is
    clean zeros, unlike ``rclpy.serialization.serialize_message`` after an empty trailing
    array, and the length a multiple of 4 (what a raw subscription receives from DDS).
    """

    def __init__(self):
        self._encoders = {}

    def __call__(self, type_name: str, value) -> bytes:
        type_name = normalize_type(type_name)
        enc = self._encoders.get(type_name)
        if enc is None:
            from mcap_ros2._dynamic import serialize_dynamic

            encoding, text = message_definition(type_name)
            if encoding != "ros2msg":
                raise BagError(f"no message definition for {type_name}: cannot encode it")
            enc = self._encoders[type_name] = serialize_dynamic(type_name, text)[type_name]
        data = enc(value)
        # Padded to a multiple of 4 with zeros, as a DDS reader hands the bytes to rosbag2.
        return data + b"\0" * (-len(data) % 4)


def _stamp(t_ns: int) -> dict:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def joint_state(t_ns: int, names, position=(), velocity=(), effort=()) -> dict:
    """A sensor_msgs/JointState as plain values (for :class:`Serializer`)."""
    return {"header": {"stamp": _stamp(t_ns), "frame_id": ""}, "name": list(names),
            "position": [float(v) for v in position], "velocity": [float(v) for v in velocity],
            "effort": [float(v) for v in effort]}


def float64_array(values) -> dict:
    return {"layout": {"dim": [], "data_offset": 0}, "data": [float(v) for v in values]}
