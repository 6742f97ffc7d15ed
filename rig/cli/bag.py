"""``rig info BAG`` (as ``ros2 bag info``) and ``rig recover BAG`` (after a killed recorder)."""

from __future__ import annotations

import json
import sys
from datetime import UTC, datetime

from rig.bags import bag_info, recover
from rig.base.errors import BagError


def _when(ns: int) -> str:
    dt = datetime.fromtimestamp(ns / 1e9, tz=UTC)
    return f"{dt.strftime('%b %d %Y %H:%M:%S')}.{ns % 1_000_000_000:09d} UTC ({ns / 1e9:.9f})"


def _size(nbytes: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if nbytes < 1024 or unit == "GiB":
            return f"{nbytes:.1f} {unit}" if unit != "B" else f"{nbytes} B"
        nbytes /= 1024
    return ""


def format_info(info: dict) -> str:
    """The text ``rig info`` prints for :func:`rig.bags.bag_info`'s ``info``."""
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
    try:
        info = bag_info(args.bag)
    except (BagError, OSError) as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(info) if args.json else format_info(info))
    return 0


def cmd_recover(args) -> int:
    try:
        rep = recover(args.bag, keep_backup=not args.no_backup)
    except (BagError, OSError) as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    if rep.rebuilt:
        span = (rep.end_ns - rep.start_ns) / 1e9 if rep.message_count else 0.0
        print(
            f"{rep.path}: rebuilt with {rep.message_count} messages ({span:.3f} s) on {len(rep.topics)} topics"
            + (f"; the damaged file is kept as {rep.backup.name}" if rep.backup else "")
        )
    else:
        print(f"{rep.path}: {rep.note}")
    return 0


def _bag_command(subparsers, name: str, func, help_text: str, description: str):
    """A subcommand taking one BAG argument."""
    p = subparsers.add_parser(name, help=help_text, description=description)
    p.add_argument("bag", help="bag directory or .mcap file")
    p.set_defaults(func=func)
    return p


def register(subparsers) -> None:
    info = _bag_command(
        subparsers,
        "info",
        cmd_info,
        "what a bag holds (as ros2 bag info)",
        "Duration, start, message count and, per topic, type, count and "
        "mean frequency of a rosbag2 MCAP bag or .mcap file.",
    )
    info.add_argument("--json", action="store_true", help="print one JSON object")
    rec = _bag_command(
        subparsers,
        "recover",
        cmd_recover,
        "rebuild a bag whose recorder was killed",
        "Rewrite a complete, readable bag (and its metadata.yaml) from an "
        "MCAP file truncated by a SIGKILL: every complete chunk is kept.",
    )
    rec.add_argument("--no-backup", action="store_true", help="do not keep the damaged file as <file>.truncated")
