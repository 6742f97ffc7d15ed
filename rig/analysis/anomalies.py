"""What went wrong in a run, from its bag alone: watchdog trips, dropped commands, extra writers.

Two sources, each used when the bag holds it:

- the plant's reports on ``/diagnostics`` (recorded in realtime bags; robot_sim_node's
  status ``robot_sim_node: command input``): its watchdog trips, the commands it dropped
  (per reason: malformed, ``source`` in strict mode) and every node it saw writing on its
  command topic. The last report counts the whole run (the plant sends one as the run ends).
- the commands themselves: a message on the command topic ``<controller>/torque_command``
  is the controller's when it equals the saturation (:func:`rig.base.saturation.saturate`,
  the robot file's limits) of one of the controller's own ``<controller>/torque_raw``
  messages; any other is a **foreign command**, and a truth sample whose applied torque
  equals a foreign command (and no command of the controller's) is a sample the foreign
  writer drove. (Exact with the drive torque noise off; with it on no applied torque
  equals a command and that count is 0.)
"""

from __future__ import annotations

import numpy as np

from rig.base import contract
from rig.base.saturation import saturate

#: The name of the plant's status on /diagnostics (robot_sim_node/node.py).
PLANT_STATUS = f"{contract.PLANT_NODE}: command input"


def plant_reports(bag) -> list[dict]:
    """The plant's diagnostic values (str → str) in log order, one dict per report; [] without /diagnostics."""
    if contract.DIAGNOSTICS not in bag.topics:
        return []
    out = []
    for m in bag.messages([contract.DIAGNOSTICS], decode=True):
        for status in m.data.status:
            if status.name == PLANT_STATUS:
                out.append({kv.key: kv.value for kv in status.values})
    return out


def _int(values: dict, key: str):
    try:
        return int(values[key])
    except (KeyError, ValueError):
        return None


def from_diagnostics(reports: list[dict], controller: str) -> dict:
    """Watchdog trips, dropped commands (total and per reason) and extra writers of the plant's last report."""
    if not reports:
        return {"diagnostics": False}
    last = reports[-1]
    writers = set()
    for r in reports:
        writers.update(r.get("command_writers_seen", r.get("command_publisher_nodes", "")).split())
    return {
        "diagnostics": True,
        "watchdog_trips": _int(last, "watchdog_trips"),
        "commands_dropped": _int(last, "rejected"),
        "dropped_by_reason": {
            k.removeprefix("rejected_"): int(v) for k, v in last.items() if k.startswith("rejected_")
        },
        "command_writers": sorted(writers),
        "extra_writers": sorted(w for w in writers if w != controller),
    }


def foreign_commands(bag, controller: str, torque_limit_nm) -> dict | None:
    """Commands on ``<controller>/torque_command`` the controller did not send, and the truth
    samples that applied one (module docstring); None without the controller's raw torques."""
    cmd_topic = f"{controller}/torque_command"
    raw_topic = f"{controller}/{contract.CONTROLLER_TORQUE_RAW.removeprefix('~/')}"
    if cmd_topic not in bag.topics or not bag.topics.get(raw_topic) or not bag.topics[raw_topic].count:
        return None
    limit = np.asarray(torque_limit_nm, dtype=float)
    out = np.empty_like(limit)
    own = set()
    for m in bag.messages([raw_topic], decode=True):
        saturate(np.asarray(m.data.data, dtype=float), limit, out)
        own.add(tuple(out.tolist()))
    foreign = [tuple(m.data.data) for m in bag.messages([cmd_topic], decode=True)]
    foreign = [c for c in foreign if c not in own]
    kinds = set(foreign)
    applied = sum(
        1
        for m in bag.messages([contract.TRUE_JOINT_STATES], decode=True)
        if (e := tuple(m.data.effort)) in kinds and e not in own
    )
    return {"foreign_commands": len(foreign), "samples_applying_foreign": applied}


def anomalies(bag, controller: str, torque_limit_nm) -> dict:
    """:func:`from_diagnostics` of :func:`plant_reports` and :func:`foreign_commands`, in one dict."""
    out = from_diagnostics(plant_reports(bag), controller)
    foreign = foreign_commands(bag, controller, torque_limit_nm)
    if foreign is not None:
        out.update(foreign)
    return out


def anomaly_lines(a: dict) -> list[str]:
    """The lines of ``rig analyze`` for an :func:`anomalies` result (none when nothing went wrong)."""
    lines = []
    if a.get("watchdog_trips"):
        lines.append(f"watchdog trips:    {a['watchdog_trips']} (zero torque after the command timeout)")
    if a.get("commands_dropped"):
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(a["dropped_by_reason"].items()))
        lines.append(f"dropped commands:  {a['commands_dropped']} ({reasons})")
    if a.get("extra_writers") or a.get("foreign_commands"):
        who = " ".join(a.get("extra_writers") or []) or "(not in the record)"
        lines.append(
            f"extra writers:     {who}: {a.get('foreign_commands', '?')} commands not the controller's, "
            f"applied in {a.get('samples_applying_foreign', '?')} samples"
        )
    return lines
