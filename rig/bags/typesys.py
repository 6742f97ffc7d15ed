"""ROS message types for bags: names, full ``ros2msg`` definitions and ``RIHS01`` type hashes.

Definitions and hashes come from the installed interface packages (``share/<pkg>/msg/``:
the ``.msg`` text and the type description ``.json``), else from the rclpy class's field
table, else from rosbags' Jazzy type store (rosbags is a test dependency, imported only
as that last resort). Nothing here needs rclpy.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

from rig.base.errors import BagError
from rig.runtime.messages import message_class

__all__ = ["message_definition", "normalize_type", "split_type", "type_description_hash"]

#: What rosbag2 puts between the definitions of a type and its dependencies (then ``MSG: pkg/Type``).
DELIMITER = "=" * 80 + "\n"
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
# The regular expression rosbag2 uses to find the field types of a .msg text.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_TO_MSG = {"double": "float64", "float": "float32", "long double": "float64", "boolean": "bool",
               "octet": "byte", "int8": "int8", "uint8": "uint8", "int16": "int16", "uint16": "uint16",
               "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64",
               "char": "char", "string": "string", "wstring": "wstring"}
#: How deep a definition may nest before it is refused.
_MAX_DEPTH = 50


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


def _msg_field_type(ftype: str) -> str:
    """One rclpy field type (IDL form: ``sequence<double>``, ``double[3]``, ``string<8>``) as .msg text."""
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
    return ftype + bound


def _msg_text_from_class(type_name: str) -> str | None:
    """A .msg text rebuilt from the rclpy class's field table (fallback; loses constants and comments)."""
    try:
        cls = message_class(normalize_type(type_name))
    except LookupError:
        return None
    if not hasattr(cls, "get_fields_and_field_types"):
        return None
    lines = [f"{_msg_field_type(ftype)} {fname}" for fname, ftype in cls.get_fields_and_field_types().items()]
    return "\n".join(lines) + "\n"


def _msg_text(type_name: str) -> str | None:
    path = _interface_file(type_name, ".msg")
    if path is not None:
        return path.read_text()
    return _msg_text_from_class(type_name)


def _dependencies(text: str, pkg: str) -> list[str]:
    """The non-primitive field types of a .msg text (``pkg/Type``), sorted; relative names get ``pkg``."""
    out = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t not in _PRIMITIVES:
            out.add(t if "/" in t else f"{pkg}/{t}")
    return sorted(out)


def _full_text(type_name: str, seen: set[str], depth: int) -> str:
    if depth <= 0:
        raise BagError(f"definition of {type_name} nests too deeply")
    text = _msg_text(type_name)
    if text is None:
        raise LookupError(type_name)
    result = text
    for dep in _dependencies(text, split_type(type_name)[0]):
        if dep not in seen:
            seen.add(dep)
            result += "\n" + DELIMITER + f"MSG: {dep}\n" + _full_text(dep, seen, depth - 1)
    return result


def _rosbags_store():
    """rosbags' Jazzy type store (rosbags is optional: ImportError without it)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(type_name: str) -> tuple[str, str]:
    """Full concatenated definition of ``type_name`` as rosbag2 stores it: ``(encoding, text)``.

    The encoding is ``ros2msg``; ``("unknown", "")`` when no definition is found.
    Follows rosbag2's ``LocalMessageDefinitionSource::get_full_text``: the root text,
    then every dependency not seen yet (sorted names, depth first), each preceded by
    ``"\\n" + "="*80 + "\\nMSG: pkg/Type\\n"``.
    """
    try:
        return "ros2msg", _full_text(type_name, set(), _MAX_DEPTH)
    except (LookupError, ValueError):
        pass
    try:  # rosbags (a test dependency) knows the common types
        text, _ = _rosbags_store().generate_msgdef(normalize_type(type_name), ros_version=2)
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
        return _rosbags_store().hash_rihs01(full)
    except Exception:  # noqa: BLE001
        return ""
