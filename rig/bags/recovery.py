"""Recovering a bag whose writer was killed (SIGKILL: no MCAP summary, no ``metadata.yaml``).

Every message of every complete chunk is kept; the partial chunk at the end of the file
is lost (at most :data:`rig.bags.container.CHUNK_INTERVAL_NS` of data). The MCAP file is
rewritten in place (the damaged one is kept as ``<file>.truncated``) and
``metadata.yaml`` written.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from rig.bags.container import is_complete, salvage
from rig.bags.metadata import METADATA_FILE, bag_metadata, load_metadata, write_metadata
from rig.bags.qos import parse_qos
from rig.bags.reader import Bag
from rig.bags.typesys import normalize_type
from rig.bags.writer import BagWriter
from rig.base.errors import BagError

__all__ = ["RecoverReport", "recover"]


@dataclass
class RecoverReport:
    """What :func:`recover` did: the bag, whether it was rebuilt, what it now holds."""

    path: Path
    rebuilt: bool
    message_count: int
    topics: dict
    start_ns: int
    end_ns: int
    backup: Path | None
    note: str


def _mcap_of(p: Path) -> tuple[Path, Path]:
    """``(MCAP file, bag directory)`` of a bag directory or ``.mcap`` path; raises BagError."""
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if not p.is_dir():
        return p, p.parent
    files = sorted(p.glob("*.mcap"))
    meta = p / METADATA_FILE
    if meta.is_file():
        files = [p / r for r in load_metadata(meta).get("relative_file_paths") or []] or files
    if not files:
        raise BagError(f"{p}: not a bag (no .mcap file)")
    if len(files) > 1:
        raise BagError(f"{p}: holds {len(files)} MCAP files; recover handles one")
    return files[0], p


def _complete(mcap_path: Path, bag_dir: Path) -> RecoverReport:
    """A finished MCAP file: write the missing metadata.yaml, if it is missing."""
    bag = Bag(mcap_path)
    if not (bag_dir / METADATA_FILE).is_file():
        write_metadata(bag_dir, bag_metadata([mcap_path.name], list(bag.topics.values()), bag.start_ns, bag.end_ns))
        note = f"{mcap_path.name} is complete; wrote {METADATA_FILE}"
    else:
        note = "bag is complete; nothing to recover"
    return RecoverReport(bag_dir, False, bag.message_count, {t.name: t.count for t in bag.topics.values()},
                         bag.start_ns, bag.end_ns, None, note)


def _rewrite(mcap_path: Path, out_dir: Path):
    """Write every salvaged record of ``mcap_path`` into a new bag ``out_dir``; ``(writer, error)``."""
    schemas, channels, messages, error = salvage(mcap_path)
    writer = BagWriter(out_dir, file_name=mcap_path.name)
    for ch in channels.values():
        schema = schemas.get(ch.schema_id)
        type_name = normalize_type(schema.name) if schema is not None else ""
        definition = (schema.encoding, schema.data.decode()) if schema is not None else ("unknown", "")
        writer.add_topic(ch.topic, type_name, parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                         ch.metadata.get("topic_type_hash", ""), ch.message_encoding, definition)
    for m in sorted(messages, key=lambda m: m.log_time):
        ch = channels.get(m.channel_id)
        if ch is not None:
            writer.write(ch.topic, m.log_time, m.data, m.publish_time)
    writer.close()
    return writer, error


def recover(path, keep_backup: bool = True) -> RecoverReport:
    """Rebuild a complete bag from a directory (or ``.mcap``) whose writer was killed.

    The damaged file is kept as ``<file>.truncated`` unless ``keep_backup`` is false. A
    bag that is already complete is left alone, except that a missing ``metadata.yaml``
    is rebuilt from its MCAP file. A bare ``.mcap`` with no ``metadata.yaml`` beside it
    gets none.
    """
    p = Path(path)
    mcap_path, bag_dir = _mcap_of(p)
    meta = bag_dir / METADATA_FILE
    if is_complete(mcap_path):  # raises BagError unless the file starts as MCAP
        return _complete(mcap_path, bag_dir)
    tmp_dir = bag_dir / ".recover.tmp"
    shutil.rmtree(tmp_dir, ignore_errors=True)
    writer, error = _rewrite(mcap_path, tmp_dir)
    backup = None
    if keep_backup:
        backup = mcap_path.with_name(mcap_path.name + ".truncated")
        mcap_path.replace(backup)
    (tmp_dir / mcap_path.name).replace(mcap_path)
    if p.is_dir() or meta.is_file():
        (tmp_dir / METADATA_FILE).replace(meta)
    shutil.rmtree(tmp_dir)
    return RecoverReport(bag_dir, True, writer.message_count, {t.name: t.count for t in writer.topics.values()},
                         writer.start_ns or 0, writer.end_ns or 0, backup,
                         "kept every complete record; the file was cut off after them" if error
                         else "the file had no summary; every record kept")
