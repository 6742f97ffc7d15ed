"""``rig run``: start the graph, each node in its own process, run an experiment, report.

1. Read and check the experiment's parameter file (a bad one stops here, exit 2).
2. Start robot_sim_node, encoder_node and controller_node — the same executables
   ``ros2 run dd_rig <node>`` starts — with ``--ros-args --params-file``.
3. Wait, with a timeout, until the graph is connected (the monitor, a node inside
   ``rig``, sees every publisher and subscription and a first command), then enable
   the plant's drives (it starts with its brake on: ``enabled:=false``).
4. Follow the run to its last sample (the plant stops stepping after ``duration / T``),
   stop every process (SIGINT, then escalate), print the summary: final error per joint
   [deg], peak torque [N·m], samples.
5. Unless ``--no-record``, a recorder process (started first, waited for before the
   drives are enabled) writes the run into ``bags/<UTC stamp>_<law>/``, and the
   analysis of that bag ends the report.

``--mode batch`` runs the same cores in this process instead (rig/engines/batch.py) and
writes the same kind of bag.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from rig.base import contract
from rig.base.processes import apply_ros_env, executable, pick_domain_id, ros_env, start, stop
from rig.base.errors import ConfigError

DEFAULT_CONFIG = "buap_45_45_90.yaml"
NODES = (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE)
MODES = ("realtime", "lockstep", "batch")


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
                        "when the command for the last sample arrives, as fast as the graph goes; "
                        "batch: the same cores in this process, no DDS")
    p.add_argument("--rate-factor", type=float, default=0.0,
                   help="lockstep pacing: at most this many simulated s per wall s (default 0: unpaced)")
    p.add_argument("--composed", action="store_true",
                   help="all nodes in one process under one executor (over real topics)")
    p.add_argument("--calibration", default="none", metavar="none|auto|PATH",
                   help="plant calibration: none (the robot file's plant, default), auto "
                        "(config/calibration/<robot>.yaml, as rig reproduce uses), or a file")
    p.add_argument("--bag", help="record into this folder (default: bags/<UTC stamp>_<law>/)")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of every process (default: a free one in 100-199 that no other rig "
                        "holds, printed at the start and in the summary; pass $ROS_DOMAIN_ID to use the shell's)")
    p.add_argument("--log-dir", type=Path, default=None, help="where the nodes' logs go (default: a temp folder)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    from rig.engines.experiment import prepare, resolve

    if not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError("--duration", "-", "must be a positive number of seconds")
    cfg_path = resolve(args.config)
    exp = prepare(cfg_path, args.law or None, args.target or None)
    robot, values = exp.robot, exp.controller
    overrides, calibration = plant_calibration(robot, args.calibration)
    bag_dir = None
    if not args.no_record:
        from rig.bags import default_output

        bag_dir = Path(args.bag) if args.bag else default_output(values["law"])
        if bag_dir.exists() and any(bag_dir.iterdir()):
            raise ConfigError("--bag", "-", f"{bag_dir} exists and is not empty")

    if args.mode == "batch":
        from rig.engines.batch import run_experiment

        result = run_experiment(exp, duration_s=args.duration, plant_overrides=overrides)
        s = result.summary()
        summary = {"law": s["law"], "target_deg": s["target_deg"], "final_error_deg": s["final_error_deg"],
                   "peak_torque_nm": s["peak_tau_nm"], "samples": result.n_samples, "mode": "batch",
                   "robot": robot["name"], "joints": robot["joint_names"]}
        if bag_dir is not None:
            result.to_bag(bag_dir)
    else:
        extra = None
        if overrides:
            import tempfile

            from rig.engines.lockstep import plant_override_parameters

            ref, plant = plant_override_parameters(robot, overrides, overrides.get("gravity_nm"),
                                                   Path(tempfile.mkdtemp(prefix="rig_calibration_")))
            extra = {contract.PLANT_NODE: plant, contract.ESTIMATOR_NODE: {"robot": ref},
                     contract.CONTROLLER_NODE: {"robot": ref}}
        summary = run_graph(args, cfg_path, robot, values, bag_dir, extra)
        if summary.get("error"):
            print(f"rig run: {summary['error']}", file=sys.stderr)
            if bag_dir is not None and (bag_dir / "metadata.yaml").exists():
                print(f"rig run: the bag of the run so far is kept in {bag_dir}", file=sys.stderr)
            return 1
        summary["domain_id"] = args.domain_id
    summary["calibration"] = calibration
    if bag_dir is not None:
        from rig.analysis import analyze

        summary["bag"] = str(bag_dir)
        summary["analysis"] = analyze(bag_dir)
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        print_summary(summary, robot)
        if bag_dir is not None:
            from rig.analysis import format_report

            print()
            print(format_report(summary["analysis"]))
    return 0


def plant_calibration(robot: dict, choice: str):
    """(plant overrides or None, calibration file or None) for ``--calibration``."""
    from rig.engines.calibration import calibration_for

    overrides, path = calibration_for(robot["name"], choice)
    if overrides is None and choice not in ("none", "auto"):
        raise ConfigError(choice, "robot", f"not a calibration of {robot['name']}")
    return overrides, path


def run_graph(args, cfg_path, robot, values, bag_dir, extra=None) -> dict:
    """Start the recorder (if any) and the nodes, follow the run, stop everything.

    ``extra``: more parameters per node name, merged into the run's override file.
    """
    import tempfile

    from rig.base.processes import Child

    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="rig_run_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    if args.domain_id is None:
        args.domain_id = pick_domain_id()
        print(f"rig run: ROS domain id {args.domain_id} (rig param --domain-id {args.domain_id} … reaches this run)",
              file=sys.stderr, flush=True)
    env = ros_env(args.domain_id)
    n_samples = int(round(args.duration / robot["sample_period_s"]))
    lockstep = args.mode == "lockstep"
    observers = 1 + (bag_dir is not None)  # the monitor, and the recorder
    # Node-specific entries of a parameter file beat `-p` overrides, so the run's own
    # settings go into a second file, which wins over the first.
    overrides = log_dir / "overrides.yaml"
    sections = run_overrides(values, args.mode, n_samples, args.rate_factor, observers)
    for node, params in (extra or {}).items():
        sections.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(params)
    overrides.write_text(json.dumps(sections))
    children, recorder = [], None
    try:
        if bag_dir is not None:
            from rig.bags import start_recorder_process

            log = open(log_dir / "recorder.log", "wb")
            proc = start_recorder_process(bag_dir, env=env, use_sim_time=lockstep, stdout=log, stderr=log)
            log.close()
            recorder = Child("recorder", proc, log_dir / "recorder.log")
        ros_args = ["--ros-args", "--params-file", str(cfg_path), "--params-file", str(overrides)]
        if args.composed:
            children.append(start("composed", [sys.executable, "-m", "rig.engines.composed", *ros_args], env, log_dir))
        else:
            for node in NODES:
                children.append(start(node, [executable(node), *ros_args], env, log_dir))
        watched = children + ([recorder] if recorder else [])

        def before_enable(spin):
            if recorder is not None:
                from rig.bags import wait_recorder_ready

                wait_recorder_ready(recorder.popen, received=not lockstep, spin=spin)

        def after_run():
            if recorder is not None and lockstep:
                # While the writers and the monitor's readers still live: the graph still
                # finishes sample N (its outputs wait for every observer), and DDS repairs
                # what the recorder's queues dropped only while the writers exist.
                drain_recorder(recorder.popen, n_samples + 1)

        return monitor(watched, robot, values, n_samples, args.mode, args.domain_id, before_enable, after_run)
    except RuntimeError as exc:
        return {"error": str(exc)}
    finally:
        stop(children)
        if recorder is not None:
            from rig.bags import stop_recorder_process

            if not lockstep:
                drain_recorder(recorder.popen)
            stop_recorder_process(recorder.popen)


def drain_recorder(proc, expected=None, timeout_s: float = 30.0) -> None:
    """Let the recorder write what DDS already delivered before it is stopped.

    In lockstep a run outpaces the recorder, which still holds samples in its queues
    (or waits for DDS to resend what its shared-memory queue dropped) when the last one
    is simulated: wait until it has received ``expected`` messages on every sample topic. In realtime (``expected`` None) wait until its counts stop
    moving for 0.3 s. Either way at most ``timeout_s``.
    """
    from rig.bags import recorder_status

    topics = (contract.TRUE_JOINT_STATES, contract.ENCODER_COUNTS, contract.JOINT_STATES,
              contract.DEFAULT_COMMAND_TOPIC, contract.controller_topic(contract.CONTROLLER_TORQUE_RAW))
    if expected is not None:
        topics += (contract.CLOCK,)
    deadline = time.monotonic() + timeout_s
    last, still_since = None, time.monotonic()
    received = {}
    while time.monotonic() < deadline and proc.poll() is None:
        received = recorder_status(proc, topics)["received"]
        if expected is not None and all(received[t] >= expected for t in topics):
            return
        if received != last:
            last, still_since = received, time.monotonic()
        elif expected is None and time.monotonic() - still_since > 0.3:
            return
        time.sleep(0.02)
    if expected is not None:
        short = {t: n for t, n in received.items() if n < expected}
        print(f"rig run: warning: the recorder has fewer than {expected} messages on {short}", file=sys.stderr)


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


def monitor(children, robot: dict, values: dict, n_samples: int, mode: str, domain_id,
            before_enable=None, after_run=None) -> dict:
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
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    from rig.runtime.param import ParamClient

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
        node.create_subscription(Float64MultiArray, contract.controller_topic(contract.CONTROLLER_TORQUE_RAW),
                                 lambda m: None, deep, raw=True)
        node.create_subscription(Clock, contract.CLOCK, lambda m: None, deep, raw=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)

        def dead():
            for c in children:
                if not c.alive():
                    code = c.popen.returncode
                    how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
                    return f"{c.name} {how} during the run: {c.tail(3) or '(no output)'}"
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
        if before_enable is not None:
            before_enable(lambda timeout_s: executor.spin_once(timeout_sec=timeout_s))
        ok, reason = ParamClient(node, contract.PLANT_NODE, 5.0, executor).set("enabled", True)
        if not ok:
            return {"error": f"the plant refused to enable its drives: {reason}"}
        problem = spin_until(lambda: state["last"] is not None,
                             time.monotonic() + 30.0 + 4.0 * n_samples * robot["sample_period_s"],
                             f"sample {n_samples}")
        if problem:
            return {"error": f"{problem} ({state['count']} of {n_samples} samples)"}
        if after_run is not None:
            after_run()
        err_deg = np.degrees(target - state["last"])
        return {
            "law": values["law"],
            "target_deg": [float(v) for v in values["target_deg"]],
            "final_error_deg": [float(v) for v in err_deg],
            "peak_torque_nm": [float(v) for v in state["peak"]],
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
          f"({s['samples'] * robot['sample_period_s']:.3f} s)"
          + (f"  domain id {s['domain_id']}" if s.get("domain_id") is not None else ""))
    print(f"{'joint':<10}{'final error [deg]':>20}{'peak torque [N m]':>20}{'limit [N m]':>14}")
    for name, e, t, lim in zip(robot["joint_names"], s["final_error_deg"], s["peak_torque_nm"], robot["torque_limit_nm"]):
        print(f"{name:<10}{e:>20.4f}{t:>20.3f}{lim:>14.1f}")
