"""What a bag holds (``rig info``, as ``ros2 bag info``): files, span, and per topic count and rate."""

from __future__ import annotations

from rig.bags.reader import open_bag

__all__ = ["bag_info"]

#: The QoS policies a topic's entry shows.
_QOS_SHOWN = ("reliability", "durability", "history", "depth")


def bag_info(path) -> dict:
    """Duration, start, end, message count and per topic type, count, mean frequency (JSON-ready).

    The mean frequency of a topic [Hz] is (count − 1) / (t_last − t_first) over its log
    times; None for fewer than two messages. Raises BagError for a bag that does not open.
    """
    bag = open_bag(path)
    first_ns, last_ns = {}, {}
    for m in bag.messages():
        first_ns.setdefault(m.topic, m.log_time_ns)
        last_ns[m.topic] = m.log_time_ns
    topics = []
    for name, t in sorted(bag.topics.items()):
        span_s = (last_ns.get(name, 0) - first_ns.get(name, 0)) / 1e9
        freq_hz = (t.count - 1) / span_s if t.count > 1 and span_s > 0 else None
        topics.append({"name": name, "type": t.type, "count": t.count, "serialization_format": t.serialization_format,
                       "frequency_hz": freq_hz, "type_description_hash": t.type_description_hash,
                       "qos": [{k: q.get(k) for k in _QOS_SHOWN} for q in t.offered_qos_profiles]})
    meta = bag.metadata or {}
    return {
        "path": str(bag.path), "files": [str(f.name) for f in bag.files],
        "size_bytes": sum(f.stat().st_size for f in bag.files),
        "storage_identifier": meta.get("storage_identifier", "mcap"),
        "metadata_version": meta.get("version"), "ros_distro": meta.get("ros_distro"),
        "duration_s": bag.duration_ns / 1e9, "start_ns": bag.start_ns, "end_ns": bag.end_ns,
        "message_count": bag.message_count, "topics": topics,
    }
