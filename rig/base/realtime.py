"""Real-time scheduling of a rig process: ask the OS, and read back what is in force. No rclpy.

A realtime node (and the recorder) asks, once it is built and its kernels are warm
(:func:`rig.runtime.ros_main.run_nodes`), for what ros2_control's controller_manager asks:

* ``SCHED_FIFO`` at ``rt_priority`` for every thread of the process (``os.sched_setscheduler``
  per thread of ``/proc/self/task``: on Linux the call sets one thread, and the DDS threads
  are already running; threads started later inherit it);
* ``mlockall(MCL_CURRENT | MCL_FUTURE)`` (libc through ctypes), so that no page of the
  process is paged out or faulted in lazily inside a period;
* optionally the CPUs it may run on (``cpu_affinity_mask``, bit i = CPU i), every thread.

A request the OS refuses (no CAP_SYS_NICE with RLIMIT_RTPRIO 0, no CAP_IPC_LOCK with a
small RLIMIT_MEMLOCK, a CPU not allowed, a container) is never an exception: :func:`apply`
returns one reason per refused part and the caller logs them as one WARN line
(:func:`refusal_line`); the process runs on as without the request. :func:`in_force` reads
back what the OS applies (policy, priority, threads at that policy, memory locked, CPUs).

The nodes sleep between ticks (timers and DDS waits), so nothing spins at FIFO priority;
in lockstep (where the graph runs as fast as it can, on every core) nothing is requested.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import os
import resource
from dataclasses import dataclass
from pathlib import Path

from rig.base.params import Param

__all__ = [
    "NODE_RT_PRIORITY",
    "RECORDER_RT_PRIORITY",
    "ROWS",
    "Request",
    "Scheduling",
    "apply",
    "cpus_of_mask",
    "in_force",
    "recorder_priority",
    "refusal_line",
    "request_of",
]

#: Default SCHED_FIFO priority of the three nodes, and of the recorder (below the loop it records).
NODE_RT_PRIORITY = 50
RECORDER_RT_PRIORITY = 40
#: mlockall flags (Linux, every architecture the rig runs on).
MCL_CURRENT, MCL_FUTURE = 1, 2
#: Capability bits of /proc/<pid>/status CapEff.
CAP_IPC_LOCK, CAP_SYS_NICE = 14, 23
#: Largest mask ``cpu_affinity_mask`` takes (CPUs 0–61: a ROS int64 with room).
MAX_CPU_MASK = 2**62 - 1

#: The parameter rows every realtime node's table includes (``<node>/parameters.py``).
ROWS = (
    Param(
        "rt_priority",
        "int",
        NODE_RT_PRIORITY,
        "realtime mode: SCHED_FIFO priority of every thread of the process, and mlockall once it is warm "
        "(0: neither; a refusal is one WARN line; lockstep requests nothing); `rig run --rt-priority/--no-rt`",
        min=0,
        max=99,
    ),
    Param(
        "cpu_affinity_mask",
        "int",
        0,
        "realtime mode: the CPUs the process's threads may run on, bit i = CPU i (0: as inherited)",
        min=0,
        max=MAX_CPU_MASK,
    ),
)


@dataclass(frozen=True)
class Request:
    """What a process asks for: SCHED_FIFO ``priority`` (0: none, and no mlockall), ``cpus`` (empty: leave)."""

    priority: int = 0
    cpus: tuple = ()
    lock_memory: bool = True

    @property
    def empty(self) -> bool:
        return self.priority == 0 and not self.cpus


def cpus_of_mask(mask: int) -> tuple:
    """The CPU ids of a bit mask: ``cpus_of_mask(0b101) == (0, 2)``."""
    return tuple(i for i in range(int(mask).bit_length()) if mask >> i & 1)


def request_of(values: dict, realtime: bool = True) -> Request:
    """The request of a node's parameter values (``rt_priority``, ``cpu_affinity_mask``).

    ``realtime`` False (lockstep): nothing is requested.
    """
    if not realtime:
        return Request()
    return Request(int(values.get("rt_priority", 0)), cpus_of_mask(int(values.get("cpu_affinity_mask", 0))))


def recorder_priority(node_priority: int) -> int:
    """The recorder's priority for a graph whose nodes run at ``node_priority`` (0: 0; else 10 below, ≥ 1)."""
    return 0 if node_priority <= 0 else max(1, node_priority - (NODE_RT_PRIORITY - RECORDER_RT_PRIORITY))


