"""CDR bytes ↔ messages without rclpy: an encoder of plain values, decoders from a bag's schemas.

Both use mcap_ros2's dynamic (de)serialisers generated from a ``ros2msg`` definition
text (:func:`rig.bags.typesys.message_definition`, or the schema a bag holds). The
plain-value builders (:func:`stamp`, :func:`joint_state`, :func:`float64_array`) give
the dicts the encoder takes for the rig's message types.
"""

from __future__ import annotations

from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from rig.bags.typesys import message_definition, normalize_type
from rig.base.contract import split_ns
from rig.base.errors import BagError

__all__ = ["Decoders", "Serializer", "float64_array", "joint_state", "stamp"]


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
            encoding, text = message_definition(type_name)
            if encoding != "ros2msg":
                raise BagError(f"no message definition for {type_name}: cannot encode it")
            enc = self._encoders[type_name] = serialize_dynamic(type_name, text)[type_name]
        data = enc(value)
        # Padded to a multiple of 4 with zeros, as a DDS reader hands the bytes to rosbag2.
        return data + b"\0" * (-len(data) % 4)


class Decoders:
    """Functions bytes → decoded message (attribute access), one per (schema, type), made once."""

    def __init__(self):
        self._cache: dict = {}

    def __call__(self, schema, type_name: str):
        """The decoder of ``type_name``: from the schema's ros2msg text, else the local definition.

        ``schema`` is an ``mcap.records.Schema`` or None. Raises BagError when neither
        definition decodes.
        """
        key = (schema.id if schema is not None else None, type_name)
        fn = self._cache.get(key)
        if fn is None:
            fn = self._cache[key] = _make_decoder(schema, type_name)
        return fn


def _make_decoder(schema, type_name: str):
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
            return fn
    raise BagError(f"no message definition for {type_name}: cannot decode it")


def stamp(t_ns: int) -> dict:
    """A builtin_interfaces/Time as plain values, from integer nanoseconds."""
    sec, nanosec = split_ns(t_ns)
    return {"sec": sec, "nanosec": nanosec}


def joint_state(t_ns: int, names, position=(), velocity=(), effort=()) -> dict:
    """A sensor_msgs/JointState as plain values (stamp ``t_ns`` [ns]; rad, rad/s, N·m)."""
    return {"header": {"stamp": stamp(t_ns), "frame_id": ""}, "name": list(names),
            "position": [float(v) for v in position], "velocity": [float(v) for v in velocity],
            "effort": [float(v) for v in effort]}


def float64_array(values) -> dict:
    """A std_msgs/Float64MultiArray as plain values (empty layout)."""
    return {"layout": {"dim": [], "data_offset": 0}, "data": [float(v) for v in values]}
