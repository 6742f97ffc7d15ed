"""A run's switch schedule: read (``--switch`` and the experiment file), checked, before anything starts.

The entries are :class:`rig.base.switches.Switch` (``T:NAME=VALUE``). :func:`schedule`
merges the experiment file's ``controller_node.switches`` with the command line's and
checks every entry against what the node would do with it, so that a bad schedule is a
one-line :class:`rig.base.errors.ConfigError` (exit 2) and never a refused set mid-run:

- the node and parameter exist (its table, ``<node>/parameters.py``), settable at runtime
  and not one ``rig run`` sets itself (``enabled``);
- the value has the parameter's ROS type and range (:meth:`rig.base.params.Param.reason`),
  and the controller's settings in force after it pass :func:`controller_node.settings.check`
  (a target outside the joint travel, say), entry after entry;
- the times are strictly increasing, each inside the run (0 < T < duration) — a
  duplicate or unsorted time is refused;
- the batch engine has no plant topics: it takes the controller's entries only.
"""

from __future__ import annotations

from rig.base import switches as sw
from rig.base.errors import ConfigError
from rig.engines.experiment import CONTROLLER, PLANT, TABLES, _node_parameters, check

#: Runtime parameters a schedule may not set (``rig run`` sets them for the run).
RUN_OWNED = {(PLANT, "enabled")}


def _refuse(entry, problem: str):
    raise ConfigError("--switch", entry.text if isinstance(entry, sw.Switch) else str(entry), problem)


def parse_all(texts) -> list:
    """The entries of ``texts`` (each ``T:NAME=VALUE``); ConfigError naming a malformed one."""
    out = []
    for text in texts:
        try:
            out.append(sw.parse(text))
        except ValueError as exc:
            raise ConfigError("--switch", text.strip(), str(exc).split(": ", 1)[-1]) from None
    return out


def file_entries(exp) -> list:
    """The experiment file's ``controller_node.switches`` entries (none when it has no such key)."""
    text = _node_parameters(exp.parameters, CONTROLLER).get("switches", "") if exp.parameters else ""
    try:
        return sw.parse_schedule(text)
    except ValueError as exc:
        raise ConfigError(exp.path, f"{CONTROLLER}.switches", str(exc)) from None


def _check_times(entries, duration_s: float) -> None:
    last = None
    for e in entries:
        if not 0.0 < e.t_s < duration_s:
            _refuse(e, f"time {e.t_s:g} s is outside the run (0, {duration_s:g}) s")
        if last is not None and e.t_s <= last.t_s:
            what = "the same time as" if e.t_s == last.t_s else "earlier than"
            _refuse(e, f"time {e.t_s:g} s is {what} the entry before it ({last.text}): times must increase")
        last = e


def _check_value(entry, robot: dict, controller: dict) -> None:
    table = TABLES.get(entry.node)
    row = table.get(entry.name) if table is not None else None
    if row is None or row.scope == "rclpy":
        _refuse(entry, f"{entry.node} has no parameter {entry.name!r} (docs/parameters.md lists them)")
    if not row.runtime or (entry.node, entry.name) in RUN_OWNED:
        _refuse(entry, f"{entry.node}.{entry.name} cannot be switched during a run")
    value = sw.typed(entry.value, row.type)
    reason = row.reason(value, robot)
    if reason is None and entry.node == CONTROLLER:
        controller[entry.name] = value
        reason = (check(controller, robot) or "").partition(": ")[2] or None
    if reason is None and entry.name == "command_topic":
        reason = _topic_reason(value)
    if reason:
        _refuse(entry, reason)


def _topic_reason(topic: str):
    """The plant's own rule for a command topic (robot_sim_node.node._check_values): rclpy's validator."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(topic if topic.startswith("/") else "/" + topic)
    except (InvalidTopicNameException, AttributeError) as exc:
        return str(exc).splitlines()[0]
    return None


def schedule(exp, texts, duration_s: float, mode: str) -> list:
    """The run's checked schedule: the file's entries and ``texts`` (``--switch``), by time.

    Each list must be in time order by itself; together they must not share a time.
    Raises ConfigError (``--switch: <entry>: <problem>``) for the first bad entry.
    """
    given = parse_all(texts)
    _check_times(given, duration_s)
    entries = sorted(file_entries(exp) + given, key=lambda e: e.t_s)
    _check_times(entries, duration_s)
    controller = dict(exp.controller)
    for e in entries:
        _check_value(e, exp.robot, controller)
        if mode == "batch" and e.node != CONTROLLER:
            _refuse(e, "the batch engine runs the controller's switches only (no plant topics): use the graph")
    return entries


def landed(entries, analysis: dict, period_s: float) -> list:
    """Each entry with its requested time and sample, and where the bag shows it landed.

    ``analysis`` is :func:`rig.analysis.analyze`'s; its switches carry ``sample`` (the truth
    sample the new settings act from). A controller entry is matched to the first switch of
    the analysis at or after its requested sample; a plant entry has no status to show it.
    """
    shown = [s for s in (analysis or {}).get("switches", []) if s.get("sample") is not None]
    out = []
    for e in entries:
        want = e.sample(period_s)
        row = {"entry": e.text, "requested_t_s": e.t_s, "requested_sample": want, "landed_sample": None}
        if e.node == CONTROLLER:
            hit = next((s for s in shown if s["sample"] >= want), None)
            if hit is not None:
                shown.remove(hit)
                row["landed_sample"] = hit["sample"]
                row["landed_t_s"] = hit["sample"] * period_s
        out.append(row)
    return out