@dataclass(frozen=True)
class Scheduling:
    """What the OS has in force for a process (read back by :func:`in_force`).

    Attributes
    ----------
    policy : str
        ``SCHED_FIFO``, ``SCHED_RR``, ``SCHED_OTHER`` … of the main thread.
    priority : int
        Its static priority (0 under SCHED_OTHER).
    threads : int
        Threads of the process; ``threads_at_policy`` of them share the main thread's policy.
    threads_at_policy : int
    memory_locked_kb : int or None
        ``VmLck`` of /proc/<pid>/status [kB] (None: unreadable).
    rss_kb : int or None
        ``VmRSS`` [kB].
    cpus : tuple of int
        The CPUs the main thread may run on.
    """

    policy: str
    priority: int
    threads: int
    threads_at_policy: int
    memory_locked_kb: int | None
    rss_kb: int | None
    cpus: tuple

    def values(self) -> dict:
        """The /diagnostics and ``rig bench`` form (strings)."""
        return {
            "rt_policy": self.policy,
            "rt_priority_in_force": str(self.priority),
            "rt_threads_at_policy": f"{self.threads_at_policy}/{self.threads}",
            "memory_locked_kB": "unknown" if self.memory_locked_kb is None else str(self.memory_locked_kb),
            "cpus_allowed": _cpu_list(self.cpus),
        }

    def as_dict(self) -> dict:
        return {
            "policy": self.policy,
            "priority": self.priority,
            "threads": self.threads,
            "threads_at_policy": self.threads_at_policy,
            "memory_locked_kb": self.memory_locked_kb,
            "rss_kb": self.rss_kb,
            "cpus": list(self.cpus),
        }


_POLICIES = {getattr(os, name): name for name in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")}


def _threads(pid: int = 0) -> list:
    """Thread ids of process ``pid`` (0: this one)."""
    try:
        return sorted(int(t) for t in os.listdir(f"/proc/{pid or 'self'}/task"))
    except OSError:
        return [pid or os.getpid()]


def _status_kb(pid: int, key: str):
    try:
        for line in Path(f"/proc/{pid or 'self'}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _has_capability(bit: int) -> bool:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("CapEff:"):
                return bool(int(line.split()[1], 16) >> bit & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def in_force(pid: int = 0) -> Scheduling:
    """Policy, priority, threads, memory locked and CPUs of process ``pid`` (0: this one), from the OS."""
    policy = os.sched_getscheduler(pid)
    at_policy, threads = 0, _threads(pid)
    for tid in threads:
        try:
            at_policy += os.sched_getscheduler(tid) == policy
        except OSError:  # the thread ended meanwhile
            pass
    return Scheduling(
        policy=_POLICIES.get(policy, str(policy)),
        priority=os.sched_getparam(pid).sched_priority,
        threads=len(threads),
        threads_at_policy=at_policy,
        memory_locked_kb=_status_kb(pid, "VmLck"),
        rss_kb=_status_kb(pid, "VmRSS"),
        cpus=tuple(sorted(os.sched_getaffinity(pid))),
    )


def _limit_text(limit: int, unit: str = "") -> str:
    return "unlimited" if limit == resource.RLIM_INFINITY else f"{limit}{unit}"


def set_fifo(priority: int) -> str | None:
    """SCHED_FIFO at ``priority`` for every thread of this process; the reason it was refused, or None."""
    try:
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            except ProcessLookupError:  # the thread ended meanwhile
                continue
    except OSError as exc:
        soft = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
        nice = "with" if _has_capability(CAP_SYS_NICE) else "without"
        return (
            f"SCHED_FIFO priority {priority} ({os.strerror(exc.errno or errno.EPERM)}; {nice} CAP_SYS_NICE, "
            f"RLIMIT_RTPRIO {_limit_text(soft)})"
        )
    return None


def _cpu_list(cpus) -> str:
    return ",".join(str(c) for c in sorted(cpus))


def set_affinity(cpus) -> str | None:
    """Every thread of this process on ``cpus``; the reason it was refused, or None."""
    try:
        for tid in _threads():
            try:
                os.sched_setaffinity(tid, cpus)
            except ProcessLookupError:
                continue
    except OSError as exc:
        asked, allowed = _cpu_list(cpus), _cpu_list(os.sched_getaffinity(0))
        return f"CPU affinity {asked} ({os.strerror(exc.errno or errno.EINVAL)}; allowed {allowed})"
    return None


def _mlockall(flags: int) -> int:
    """libc mlockall(flags): 0, or the errno."""
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    return 0 if libc.mlockall(ctypes.c_int(flags)) == 0 else ctypes.get_errno()


def lock_memory() -> str | None:
    """mlockall(MCL_CURRENT | MCL_FUTURE); the reason it was refused, or None.

    Without CAP_IPC_LOCK and with a finite RLIMIT_MEMLOCK nothing is asked: even if the
    pages mapped now fit, MCL_FUTURE would make every later allocation beyond the limit fail.
    """
    soft = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    if not _has_capability(CAP_IPC_LOCK) and soft != resource.RLIM_INFINITY:
        return f"mlockall (without CAP_IPC_LOCK, RLIMIT_MEMLOCK {_limit_text(soft // 1024, ' kB')})"
    err = _mlockall(MCL_CURRENT | MCL_FUTURE)
    return None if err == 0 else f"mlockall ({os.strerror(err)})"


def apply(request: Request) -> list:
    """Ask the OS for ``request`` (CPUs, then memory lock and SCHED_FIFO); the reasons of what it refused.

    Never raises for a refusal: an empty list means everything asked for is in force.
    """
    reasons = []
    if request.cpus:
        reasons.append(set_affinity(request.cpus))
    if request.priority > 0:
        if request.lock_memory:
            reasons.append(lock_memory())
        reasons.append(set_fifo(request.priority))
    return [r for r in reasons if r]


def refusal_line(reasons) -> str:
    """The one WARN line of refused requests: ``real-time request refused: …; running without it``."""
    return "real-time request refused: " + "; ".join(reasons) + "; running on without it"
