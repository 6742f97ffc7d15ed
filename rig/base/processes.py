"""Starting and stopping the rig's ROS processes (what ``ros2 launch`` would do).

Every process gets the environment of :func:`ros_env`: localhost-only discovery and
the run's domain id. Processes are started in their own session so that a Ctrl-C
on the terminal reaches only ``rig``, which then stops them in order: SIGINT, wait,
SIGTERM, wait, SIGKILL.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from rig.base.errors import ConfigError

#: ROS_DOMAIN_ID values ROS allows (docs.ros.org, "About Domain ID"): the RTPS port of a
#: participant, 7400 + 250·domain + offsets, must fit 16 bits, so 232 is the highest id
#: under Fast DDS's default port mapping; rmw refuses a higher one when the first node starts.
DOMAIN_ID_RANGE = (0, 232)


def check_domain_id(domain_id, option: str = "--domain-id") -> int:
    """``domain_id`` as an int in :data:`DOMAIN_ID_RANGE`; raises ConfigError (exit 2) naming ``option``."""
    lo, hi = DOMAIN_ID_RANGE
    try:
        value = int(domain_id)
    except (TypeError, ValueError):
        raise ConfigError(option, "-", f"expected an integer ROS domain id, got {domain_id!r}") from None
    if not lo <= value <= hi:
        raise ConfigError(
            option,
            "-",
            f"ROS domain id {value} is outside {lo}–{hi}, the range ROS allows "
            "(the RTPS ports of a higher id do not fit 16 bits)",
        )
    return value


def ros_env(domain_id: int | None = None, base=None) -> dict:
    """Environment for a rig process: localhost-only discovery, the given domain id."""
    env = dict(os.environ if base is None else base)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(check_domain_id(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated on Jazzy; the range above replaces it
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


#: Domain ids ``rig`` picks from when none is given (the test suite uses 1–99).
AUTO_DOMAIN_RANGE = (100, 199)
_domain_locks = []  # lock files of the picked domains, held until this process exits


def domain_in_use(domain_id: int) -> bool:
    """Whether a DDS participant (any user, any vendor using the standard port mapping)
    already holds the first unicast discovery port of ``domain_id`` on this machine."""
    import socket

    port = 7400 + 250 * int(domain_id) + 10  # RTPS: PB + DG·domain + d1 (participant 0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return True
    return False


def pick_domain_id(lo: int | None = None, hi: int | None = None) -> int:
    """A domain id for this run that no other ``rig`` on this machine holds and no DDS
    participant uses: a per-id lock file (flock, released when this process ends) rules
    out a concurrent ``rig``, the discovery port check everything else. Starts at a
    pid-dependent id so concurrent runs rarely even try the same one."""
    import fcntl
    import tempfile

    lo, hi = lo or AUTO_DOMAIN_RANGE[0], hi or AUTO_DOMAIN_RANGE[1]
    lock_dir = Path(tempfile.gettempdir()) / f"dd_rig_domains_{os.getuid()}"
    lock_dir.mkdir(exist_ok=True)
    span = hi - lo + 1
    start_at = (os.getpid() * 7) % span
    for i in range(span):
        d = lo + (start_at + i) % span
        f = open(lock_dir / f"{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        if domain_in_use(d):
            f.close()
            continue
        _domain_locks.append(f)
        return d
    raise RuntimeError(f"no free ROS domain id in {lo}–{hi}; give one with --domain-id")


def apply_ros_env(domain_id: int | None) -> None:
    """Set :func:`ros_env` in this process (before ``rclpy.init``)."""
    os.environ.update(ros_env(domain_id))
    os.environ.pop("ROS_LOCALHOST_ONLY", None)


def executable(name: str) -> str:
    """Path of a console script: next to this Python first (the venv), then on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"executable {name!r} not found (is dd_rig installed?)")
    return found


@dataclass
class Child:
    """One started process and what it is called."""

    name: str
    popen: subprocess.Popen
    log_path: Path | None = None
    stopped_by_us: bool = field(default=False)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, lines: int = 5) -> str:
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return "\n".join(text[-lines:])


def start(name: str, argv: list, env: dict, log_dir: Path | None = None) -> Child:
    """Start ``argv`` as process ``name`` in its own session; output goes to ``log_dir/name.log``."""
    log_path = None
    out = subprocess.DEVNULL
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
        log_path = log_dir / f"{name}.log"
        out = open(log_path, "wb")
    popen = subprocess.Popen(
        argv, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
    )
    if out is not subprocess.DEVNULL:
        out.close()
    return Child(name, popen, log_path)


def stop(children, sigint_wait_s: float = 5.0, sigterm_wait_s: float = 3.0) -> None:
    """Stop every child: SIGINT, wait, then SIGTERM, wait, then SIGKILL (whole session)."""
    for sig, wait_s in ((signal.SIGINT, sigint_wait_s), (signal.SIGTERM, sigterm_wait_s), (signal.SIGKILL, 5.0)):
        live = [c for c in children if c.alive()]
        if not live:
            return
        for c in live:
            c.stopped_by_us = True
            try:
                os.killpg(c.popen.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait_s
        for c in live:
            try:
                c.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def interrupt(proc: subprocess.Popen, timeout_s: float) -> int:
    """SIGINT one process and wait for it; SIGKILL after ``timeout_s`` [s]. Returns its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def rss_kb(pid: int):
    """Resident set size of a process [kB] from /proc, or None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None
