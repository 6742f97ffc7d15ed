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
writes the same kind of bag. The run itself is rig/engines/launcher.py's; this module
only reads the options and prints.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rig.analysis import format_report
from rig.engines.launcher import (
    DEFAULT_CONFIG,
    MODES,
    RunSettings,
    execute,
    resolve_run,
)
from rig.engines.live import DEFAULT_PORT


def register(sub) -> None:
    p = sub.add_parser(
        "run", help="run the rig under a controller (nodes as separate processes)", description=__doc__.split("\n\n")[0]
    )
    p.add_argument(
        "--config",
        default=DEFAULT_CONFIG,
        help=f"experiment parameter file (path, or a name in config/; default {DEFAULT_CONFIG})",
    )
    p.add_argument("--law", help="control law (overrides the config's): a built-in, module:Class, file.py:Class")
    p.add_argument(
        "--load-law",
        action="append",
        default=[],
        metavar="LAW",
        help="load this user law at start-up too, for a runtime `rig param set controller_node law LAW` (repeatable)",
    )
    p.add_argument("--target", nargs="+", type=float, metavar="DEG", help="target q_d [deg], one per joint")
    p.add_argument("--duration", type=float, default=5.0, help="seconds of simulated time (default 5)")
    p.add_argument(
        "--mode",
        choices=MODES,
        default="realtime",
        help="realtime: 400 Hz wall timers (default); lockstep: simulated time, the plant steps "
        "when the command for the last sample arrives, as fast as the graph goes; "
        "batch: the same cores in this process, no DDS",
    )
    p.add_argument(
        "--rate-factor",
        type=float,
        default=0.0,
        help="lockstep pacing: at most this many simulated s per wall s (default 0: unpaced)",
    )
    p.add_argument(
        "--composed", action="store_true", help="all nodes in one process under one executor (over real topics)"
    )
    p.add_argument(
        "--calibration",
        default="auto",
        metavar="auto|none|PATH",
        help="plant calibration: auto (the calibrated rig, config/calibration/<robot>.yaml, as the robot "
        "file and the experiment files have it; default), none (the uncalibrated MODEL plant), or a file",
    )
    p.add_argument("--bag", help="record into this folder (default: bags/<UTC stamp>_<law>/)")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of every process (default: a free one in 100-199 that no other rig "
        "holds, printed at the start and in the summary; pass $ROS_DOMAIN_ID to use the shell's)",
    )
    p.add_argument("--log-dir", type=Path, default=None, help="where the nodes' logs go (default: a temp folder)")
    p.add_argument(
        "--switch",
        action="append",
        default=[],
        metavar="T:NAME=VALUE",
        help="at the sample whose time is T [s] set a parameter: NAME is the controller's (3.0:law=pd) or "
        "NODE.NAME (6.0:robot_sim_node.command_topic=/b/torque_command); repeatable, times increasing; "
        "added to the experiment file's controller_node.switches (docs/switches.md)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="the plant obeys only the command topic's owner node, the writer pinned first, from the start "
        "(strict_command_source; a second writer then stops the drives: docs/reliability.md)",
    )
    add_rt_options(p)
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument(
        "--live",
        nargs="?",
        type=int,
        const=DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help=f"serve the run to Foxglove while it runs: ws://127.0.0.1:PORT (default {DEFAULT_PORT}; not in batch)",
    )
    p.set_defaults(func=cmd_run)


def add_rt_options(p) -> None:
    """``--rt-priority N`` / ``--no-rt`` (rig run, rig bench): the nodes' real-time scheduling."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        default=None,
        help="realtime: SCHED_FIFO priority 1-99 of every node process and mlockall (the recorder 10 lower); "
        "default the nodes' rt_priority (50); a refusal is one WARN line in the node's log",
    )
    g.add_argument("--no-rt", action="store_true", help="no real-time request (same as --rt-priority 0)")


def rt_priority_of(args) -> int | None:
    """The priority ``--rt-priority`` / ``--no-rt`` ask for (None: the nodes' default)."""
    return 0 if args.no_rt else args.rt_priority


def settings_of(args) -> RunSettings:
    """The typed settings of parsed ``rig run`` options."""
    return RunSettings(
        config=args.config,
        law=args.law,
        target_deg=tuple(args.target) if args.target else None,
        duration_s=args.duration,
        mode=args.mode,
        rate_factor=args.rate_factor,
        composed=args.composed,
        calibration=args.calibration,
        bag=Path(args.bag) if args.bag else None,
        record=not args.no_record,
        domain_id=args.domain_id,
        laws=tuple(args.load_law),
        log_dir=args.log_dir,
        switches=tuple(args.switch),
        live_port=args.live,
        strict=args.strict,
        rt_priority=rt_priority_of(args),
    )


def cmd_run(args) -> int:
    run = resolve_run(settings_of(args))
    if run.domain_id_picked:
        print(
            f"rig run: ROS domain id {run.domain_id} (rig param --domain-id {run.domain_id} … reaches this run)",
            file=sys.stderr,
            flush=True,
        )
    if run.settings.live_port is not None:
        print(f"rig run: live on ws://127.0.0.1:{run.settings.live_port} (Foxglove)", file=sys.stderr, flush=True)
    summary = execute(run)
    if summary.get("error"):
        print(f"rig run: {summary['error']}", file=sys.stderr)
        if summary.get("bag_recover"):
            print(
                f"rig run: the bag of the run so far is kept in {summary['bag_kept']}, unfinished: "
                f"`{summary['bag_recover']}` rebuilds it",
                file=sys.stderr,
            )
        elif summary.get("bag_kept"):
            print(f"rig run: the bag of the run so far is kept in {summary['bag_kept']}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary, default=float))
        return 0
    print_summary(summary, run.experiment.robot)
    print_switches(summary.get("switches", []))
    if "analysis" in summary:
        print()
        print(format_report(summary["analysis"]))
    return 0


def print_summary(s: dict, robot: dict) -> None:
    """The run's summary as a table: final error [deg], peak and limit torque [N·m] per joint."""
    print(
        f"law {s['law']}  target {s['target_deg']} deg  {s['samples']} steps, samples 0…{s['samples']} "
        f"({s['samples'] * robot['sample_period_s']:.3f} s)"
        + (f"  domain id {s['domain_id']}" if s.get("domain_id") is not None else "")
    )
    print(f"{'joint':<10}{'final error [deg]':>20}{'peak torque [N m]':>20}{'limit [N m]':>14}")
    for name, e, t, lim in zip(
        robot["joint_names"], s["final_error_deg"], s["peak_torque_nm"], robot["torque_limit_nm"]
    ):
        print(f"{name:<10}{e:>20.4f}{t:>20.3f}{lim:>14.1f}")
    print_extra_writers(s)


def print_switches(rows: list) -> None:
    """Each switch of the schedule: requested time and sample, and the sample it landed on."""
    for r in rows:
        landed = "not shown in the bag" if r["landed_sample"] is None else f"landed at sample {r['landed_sample']}"
        print(f"switch {r['entry']}: requested t = {r['requested_t_s']:g} s (sample {r['requested_sample']}), {landed}")


def print_extra_writers(s: dict) -> None:
    """A line naming every node besides the controller that wrote on the command topic, and what it applied."""
    if not s.get("extra_writers"):
        return
    a = (s.get("analysis") or {}).get("anomalies") or {}
    applied = (
        f": {a['foreign_commands']} commands not the controller's, applied in {a['samples_applying_foreign']} samples"
        if "foreign_commands" in a
        else ""
    )
    print(f"extra writers on the command topic: {' '.join(s['extra_writers'])}{applied}")
