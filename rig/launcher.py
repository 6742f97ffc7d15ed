"""``rig run``: start the graph, each node in its own process, run an experiment, report.

1. Read and check the experiment's parameter file (a bad one stops here, exit 2).
2. Start robot_sim_node, encoder_node and controller_node — the same executables
   ``ros2 run dd_rig <node>`` starts — with ``--ros-args --params-file``.
3. Wait, with a timeout, until the graph is connected (the monitor, a node inside
   ``rig``, sees every publisher and subscription and a first command), then enable
   the plant's drives (it starts with its brake on: ``enabled:=false``).
4. Count ``duration / T`` plant samples, stop every process (SIGINT, then escalate),
   print the summary: final error per joint [deg], peak torque [N·m], samples.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from . import contract
from .processes import apply_ros_env, executable, ros_env, start, stop
from .robots import ConfigError, config_dir, load_robot

DEFAULT_CONFIG = "buap_45_45_90.yaml"
NODES = (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE)
MODES = ("realtime", "lockstep")


def register(sub) -> None:
    p = sub.add_parser("run", help="run the rig under a controller (nodes as separate processes)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=DEFAULT_CONFIG,
                   help=f"experiment parameter file (path, or a name in config/; default {DEFAULT_CONFIG})")
    p.add_argument("--law", help="control law (overrides the config's)")
    p.add_argument("--target", nargs="+", type=float, metavar="DEG", help="target q_d [deg], one per joint")
    p.add_argument("--duration", type=float, default=5.0, help="seconds of simulated time (default 5)")
    p.add_argument("--mode", choices=MODES, default="realtime",
                   help="realtime: 400 Hz wall timers (default); lockstep: simulated time, the plant steps "
                        "when the command for the last sample arrives, as fast as the graph goes")
    p.add_argument("--rate-factor", type=float, default=0.0,
                   help="lockstep pacing: at most this many simulated s per wall s (default 0: unpaced)")
    p.add_argument("--composed", action="store_true",
                   help="all nodes in one process under one executor (over real topics)")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of every process (default: $ROS_DOMAIN_ID, else 0)")
    p.add_argument("--log-dir", type=Path, default=None, help="where the nodes' logs go (default: a temp folder)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_run)


def resolve_config(name) -> Path:
    """A parameter file given as a path, or as a file name inside config/."""
    path = Path(name)
    if path.exists():
        return path
    candidate = config_dir() / name
    if candidate.exists():
        return candidate
    raise ConfigError(name, "-", f"no such file (nor in {config_dir()})")


def read_experiment(path: Path) -> dict:
    """The parts of a parameter file ``rig run`` needs: robot, law, target (raises ConfigError)."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(path, "-", f"not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "-", "expected a ROS 2 parameter file (node: ros__parameters: ...)")

    def section(node):
        sec = data.get(node, {})
        if not isinstance(sec, dict):
            raise ConfigError(path, node, "expected a mapping")
        params = sec.get("ros__parameters", {})
        if not isinstance(params, dict):
            raise ConfigError(path, f"{node}.ros__parameters", "expected a mapping")
        return params

    common, ctrl = section("/**"), section(contract.CONTROLLER_NODE)
    robot = ctrl.get("robot", common.get("robot", "buap_3dof"))
    return {"robot": robot, "controller": ctrl}


def controller_values(ctrl: dict) -> dict:
    """Flatten nested gain groups (``he1: {kv_nm: …}`` → ``he1.kv_nm``) as ROS does."""
    out = {}

    def walk(prefix, d):
        for k, v in d.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(key + ".", v)
            else:
                out[key] = v

    walk("", ctrl)
    return out


