"""``rig live``: serve a running graph's topics to Foxglove over WebSocket until Ctrl-C (rig/engines/live*.py)."""

from __future__ import annotations

import os

from rig.engines.live import DEFAULT_PORT, LiveSettings


def cmd_live(args) -> int:
    from rig.base.processes import ros_env
    from rig.engines.live_server import serve  # rclpy, foxglove

    domain_id = args.domain_id if args.domain_id is not None else os.environ.get("ROS_DOMAIN_ID")
    os.environ.update(ros_env(None if domain_id is None else int(domain_id)))
    robot = None if args.robot == "none" else args.robot
    settings = LiveSettings(
        port=args.port, host=args.host, robot=robot, use_sim_time=args.use_sim_time, max_rate_hz=args.max_rate
    )
    return serve(settings)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "live",
        help="serve a running graph's topics to Foxglove (WebSocket, foxglove.websocket.v1)",
        description="Serve the rig's topics (CDR bytes as DDS delivers them, with their ros2msg schemas), the "
        "arm's /tf and /robot_description over the Foxglove WebSocket protocol on localhost, until Ctrl-C. "
        "Open ws://localhost:PORT in Foxglove; docs/foxglove_layout.json is a layout for it.",
    )
    p.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}, as foxglove_bridge)"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of the graph to watch (default: the shell's; rig run prints its own)",
    )
    p.add_argument(
        "--robot", default="buap_3dof", help="robot file for /tf and /robot_description (default buap_3dof; none: off)"
    )
    p.add_argument(
        "--max-rate",
        type=float,
        default=LiveSettings.max_rate_hz,
        metavar="HZ",
        help=f"forward the 400 Hz topics at most this often (default {LiveSettings.max_rate_hz:g} Hz; 0: all)",
    )
    p.add_argument("--use-sim-time", action="store_true", help="log times from /clock (lockstep runs)")
    p.set_defaults(func=cmd_live)
