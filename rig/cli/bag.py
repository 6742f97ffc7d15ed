"""``rig info BAG`` (as ``ros2 bag info``) and ``rig recover BAG`` (after a killed recorder)."""

from __future__ import annotations

import json
import sys
from datetime import datetime, timezone


def _when(ns: int) -> str:
    dt = datetime.fromtimestamp(ns / 1e9, tz=timezone.utc)
    return f"{dt.strftime('%b %d %Y %H:%M:%S')}.{ns % 1_000_000_000:09d} UTC ({ns / 1e9:.9f})"


def _size(nbytes: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if nbytes < 1024 or unit == "GiB":
            return f"{nbytes:.1f} {unit}" if unit != "B" else f"{nbytes} B"
        nbytes /= 1024
    return ""


def bag_info(path) -> dict:
    """Duration, start, end, message count and per topic type, count, mean frequency (JSON-ready)."""
    from rig.bags.bag import open_bag

    bag = open_bag(path)
    first, last = {}, {}
    for m in bag.messages():
        first.setdefault(m.topic, m.log_time_ns)
        last[m.topic] = m.log_time_ns
    topics = []
    for name, t in sorted(bag.topics.items()):
        span = (last.get(name, 0) - first.get(name, 0)) / 1e9
        freq = (t.count - 1) / span if t.count > 1 and span > 0 else None
        topics.append({"name": name, "type": t.type, "count": t.count, "serialization_format": t.serialization_format,
                       "frequency_hz": freq, "type_description_hash": t.type_description_hash,
                       "qos": [{k: q.get(k) for k in ("reliability", "durability", "history", "depth")}
                               for q in t.offered_qos_profiles]})
    meta = bag.metadata or {}
    return {
        "path": str(bag.path), "files": [str(f.name) for f in bag.files],
        "size_bytes": sum(f.stat().st_size for f in bag.files),
        "storage_identifier": meta.get("storage_identifier", "mcap"),
        "metadata_version": meta.get("version"), "ros_distro": meta.get("ros_distro"),
        "duration_s": bag.duration_ns / 1e9, "start_ns": bag.start_ns, "end_ns": bag.end_ns,
        "message_count": bag.message_count, "topics": topics,
    }


def format_info(info: dict) -> str:
    w = max([len(t["name"]) for t in info["topics"]] + [5])
    wt = max([len(t["type"]) for t in info["topics"]] + [4])
    lines = [
        f"Files:             {', '.join(info['files'])}",
        f"Bag size:          {_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}"
        + (f" (metadata version {info['metadata_version']})" if info["metadata_version"] else " (no metadata.yaml)"),
        f"ROS Distro:        {info['ros_distro'] or '—'}",
        f"Duration:          {info['duration_s']:.9f}s",
        f"Start:             {_when(info['start_ns'])}",
        f"End:               {_when(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
        "Topic information:",
    ]
    for t in info["topics"]:
        freq = "—" if t["frequency_hz"] is None else f"{t['frequency_hz']:.2f} Hz"
        lines.append(f"  {t['name']:<{w}}  {t['type']:<{wt}}  {t['count']:>8}  {freq:>11}  {t['serialization_format']}")
    return "\n".join(lines)


def cmd_info(args) -> int:
    from rig.base.errors import BagError

    try:
        info = bag_info(args.bag)
    except (BagError, OSError) as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(info) if args.json else format_info(info))
    return 0


def cmd_recover(args) -> int:
    from rig.bags.bag import recover
    from rig.base.errors import BagError

    try:
        rep = recover(args.bag, keep_backup=not args.no_backup)
    except (BagError, OSError) as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    if rep.rebuilt:
        span = (rep.end_ns - rep.start_ns) / 1e9 if rep.message_count else 0.0
        print(f"{rep.path}: rebuilt with {rep.message_count} messages ({span:.3f} s) on {len(rep.topics)} topics"
              + (f"; the damaged file is kept as {rep.backup.name}" if rep.backup else ""))
    else:
        print(f"{rep.path}: {rep.note}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="what a bag holds (as ros2 bag info)",
                              description="Duration, start, message count and, per topic, type, count and "
                                          "mean frequency of a rosbag2 MCAP bag or .mcap file.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_info)

    r = subparsers.add_parser("recover", help="rebuild a bag whose recorder was killed",
                              description="Rewrite a complete, readable bag (and its metadata.yaml) from an "
                                          "MCAP file truncated by a SIGKILL: every complete chunk is kept.")
    r.add_argument("bag", help="bag directory or .mcap file")
    r.add_argument("--no-backup", action="store_true", help="do not keep the damaged file as <file>.truncated")
    r.set_defaults(func=cmd_recover)