def cmd_run(args) -> int:
    from controller_node.settings import GAIN_PARAMETERS, check

    cfg_path = resolve_config(args.config)
    exp = read_experiment(cfg_path)
    robot = load_robot(exp["robot"])
    values = controller_values(exp["controller"])
    values.setdefault("law", "he1")
    for name in GAIN_PARAMETERS:
        values.setdefault(name, [0.0] * robot["n"])
    if args.law:
        values["law"] = args.law
    if args.target:
        values["target_deg"] = [float(v) for v in args.target]
    reason = check(values, robot)
    if reason:
        raise ConfigError(cfg_path, "controller_node", reason)
    if not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError("--duration", "-", "must be a positive number of seconds")

    import tempfile

    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="rig_run_"))
    env = ros_env(args.domain_id)
    # Node-specific entries of a parameter file beat `-p` overrides, so the run's own
    # settings go into a second file, which wins over the first.
    n_samples = int(round(args.duration / robot["sample_period_s"]))
    overrides = log_dir / "overrides.yaml"
    overrides.write_text(json.dumps(run_overrides(values, args.mode, n_samples, args.rate_factor)))
    children = []
    try:
        ros_args = ["--ros-args", "--params-file", str(cfg_path), "--params-file", str(overrides)]
        if args.composed:
            children.append(start("composed", [sys.executable, "-m", "rig.composed", *ros_args], env, log_dir))
        else:
            for node in NODES:
                children.append(start(node, [executable(node), *ros_args], env, log_dir))
        summary = monitor(children, robot, values, n_samples, args.mode, args.domain_id)
    finally:
        stop(children)
    if summary.get("error"):
        print(f"rig run: {summary['error']}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary))
    else:
        print_summary(summary, robot)
    return 0


def run_overrides(values: dict, mode: str, n_samples: int, rate_factor: float, observers: int = 1) -> dict:
    """The second parameter file of a run: its law and target, mode, and sample budget.

    ``observers``: readers of every rig topic besides the graph's own (the monitor, the
    recorder) that lockstep outputs wait for.
    """
    sim = {"mode": mode, "use_sim_time": mode == "lockstep", "observers": observers}
    return {
        contract.PLANT_NODE: {"ros__parameters": {"enabled": False, "mode": mode, "max_samples": n_samples,
                                                  "rate_factor": float(rate_factor), "observers": observers}},
        contract.ESTIMATOR_NODE: {"ros__parameters": dict(sim)},
        contract.CONTROLLER_NODE: {"ros__parameters": {**sim, "law": values["law"],
                                                       "target_deg": [float(v) for v in values["target_deg"]]}},
    }


def monitor(children, robot: dict, values: dict, n_samples: int, mode: str, domain_id) -> dict:
    """Wait for the graph, enable the drives, follow the run to its last sample, summarise it.

    Connected means: the monitor sees the counts, estimate and command topics each with
    their publisher and subscriber and the truth topic with its publisher (in realtime
    also a first command: the controller already acts on the braked samples). Then the
    plant's ``enabled`` parameter is set; it steps ``n_samples`` times (``max_samples``)
    and stamps each truth with k·T, so the run ends at the truth stamped n·T.
    """
    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    from .param import ParamClient

    apply_ros_env(domain_id)
    period_ns = round(robot["sample_period_s"] * 1e9)
    target = np.radians(np.asarray(values["target_deg"], dtype=float))
    state = {"count": 0, "peak": np.zeros(robot["n"]), "last": None, "commands": 0}

    rclpy.init()
    node = None
    try:
        node = rclpy.create_node("rig_run_monitor")
        def on_truth(msg):
            k = round(contract.stamp_to_ns(msg.header.stamp) / period_ns)
            if k < 1 or state["last"] is not None:
                return
            state["count"] += 1  # samples seen (some may be missed under load; the final one is not)
            state["peak"] = np.maximum(state["peak"], np.abs(np.asarray(msg.effort)))
            if k >= n_samples:
                state["last"] = np.asarray(msg.position)

        def on_command(msg):
            state["commands"] += 1

        # The monitor reads every rig topic, so that it is one observer of each in lockstep.
        deep = contract.rig_qos(contract.LOCKSTEP_QOS_DEPTH)
        node.create_subscription(JointState, contract.TRUE_JOINT_STATES, on_truth, deep)
        node.create_subscription(Float64MultiArray, contract.DEFAULT_COMMAND_TOPIC, on_command, deep)
        node.create_subscription(Int32MultiArray, contract.ENCODER_COUNTS, lambda m: None, deep, raw=True)
        node.create_subscription(JointState, contract.JOINT_STATES, lambda m: None, deep, raw=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)

        def dead():
            for c in children:
                if not c.alive():
                    return f"{c.name} exited with code {c.popen.returncode}: {c.tail(3) or '(no output)'}"
            return None

        def connected():
            cmd = contract.DEFAULT_COMMAND_TOPIC
            return (node.count_publishers(contract.ENCODER_COUNTS) >= 1
                    and node.count_subscribers(contract.ENCODER_COUNTS) >= 1
                    and node.count_publishers(contract.JOINT_STATES) >= 1
                    and node.count_subscribers(contract.JOINT_STATES) >= 1
                    and node.count_publishers(cmd) >= 1 and node.count_subscribers(cmd) >= 2
                    and node.count_publishers(contract.TRUE_JOINT_STATES) >= 1
                    and (state["commands"] > 0 or mode == "lockstep"))

        def spin_until(cond, deadline, what):
            while not cond():
                executor.spin_once(timeout_sec=0.05)
                problem = dead()
                if problem:
                    return problem
                if time.monotonic() > deadline:
                    return f"timed out waiting for {what}; node logs in {children[0].log_path.parent}"
            return None

        problem = spin_until(connected, time.monotonic() + 30.0, "the graph to connect")
        if problem:
            return {"error": problem}
        ok, reason = ParamClient(node, contract.PLANT_NODE, 5.0, executor).set("enabled", True)
        if not ok:
            return {"error": f"the plant refused to enable its drives: {reason}"}
        problem = spin_until(lambda: state["last"] is not None,
                             time.monotonic() + 30.0 + 4.0 * n_samples * robot["sample_period_s"],
                             f"sample {n_samples}")
        if problem:
            return {"error": f"{problem} ({state['count']} of {n_samples} samples)"}
        err_deg = np.degrees(target - state["last"])
        return {
            "law": values["law"],
            "target_deg": [float(v) for v in values["target_deg"]],
            "final_error_deg": [round(float(v), 6) for v in err_deg],
            "peak_torque_nm": [round(float(v), 6) for v in state["peak"]],
            "samples": n_samples,
            "samples_seen": state["count"],
            "mode": mode,
            "robot": robot["name"],
            "joints": robot["joint_names"],
        }
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown()


def print_summary(s: dict, robot: dict) -> None:
    print(f"law {s['law']}  target {s['target_deg']} deg  {s['samples']} samples "
          f"({s['samples'] * robot['sample_period_s']:.3f} s)")
    print(f"{'joint':<10}{'final error [deg]':>20}{'peak torque [N m]':>20}{'limit [N m]':>14}")
    for name, e, t, lim in zip(robot["joint_names"], s["final_error_deg"], s["peak_torque_nm"], robot["torque_limit_nm"]):
        print(f"{name:<10}{e:>20.4f}{t:>20.3f}{lim:>14.1f}")
