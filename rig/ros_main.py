"""How every rig node process starts and stops (the ``main`` of each console script).

rclpy.init / spin / shutdown with the Jazzy traps handled: no ``with rclpy.init()``,
ExternalShutdownException on SIGINT/SIGTERM, the EventsExecutor driven by
``spin_once`` so that it notices the shutdown. A configuration error ends the process
with its one-line message and exit code 2, without a traceback.
"""

from __future__ import annotations

import sys


def run_node(node_factory, args=None) -> int:
    """Create the node with ``node_factory()`` and spin it until shutdown; returns the exit code."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from .robots import ConfigError

    rclpy.init(args=args)
    node = None
    try:
        try:
            node = node_factory()
        except (ConfigError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        try:
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        except ImportError:  # pragma: no cover - older rclpy
            from rclpy.executors import SingleThreadedExecutor
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
