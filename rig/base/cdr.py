"""The nodes' 400 Hz messages serialised straight to CDR bytes (what DDS carries).

rclpy's ``Publisher.publish(msg)`` converts the Python message to its C struct field by
field and then serialises it; for a JointState that conversion was the largest part of
the plant node's tick (38 % of its busy samples, py-spy, 2026-12-14). The rig's
messages have a fixed layout for a given robot (n joints, fixed joint names), so every
byte but the stamp and the numbers is known in advance: each encoder here precomputes
the constant parts (lengths, names, alignment padding) and packs the variable ones with
one ``struct`` call each. ``Publisher.publish(bytes)`` sends them as they are.

Encoding: CDR version 1, little endian, the 4-byte encapsulation header 00 01 00 00;
primitives aligned to their size from the end of that header; strings as uint32 length
(with the terminating NUL) + bytes + NUL; sequences as uint32 count + elements; padding
bytes zero (rclpy leaves them uninitialised; ``padding`` lists their offsets).
``test/base/test_cdr.py`` checks every encoder against ``rclpy.serialization.serialize_message``
byte for byte outside the padding, and round-trips it. Pure Python.
"""

from __future__ import annotations

import struct

from rig.base.contract import split_ns

HEADER = b"\x00\x01\x00\x00"


class _Layout:
    """Bytes of a message built from constant pieces and fixed-size variable pieces."""

    def __init__(self):
        self.pieces = [bytearray(HEADER)]  # bytearray: constant; struct.Struct: variable
        self.pos = 0  # offset from the end of the encapsulation header
        self.padding = []  # offsets (in the whole message) of padding bytes

    def _const(self, data: bytes) -> None:
        if not isinstance(self.pieces[-1], bytearray):
            self.pieces.append(bytearray())
        self.pieces[-1] += data
        self.pos += len(data)

    def align(self, size: int) -> None:
        pad = -self.pos % size
        self.padding += range(len(HEADER) + self.pos, len(HEADER) + self.pos + pad)
        self._const(b"\x00" * pad)

    def u32(self, value: int) -> None:
        self.align(4)
        self._const(struct.pack("<I", value))

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self._const(data)

    def variable(self, fmt: str, size: int, alignment: int) -> None:
        """A variable piece of ``size`` bytes packed with ``fmt`` (no '<': added)."""
        self.align(alignment)
        self.pieces.append(struct.Struct("<" + fmt))
        self.pos += size

    def stamp(self) -> None:
        self.variable("iI", 8, 4)  # builtin_interfaces/Time: int32 sec, uint32 nanosec

    def doubles(self, n: int) -> None:
        """sequence<float64> of n elements (n = 0: just the count)."""
        self.u32(n)
        if n:
            self.variable(f"{n}d", 8 * n, 8)

    def finish(self):
        consts = [bytes(p) if isinstance(p, bytearray) else None for p in self.pieces]
        structs = [p for p in self.pieces if not isinstance(p, bytearray)]
        return consts, structs


class JointStateEncoder:
    """sensor_msgs/JointState with fixed joint names and fixed array lengths.

    Parameters
    ----------
    names : sequence of str
        The joint names (``name``).
    lengths : (int, int, int)
        Lengths of position, velocity, effort (0 for an empty one).
    """

    def __init__(self, names, lengths):
        lay = _Layout()
        lay.stamp()
        lay.string("")  # header.frame_id
        lay.u32(len(names))
        for name in names:
            lay.string(name)
        for n in lengths:
            lay.doubles(n)
        self._consts, self._structs = lay.finish()
        self.lengths = tuple(lengths)
        self.padding = tuple(lay.padding)

    def encode(self, t_ns: int, position=(), velocity=(), effort=()) -> bytes:
        """The CDR bytes of the message stamped ``t_ns`` [ns] with these arrays (floats)."""
        values = [split_ns(t_ns)] + [a for a, n in zip((position, velocity, effort), self.lengths) if n]
        return _join(self._consts, self._structs, values)


class MultiArrayEncoder:
    """std_msgs/Float64MultiArray or Int32MultiArray of n elements, empty layout.

    Parameters
    ----------
    n : int
    kind : "float64" or "int32"
    """

    def __init__(self, n: int, kind: str = "float64"):
        lay = _Layout()
        lay.u32(0)  # layout.dim: empty sequence
        lay.u32(0)  # layout.data_offset
        lay.u32(n)
        if n:
            if kind == "float64":
                lay.variable(f"{n}d", 8 * n, 8)
            elif kind == "int32":
                lay.variable(f"{n}i", 4 * n, 4)
            else:
                raise ValueError(f"kind must be float64 or int32, got {kind!r}")
        self._consts, self._structs = lay.finish()
        self.n = n
        self.padding = tuple(lay.padding)

    def encode(self, data) -> bytes:
        """The CDR bytes of the message with ``data`` (n numbers)."""
        return _join(self._consts, self._structs, [data] if self.n else [])


class ClockEncoder:
    """rosgraph_msgs/Clock: one builtin_interfaces/Time (the plant's /clock in lockstep)."""

    def __init__(self):
        lay = _Layout()
        lay.stamp()
        self._consts, self._structs = lay.finish()
        self.padding = tuple(lay.padding)

    def encode(self, t_ns: int) -> bytes:
        """The CDR bytes of the clock at ``t_ns`` [ns]."""
        return _join(self._consts, self._structs, [split_ns(t_ns)])


def _join(consts, structs, values) -> bytes:
    out = []
    it = iter(zip(structs, values))
    for c in consts:
        if c is not None:
            out.append(c)
        else:
            s, v = next(it)
            out.append(s.pack(*v))
    return b"".join(out)
