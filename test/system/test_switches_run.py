"""Switches at exact times and seamless swaps, through `rig run` (issue 14 §1–3).

Lockstep: two runs with a schedule record the same payloads on every rig topic and the
controller's status, and the batch engine's bag holds the same bytes (lockstep ≡ batch);
the analysis shows each switch at its sample. Realtime: each switch lands at its sample or
after, and neither a scheduled switch nor a `rig param set` swap (through the run's relay)
trips the plant's watchdog: no stretch of all-zero applied torque starts near it. Other
load on the machine can stall a node too, so only a trip starting in the
:data:`NEAR_SAMPLES` after a switch is counted as the switch's.
"""

import json
import time

import numpy as np
import pytest

from rig.bags import open_bag
from rig.base import contract
from rig.base import switches as sw
from rig.runtime import param_relay

from helpers import BUAP, popen, rig, rig_command, ros_env, wait_for

pytestmark = pytest.mark.timeout(300)
T = BUAP["sample_period_s"]
SCHEDULE = ("0.5:law=pd", "1.0:law=he2")
#: A zero-torque stretch starting from 2 samples before a switch to this many after is the switch's
#: (one that starts earlier cannot be its doing: the switch had not happened).
NEAR_SAMPLES = 40


def near(k: int, at: int) -> bool:
    return -2 <= k - at <= NEAR_SAMPLES


def run_json(*args, env=None) -> dict:
    done = rig("run", "--json", *args, timeout_s=240, env=env)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def payloads(bag_dir) -> dict:
    out = {}
    for m in open_bag(bag_dir).messages():
        if not m.topic.startswith(("/parameter_events", "/rosout", "/diagnostics")):
            out.setdefault(m.topic, []).append(bytes(m.data))
    return out


def zero_torque_starts(bag_dir) -> list:
    """Plant samples k at which a stretch of all-zero applied torque starts, after the first torque."""
    rows = [
        (contract.stamp_to_ns(m.data.header.stamp), not np.any(np.asarray(m.data.effort) != 0.0))
        for m in open_bag(bag_dir).messages([contract.TRUE_JOINT_STATES], decode=True)
    ]
    first = next(i for i, (_, zero) in enumerate(rows) if not zero)
    period_ns = T * 1e9
    return [round(rows[i][0] / period_ns) for i in range(first + 1, len(rows)) if rows[i][1] and not rows[i - 1][1]]


def switch_samples(summary) -> list:
    return [s["sample"] for s in summary["analysis"]["switches"]]


def test_lockstep_switches_are_exact_repeatable_and_equal_to_batch(tmp_path, domain_id):
    args = ["--duration", "1.5", *[a for s in SCHEDULE for a in ("--switch", s)]]
    d = ["--domain-id", str(domain_id)]
    first = run_json("--mode", "lockstep", "--bag", str(tmp_path / "a"), *d, *args)
    second = run_json("--mode", "lockstep", "--bag", str(tmp_path / "b"), *d, *args)
    batch = run_json("--mode", "batch", "--bag", str(tmp_path / "c"), *args)
    want = [sw.parse(s).sample(T) for s in SCHEDULE]
    for summary in (first, second, batch):
        assert switch_samples(summary) == want
        assert [r["landed_sample"] for r in summary["switches"]] == want
    a, b, c = payloads(tmp_path / "a"), payloads(tmp_path / "b"), payloads(tmp_path / "c")
    assert a == b, "two lockstep runs differ"
    assert set(a) == set(c) and all(a[t] == c[t] for t in a), "lockstep and batch differ"


def test_realtime_switches_land_at_or_after_their_sample_without_a_trip(tmp_path):
    summary = run_json(
        "--bag", str(tmp_path / "bag"), "--duration", "1.5", "--switch", SCHEDULE[0], "--switch", SCHEDULE[1]
    )
    rows = summary["switches"]
    assert all(r["landed_sample"] is not None and r["landed_sample"] >= r["requested_sample"] for r in rows), rows
    landed = [r["landed_sample"] for r in rows]
    trips = [k for k in zero_torque_starts(tmp_path / "bag") if any(near(k, s) for s in landed)]
    assert trips == [], f"watchdog trips at samples {trips} near the switches at {landed}"


def test_a_rig_param_swap_during_a_realtime_run_does_not_trip_the_watchdog(tmp_path, domain_id):
    env = ros_env(domain_id)
    d = ["--domain-id", str(domain_id)]
    run = popen(rig_command("run", "--json", "--duration", "3", "--bag", str(tmp_path / "bag"), *d), env)
    try:
        # Through the run's relay only: a DDS call of a fresh process is the discovery burst this avoids.
        wait_for(param_relay.socket_path(domain_id).exists, 60.0, what="the run's relay")
        wait_for(
            lambda: rig("param", *d, "get", "robot_sim_node", "enabled", env=env).stdout.strip() == "true",
            60.0,
            what="the run's drives enabled",
        )
        time.sleep(0.3)  # a little settling: the swap is not at the very start
        done = rig("param", *d, "set", "controller_node", "law", "pd", env=env)
        assert done.returncode == 0, done.stderr
        out, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(timeout=10)
    assert run.returncode == 0, err
    summary = json.loads(out)
    (at,) = switch_samples(summary)
    trips = [k for k in zero_torque_starts(tmp_path / "bag") if near(k, at)]
    assert trips == [], f"watchdog trips at samples {trips} near the swap at sample {at}"


def applied_after(bag_dir, k: int) -> np.ndarray:
    """The applied torques [N·m] of truth samples k+1 … (each the torque over the period before it)."""
    rows = [
        (contract.stamp_to_ns(m.data.header.stamp), list(m.data.effort))
        for m in open_bag(bag_dir).messages([contract.TRUE_JOINT_STATES], decode=True)
    ]
    return np.array([e for s, e in rows if round(s / (T * 1e9)) > k])


def test_a_scheduled_command_topic_switch_hands_the_arm_to_a_second_controller(graph, tmp_path, domain_id):
    # A second controller (PD, in namespace /ctrl_b) answers every state from the start; at
    # 0.5 s the plant takes its commands instead: make before break, no sample without one.
    graph.start_node(contract.CONTROLLER_NODE, "-r", "__ns:=/ctrl_b", "-p", "law:=pd", name="ctrl_b")
    topic = "/ctrl_b/controller_node/torque_command"
    at = sw.sample_of(0.5, T)
    summary = run_json(
        "--bag", str(tmp_path / "bag"), "--duration", "1.5", "--domain-id", str(domain_id),
        "--switch", f"0.5:robot_sim_node.command_topic={topic}",
    )  # fmt: skip
    assert summary["switches"][0]["requested_sample"] == at
    trips = [k for k in zero_torque_starts(tmp_path / "bag") if near(k, at)]
    assert trips == [], f"watchdog trips at samples {trips} near the switch at sample {at}"
    # After the switch the arm is driven by PD's commands: the applied torques are the
    # second controller's, recorded on its own topic.
    ctrl_b = [tuple(m.data.data) for m in open_bag(tmp_path / "bag").messages([topic], decode=True)]
    applied = applied_after(tmp_path / "bag", at + NEAR_SAMPLES)
    assert len(applied) and all(tuple(a) in set(ctrl_b) for a in applied[:-1])
