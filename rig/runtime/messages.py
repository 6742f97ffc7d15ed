"""ROS message classes by their type name (``pkg/msg/Name``): the one lookup of them."""

from __future__ import annotations

import importlib


def message_class(type_name: str):
    """The rclpy message class of ``type_name`` (e.g. ``"sensor_msgs/msg/JointState"``).

    Raises
    ------
    LookupError
        When the name is not ``pkg/ns/Name`` or no installed package defines it.
    """
    try:
        pkg, ns, name = type_name.split("/")
    except ValueError:
        raise LookupError(f"{type_name!r} is not a message type name (pkg/msg/Name)") from None
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise LookupError(f"no message class {type_name!r} is installed") from None
