"""rig/base/realtime.py: the real-time request, its refusals (simulated and real), what is read back."""

import errno
import json
import os
import resource
import shutil
import subprocess
import sys

import pytest

from rig.base import realtime
from rig.base.params import Table

from helpers import REPO, unprivileged

ROWS = Table("rows", realtime.ROWS)
NODE_PRIORITY = ROWS["rt_priority"].default


def test_the_rows_default_to_the_node_priority_and_no_affinity():
    assert NODE_PRIORITY == realtime.NODE_RT_PRIORITY > realtime.RECORDER_RT_PRIORITY > 0
    assert ROWS["cpu_affinity_mask"].default == 0
    assert ROWS["rt_priority"].value_reason(100) is not None and ROWS["rt_priority"].value_reason(0) is None


def test_request_of_parameter_values():
    assert realtime.cpus_of_mask(0b101) == (0, 2) and realtime.cpus_of_mask(0) == ()
    r = realtime.request_of({"rt_priority": 7, "cpu_affinity_mask": 2})
    assert r == realtime.Request(7, (1,)) and not r.empty
    assert realtime.request_of({"rt_priority": 7, "cpu_affinity_mask": 2}, realtime=False).empty  # lockstep
    assert realtime.recorder_priority(NODE_PRIORITY) == realtime.RECORDER_RT_PRIORITY
    assert realtime.recorder_priority(0) == 0 and realtime.recorder_priority(3) == 1


def test_nothing_asked_changes_nothing(monkeypatch):
    called = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda *a: called.append(a))
    monkeypatch.setattr(realtime, "_mlockall", lambda flags: called.append(flags) or 0)
    assert realtime.apply(realtime.Request()) == [] and called == []


def _refuse(*_args):
    raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))


def test_a_refused_fifo_request_is_one_reason_and_no_exception(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", _refuse)
    monkeypatch.setattr(realtime, "lock_memory", lambda: None)
    reasons = realtime.apply(realtime.Request(NODE_PRIORITY))
    assert len(reasons) == 1
    assert f"SCHED_FIFO priority {NODE_PRIORITY}" in reasons[0] and os.strerror(errno.EPERM) in reasons[0]
    assert "CAP_SYS_NICE" in reasons[0] and "RLIMIT_RTPRIO" in reasons[0]
    line = realtime.refusal_line(reasons)
    assert "\n" not in line and line.startswith("real-time request refused: SCHED_FIFO")


def test_a_refused_mlockall_names_its_errno(monkeypatch):
    monkeypatch.setattr(realtime, "_has_capability", lambda bit: True)
    monkeypatch.setattr(realtime, "_mlockall", lambda flags: errno.ENOMEM)
    assert realtime.lock_memory() == f"mlockall ({os.strerror(errno.ENOMEM)})"


def test_mlockall_is_not_asked_under_a_finite_memlock_limit_without_the_capability(monkeypatch):
    """MCL_FUTURE under a finite RLIMIT_MEMLOCK would make later allocations fail: refused up front."""
    called = []
    monkeypatch.setattr(realtime, "_has_capability", lambda bit: False)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (64 * 1024, 64 * 1024))
    monkeypatch.setattr(realtime, "_mlockall", lambda flags: called.append(flags) or 0)
    reason = realtime.lock_memory()
    assert called == [] and "CAP_IPC_LOCK" in reason and "RLIMIT_MEMLOCK 64 kB" in reason


def test_a_cpu_outside_the_machine_is_refused_with_the_allowed_ones():
    cpus = (os.cpu_count() + 5,)
    reasons = realtime.apply(realtime.Request(0, cpus))
    assert len(reasons) == 1 and reasons[0].startswith(f"CPU affinity {cpus[0]} (")
    assert realtime.in_force().cpus == tuple(sorted(os.sched_getaffinity(0)))  # left as it was


def test_in_force_reads_this_process_back_from_the_os():
    s = realtime.in_force()
    assert s.policy == "SCHED_OTHER" == {os.SCHED_OTHER: "SCHED_OTHER"}.get(os.sched_getscheduler(0))
    assert s.priority == 0 and s.threads >= 1 and s.threads_at_policy == s.threads
    assert s.rss_kb > 0 and s.memory_locked_kb is not None
    v = s.values()
    assert v["rt_policy"] == "SCHED_OTHER" and v["cpus_allowed"] == ",".join(map(str, s.cpus))


# A short-lived child asks for the real thing and reports what the OS then has in force: it
# ends at once, so nothing runs at FIFO priority for longer than the import.
CHILD = (
    "import json; from rig.base import realtime as r; "
    "reasons = r.apply(r.Request({p})); print(json.dumps([reasons, r.in_force().as_dict()]))"
)


def _child(priority, prefix=()):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [*prefix, sys.executable, "-c", CHILD.format(p=priority)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        check=True,
    )
    return json.loads(out.stdout)


def _may_ask():
    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= NODE_PRIORITY


@pytest.mark.skipif(not _may_ask(), reason="neither root nor an RLIMIT_RTPRIO that allows it")
def test_a_granted_request_is_read_back_fifo_with_memory_locked():
    reasons, s = _child(NODE_PRIORITY)
    assert reasons == []
    assert (s["policy"], s["priority"]) == ("SCHED_FIFO", NODE_PRIORITY)
    assert s["threads_at_policy"] == s["threads"] and s["memory_locked_kb"] > 0


@pytest.mark.skipif(not (shutil.which("prlimit") and shutil.which("setpriv")), reason="needs prlimit and setpriv")
def test_a_really_refused_request_gives_its_reasons_and_leaves_the_process_as_it_was():
    reasons, s = _child(NODE_PRIORITY, unprivileged([]))
    assert len(reasons) == 2, reasons
    assert reasons[0].startswith("mlockall (without CAP_IPC_LOCK")
    assert reasons[1].startswith(f"SCHED_FIFO priority {NODE_PRIORITY} ({os.strerror(errno.EPERM)}")
    assert (s["policy"], s["priority"], s["memory_locked_kb"]) == ("SCHED_OTHER", 0, 0)
