"""``rig param get|set NODE NAME [VALUE]``: what ``ros2 param`` does, over the nodes' services.

VALUE is read as YAML (``he2``, ``2.5``, ``[45, 45, 90]``); integers are widened to
doubles when the parameter holds doubles, so ``[45, 45, 90]`` sets a double array.
A refused set prints the node's reason and exits 1.

When a ``rig run`` serves the domain (rig/runtime/param_relay.py), the call goes through
its node over a local socket: no rclpy, no DDS discovery (tens of ms instead of seconds,
and no discovery burst in the running nodes); otherwise over the nodes' services.
"""

from __future__ import annotations

import argparse
import os
import sys

import yaml

from rig.base.processes import apply_ros_env
from rig.runtime import param_relay
from rig.runtime.param import ParamClient


def _common(parser, suffix: str = "") -> None:
    """``--domain-id`` and ``--timeout`` on ``parser``; ``suffix``: their destinations there."""
    parser.add_argument(
        "--domain-id",
        type=int,
        dest="domain_id" + suffix,
        default=argparse.SUPPRESS,
        help="ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        dest="timeout" + suffix,
        default=argparse.SUPPRESS,
        help="seconds to wait for the node (default 5)",
    )


def register(sub) -> None:
    # The options are accepted before and after the action (`rig param --domain-id 3 get …`
    # and `rig param get … --domain-id 3`); after it they go to their own destinations, as an
    # action's parser would otherwise reset what was given before it (argparse).
    p = sub.add_parser("param", help="get or set a parameter of a running node")
    _common(p)
    p.set_defaults(domain_id=None, timeout=5.0)
    ps = p.add_subparsers(dest="action", metavar="ACTION")
    ps.required = True
    g = ps.add_parser("get", help="print a parameter's value")
    g.add_argument("node")
    g.add_argument("name")
    s = ps.add_parser("set", help="set a parameter (the node may refuse, with its reason)")
    s.add_argument("node")
    s.add_argument("name")
    s.add_argument("value")
    for action in (g, s):
        _common(action, "_after")
    p.set_defaults(func=cmd_param)


def options_of(args):
    """``args`` with ``domain_id`` and ``timeout`` as given before or after the action (after wins)."""
    for name in ("domain_id", "timeout"):
        if hasattr(args, name + "_after"):
            setattr(args, name, getattr(args, name + "_after"))
    return args


def _value(text: str):
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _print_value(value) -> None:
    print(yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("\n..."))


def _via_relay(args):
    """The exit code of the call through a run's relay, or None when no run serves the domain."""
    domain = args.domain_id if args.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    req = {"action": args.action, "node": args.node, "name": args.name}
    if args.action == "set":
        req["value"] = _value(args.value)
    try:
        answer = param_relay.request(domain, req, args.timeout)
    except (OSError, ValueError) as exc:  # a run serves the domain but did not answer: say so
        print(f"rig param: the relay of the run on domain {domain} did not answer: {exc}", file=sys.stderr)
        return 2
    if answer is None or answer.get("fallback"):
        return None
    if "not found" in answer.get("error", ""):  # the relay's participant does not see the node: go over DDS
        print(f"rig param: the run's relay: {answer['error']}; asking over DDS", file=sys.stderr)
        return None
    if "error" in answer:
        print(f"rig param: {answer['error']}", file=sys.stderr)
        return 2
    if args.action == "get":
        _print_value(answer["value"])
        return 0
    if answer["ok"]:
        print(f"set {args.name} on {answer['target']}")
        return 0
    print(f"rig param: {answer['target']} refused {args.name}: {answer['reason']}", file=sys.stderr)
    return 1


def cmd_param(args) -> int:
    args = options_of(args)
    code = _via_relay(args)
    if code is not None:
        return code
    import rclpy

    apply_ros_env(args.domain_id)
    rclpy.init()
    node = None
    try:
        node = rclpy.create_node("rig_param")
        client = ParamClient(node, args.node, args.timeout)
        try:
            if args.action == "get":
                _print_value(client.get(args.name))
                return 0
            ok, reason = client.set(args.name, _value(args.value))
        except (TimeoutError, KeyError, ValueError) as exc:
            print(f"rig param: {exc.args[0] if exc.args else exc}", file=sys.stderr)
            return 2
        if ok:
            print(f"set {args.name} on {client.target}")
            return 0
        print(f"rig param: {client.target} refused {args.name}: {reason}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown()
