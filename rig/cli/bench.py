"""``rig bench``: how fast the rig runs on this machine (rig/studies/bench.py measures; this prints)."""

from __future__ import annotations

import json
from pathlib import Path

from rig.cli.run import add_rt_options, rt_priority_of
from rig.studies import bench

DEFAULT_CONFIG = bench.DEFAULT_CONFIG


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure loop timing, lockstep and batch speed, against a solve_ivp peer",
        description=bench.__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="short version: 15 s per realtime section (with and without real-time scheduling, each trigger)",
    )
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.add_argument("--config", default=DEFAULT_CONFIG, help=f"experiment file (default {DEFAULT_CONFIG})")
    p.add_argument("--only", nargs="+", choices=bench.SECTIONS, help="run only these sections")
    p.add_argument("--realtime-s", type=float, default=None, help="length of the realtime section [s]")
    p.add_argument("--sweep-runs", type=int, default=None, help="runs actually timed in the sweep section")
    p.add_argument("--out", type=Path, help="also write the JSON object (with the raw period errors) here")
    p.add_argument("--plots", type=Path, help="write the period-error distribution plot into this folder")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one, as rig run picks)")
    add_rt_options(p)
    p.set_defaults(func=cmd_bench)


def _strip(obj):
    """The report without its raw data (keys starting with ``_``)."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not k.startswith("_")}
    return obj


def cmd_bench(args) -> int:
    def say(msg):
        if not args.json:
            print(msg, flush=True)

    result = bench.run_bench(
        args.only or bench.SECTIONS,
        args.quick,
        args.config,
        args.realtime_s,
        args.sweep_runs,
        args.domain_id,
        args.plots,
        say,
        rt_priority_of(args),
    )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(_strip(result), indent=1, default=float))
    if args.json:
        print(json.dumps(_strip(result), default=float))
    else:
        print(format_report(_strip(result)))
    return 0


def _f(v, fmt="{:.3g}"):
    return "—" if v is None else fmt.format(v)


def format_report(r: dict) -> str:
    """The report as text: one line per section, one more per node."""
    m = r["machine"]
    lines = [
        (
            f"{r['command']} on {m['cores']} cores ({m['cpu_model']}), Python {m['python']}, "
            f"rclpy {m['rclpy_version']}, load {m['load_average']} → {m.get('load_average_end')}"
        )
    ]
    if "realtime" in r:
        rt = r["realtime"]
        lines.append(
            f"realtime ({rt['duration_s']:.0f} s): worst p99 period error (in the nodes) "
            f"≤ {_f(rt['period_error_p99_us'])} µs, "
            f"late periods {rt['late_periods']}, fresh {_f(rt['fresh_fraction'], '{:.2%}')}, "
            f"stale {_f(rt['stale_fraction'], '{:.2%}')}, latency p50/p99 "
            f"{_f(rt['latency_p50_us'])}/{_f(rt['latency_p99_us'])} µs"
        )
        for name, s in rt["per_node"].items():
            ns = rt.get("node_side", {}).get(name, {})
            lines.append(
                f"  {name:16s} in the node ({ns.get('beat')}): period error p50/p99 ≤ "
                f"{_f(ns.get('period_error_p50_us_at_most'))}/{_f(ns.get('period_error_p99_us_at_most'))} µs, "
                f"max {_f(ns.get('period_error_max_us'))} µs, within 250 µs "
                f"{_f(ns.get('fraction_within_250_us'), '{:.2%}')}, >2T {ns.get('late_periods')}; "
                f"CPU {_f(rt['cpu_percent'].get(name), '{:.1f}')} %, RSS {_f(rt['rss_mb'].get(name), '{:.0f}')} MB"
            )
            lines.append(
                f"  {'':16s} on arrival at the monitor: p50/p99/max {_f(s.get('period_error_p50_us'))}/"
                f"{_f(s.get('period_error_p99_us'))}/{_f(s.get('period_error_max_us'))} µs, "
                f">2T {s.get('late_periods')}"
            )
        lines.append(
            f"  recorder CPU {_f(rt['cpu_percent'].get('recorder'), '{:.1f}')} %, "
            f"bench monitor CPU {_f(rt['cpu_percent'].get('bench_monitor'), '{:.1f}')} %"
        )
    lines += comparison_lines(r)
    if "lockstep" in r:
        ls = r["lockstep"]
        lines.append(
            f"lockstep: {_f(ls['rtf_processes'])}x real time in 3 processes, {_f(ls['rtf_composed'])}x composed"
        )
    if "batch" in r:
        b = r["batch"]
        lines.append(
            f"batch: one 5 s run {_f(b['rtf_single'])}x real time; sweep of {b['runs_timed']} runs on "
            f"{b['workers']} workers {b['wall_s_timed']:.1f} s → 1,000 runs ≈ {b['sweep_1000_wall_s']:.0f} s"
            + (" (extrapolated)" if b["extrapolated"] else "")
        )
        lines.append(
            f"  vs solve_ivp ({b['peer_duration_s']} s run): {_f(b['speedup_vs_solve_ivp'])}x faster; "
            f"max |q − q_ref| engine {_f(b['max_error_vs_reference_rad'])} rad, "
            f"solve_ivp {_f(b['solve_ivp_max_error_vs_reference_rad'])} rad"
        )
    lines.append(f"bench wall time {r['wall_s']:.0f} s")
    return "\n".join(lines)


def _scheduling_text(sched: dict | None) -> str:
    if not sched:
        return "—"
    parts = []
    for name, s in sched.items():
        if s is None:
            parts.append(f"{name} gone")
        else:
            lck = s["memory_locked_kb"]
            mb = "?" if lck is None else f"{lck / 1024:.0f}"
            parts.append(
                f"{name} {s['policy']} {s['priority']} ({s['threads_at_policy']}/{s['threads']} threads, "
                f"locked {mb} MB, CPUs {','.join(map(str, s['cpus']))})"
            )
    return "; ".join(parts)


def comparison_lines(r: dict) -> list:
    """The scheduling in force, the other realtime runs, the targets table and the trigger comparison."""
    lines = []
    for key, label in (
        ("realtime", "realtime"),
        ("realtime_no_rt", "no real-time scheduling"),
        ("realtime_trigger_timer", "trigger timer"),
    ):
        rt = r.get(key)
        if rt is None:
            continue
        if key != "realtime":
            lines.append(
                f"{label} ({rt['duration_s']:.0f} s): worst p99 period error ≤ {_f(rt['period_error_p99_us'])} µs, "
                f"late periods {rt['late_periods']}, fresh {_f(rt['fresh_fraction'], '{:.2%}')}, latency p50/p99 "
                f"{_f(rt['latency_p50_us'])}/{_f(rt['latency_p99_us'])} µs, CPU "
                + ", ".join(f"{n} {_f(v, '{:.1f}')} %" for n, v in rt["cpu_percent"].items())
            )
        lines.append(f"  scheduling in force ({label}): {_scheduling_text(rt.get('scheduling'))}")
    for row in r.get("realtime_targets", []):
        cells = [
            f"{name} {_f(row[name], '{:.4g}')} ({'met' if row[f'{name}_met'] else 'missed'})"
            for name in ("rt", "no_rt")
            if name in row
        ]
        lines.append(
            f"  target {row['text']} {'≤' if row['way'] == 'max' else '≥'} {row['target']:g}: " + ", ".join(cells)
        )
    for name, t in r.get("trigger_comparison", {}).items():
        lines.append(
            f"  trigger {name}: fresh {_f(t['fresh_fraction'], '{:.2%}')}, latency p50/p99 "
            f"{_f(t['latency_p50_us'])}/{_f(t['latency_p99_us'])} µs, late periods {t['late_periods']}"
            + (f", counts {t['trigger_counts']}" if t.get("trigger_counts") else "")
        )
    return lines
