"""The MCAP container: chunked writing, completeness, summary and salvage (no ROS knowledge).

What a file holds (schemas, channels, messages, metadata records) is named by the
caller; this module only knows MCAP: the magic bytes at both ends of a finished file,
chunks closed by log-time span or size, the summary a finished file ends with, and the
records a file cut off by a killed writer still holds (read by streaming up to the cut).
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from rig.base.errors import BagError

__all__ = [
    "CHUNK_INTERVAL_NS", "CHUNK_SIZE_BYTES", "MCAP_MAGIC", "ChunkedWriter", "has_magic", "is_complete",
    "read_summary", "salvage",
]

#: A chunk is closed once it spans this much log time [ns] (and on :meth:`ChunkedWriter.flush`).
CHUNK_INTERVAL_NS = 250_000_000
#: ... or holds this many bytes, whichever comes first.
CHUNK_SIZE_BYTES = 4 * 1024 * 1024
#: The 8 bytes an MCAP file starts with and, once its writer finished it, ends with.
MCAP_MAGIC = b"\x89MCAP0\r\n"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


class ChunkedWriter:
    """An MCAP file written in chunks that each span at most ``chunk_interval_ns`` of log time.

    Parameters
    ----------
    path : Path
        The file to create.
    profile : str
        The MCAP profile of the header (e.g. ``"ros2"``).
    library : str
        Who writes the file; ``mcap``'s own identifier is appended.
    compression : {"zstd", "lz4", ""}
        Chunk compression ("" for none).
    chunk_interval_ns : int
        Close a chunk once it spans this much log time [ns].
    chunk_size_bytes : int
        ... or holds this many bytes.

    A closed chunk is handed to the OS at once, so a writer killed with SIGKILL loses at
    most the open chunk; :func:`salvage` reads back everything before it.
    """

    def __init__(self, path: Path, profile: str, library: str, compression: str = "zstd",
                 chunk_interval_ns: int = CHUNK_INTERVAL_NS, chunk_size_bytes: int = CHUNK_SIZE_BYTES):
        self.chunk_interval_ns = int(chunk_interval_ns)
        self._file = open(path, "wb")
        self._mcap = Writer(self._file, chunk_size=chunk_size_bytes, compression=_COMPRESSION[compression])
        self._mcap.start(profile=profile, library=f"{library}; {LIBRARY_IDENTIFIER}")
        self._file.flush()
        self._chunk_t0_ns = None
        self.closed = False

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        return self._mcap.register_schema(name, encoding, data)

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict) -> int:
        return self._mcap.register_channel(topic, message_encoding, schema_id, metadata)

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int, sequence: int) -> None:
        """Append one message; first close the open chunk if it spans ``chunk_interval_ns`` up to this one."""
        if self._chunk_t0_ns is not None and abs(log_time_ns - self._chunk_t0_ns) >= self.chunk_interval_ns:
            self.flush()
        if self._chunk_t0_ns is None:
            self._chunk_t0_ns = log_time_ns
        self._mcap.add_message(channel_id, log_time=log_time_ns, data=data, publish_time=publish_time_ns,
                               sequence=sequence & 0xFFFFFFFF)

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        if self.closed:
            return
        self._mcap.flush()
        self._chunk_t0_ns = None

    def finish(self, metadata: dict[str, dict[str, str]]) -> None:
        """Write the ``metadata`` records (name → {key: value}), the summary and footer; fsync and close."""
        for name, record in metadata.items():
            self._mcap.add_metadata(name, record)
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True


def has_magic(path: Path) -> bool:
    """True when ``path`` is a readable file that starts with :data:`MCAP_MAGIC`."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == MCAP_MAGIC
    except OSError:
        return False


def is_complete(path: Path) -> bool:
    """True when the file starts and ends with the MCAP magic (its writer finished it).

    Raises :class:`BagError` when it is unreadable or does not start with the magic.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            if f.read(8) != MCAP_MAGIC:
                raise BagError(f"{path}: not an MCAP file")
            if size < 16:
                return False
            f.seek(-8, os.SEEK_END)
            tail = f.read(8)
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None
    return tail == MCAP_MAGIC


def read_summary(path: Path, hint: str):
    """The summary of a finished MCAP file (``mcap.records.Summary`` or None); ``hint`` ends the error."""
    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 - a damaged summary
        raise BagError(f"{path}: damaged MCAP summary ({exc}); {hint}") from None


def salvage(path: Path):
    """Every complete record of a (possibly truncated) MCAP file.

    Returns
    -------
    schemas : dict of int → mcap.records.Schema
    channels : dict of int → mcap.records.Channel
    messages : list of mcap.records.Message
        In file order.
    error : Exception or None
        What stopped the stream (the truncation point), None when the file ended cleanly.
    """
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
