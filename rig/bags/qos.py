"""QoS profiles as bags hold them (the dict form of rosbag2 metadata version 9), both ways to rclpy.

A profile is a mapping of policy names (``history``, ``reliability``, ``durability``,
``liveliness``: lower-case names) and durations (``{"sec", "nsec"}``). Older metadata
(versions 4–8) stores a YAML string with integer policies; :func:`parse_qos` reads both.
"""

from __future__ import annotations

import yaml

from rig.base.contract import split_ns

__all__ = ["INFINITE", "duration_dict", "parse_qos", "qos_dict", "qos_from_profile", "replay_profile"]

#: rmw's "infinite" duration as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: Integer policies of metadata versions 4–8, by index.
_POLICY_NAMES = {
    "history": ["system_default", "keep_last", "keep_all", "unknown"],
    "reliability": ["system_default", "reliable", "best_effort", "unknown", "best_available"],
    "durability": ["system_default", "transient_local", "volatile", "unknown", "best_available"],
    "liveliness": ["system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available"],
}
#: Depth of a replayed topic's queue (1 for a latched one).
REPLAY_DEPTH = 100


def qos_dict(history="keep_last", depth=10, reliability="reliable", durability="volatile",
             deadline=None, lifespan=None, liveliness="automatic", liveliness_lease_duration=None,
             avoid_ros_namespace_conventions=False) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it; durations default to infinite."""
    return {
        "history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
        "deadline": dict(deadline or INFINITE), "lifespan": dict(lifespan or INFINITE),
        "liveliness": liveliness, "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def duration_dict(duration_ns: int) -> dict:
    """A duration [ns] as rosbag2 writes it: ``{"sec", "nsec"}``."""
    sec, nsec = split_ns(duration_ns)
    return {"sec": sec, "nsec": nsec}


def qos_from_profile(profile) -> dict:
    """The dict form of an rclpy ``QoSProfile`` (read by attribute; rclpy is not imported)."""

    def dur(d):
        return duration_dict(d.nanoseconds if hasattr(d, "nanoseconds") else int(d))

    def name(policy):
        return policy.name.lower() if hasattr(policy, "name") else str(policy)

    return qos_dict(history=name(profile.history), depth=profile.depth, reliability=name(profile.reliability),
                    durability=name(profile.durability), deadline=dur(profile.deadline),
                    lifespan=dur(profile.lifespan), liveliness=name(profile.liveliness),
                    liveliness_lease_duration=dur(profile.liveliness_lease_duration),
                    avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def parse_qos(value) -> list[dict]:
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
    out = []
    for item in value:
        if not isinstance(item, dict):
            continue
        item = dict(item)
        for key, table in _POLICY_NAMES.items():
            v = item.get(key)
            if isinstance(v, int) and 0 <= v < len(table):
                item[key] = table[v]
        out.append(item)
    return out


def replay_profile(offered: list[dict]):
    """The rclpy ``QoSProfile`` to republish a topic whose publishers offered ``offered``.

    Reliable unless they were all best effort; transient-local (depth 1) when they all
    were, so that a latched topic stays latched; else volatile, depth :data:`REPLAY_DEPTH`.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    best_effort = offered and all(p.get("reliability") == "best_effort" for p in offered)
    latched = offered and all(p.get("durability") == "transient_local" for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else REPLAY_DEPTH,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
