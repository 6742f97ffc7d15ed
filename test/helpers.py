"""The one helpers module of the suite: waits, domain ids, processes, leftovers.

- :func:`wait_for` waits on a condition with a timeout (never a bare sleep as synchronisation).
- :func:`fresh_domain_id` gives each ROS test its own ROS_DOMAIN_ID in :data:`DOMAIN_RANGE`
  (locked for the life of the test process, and checked free on this machine), and
  :func:`ros_env` (from :mod:`rig.base.processes`) adds localhost-only discovery.
- :class:`Graph` starts the rig's node processes of one test and an rclpy probe node,
  and stops them all (the ``graph`` fixture in conftest.py does it even on failure);
  :func:`popen` and :func:`kill` do the same for a bare subprocess.
- :func:`processes_on_domain` and :func:`stale_shm_cleanup` are the checks that nothing is
  left behind: no process on the test's domain, no orphaned ``/dev/shm/*fastrtps_*`` file.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

from rig.base import contract
from rig.base.processes import executable, pick_domain_id, ros_env, start, stop
from rig.base.robots import config_dir, load_robot
from rig.studies.papers import load_papers

REPO = Path(__file__).resolve().parent.parent
#: Domain ids the suite uses; ``rig`` itself picks from 100–199 when not given one.
DOMAIN_RANGE = (1, 99)
#: The experiment file the ROS tests run.
EXPERIMENT = "buap_45_45_90.yaml"
SHM = Path("/dev/shm")
#: The facts tests compare with: the rig's robot file and the paper's figures (papers.yaml).
BUAP = load_robot("buap_3dof")
TERNEUS = load_papers()["terneus_hyperbolic_family"]


# -- waits -------------------------------------------------------------------------------------------


def wait_for(cond, timeout_s: float, spin=None, what: str = "condition"):
    """Poll ``cond()`` (spinning ``spin(0.02)`` between polls if given, else waiting 20 ms)
    until it is truthy and return its value; fail the test after ``timeout_s`` seconds."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        if spin is not None:
            spin(0.02)
        else:
            time.sleep(0.02)


# -- domain ids -------------------------------------------------------------------------------------


def fresh_domain_id() -> int:
    """A domain id no other test of this session has had and no DDS participant uses."""
    return pick_domain_id(*DOMAIN_RANGE)


# -- processes --------------------------------------------------------------------------------------


def popen(argv: list, env: dict, **kwargs) -> subprocess.Popen:
    """Start ``argv`` from the repository with text pipes for stdout and stderr."""
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.PIPE)
    return subprocess.Popen(argv, env=env, cwd=REPO, text=True, **kwargs)


def rig_command(*args: str) -> list:
    """The argv of ``rig <args>`` run by this Python (so PYTHONPATH's tree is the one tested)."""
    return [sys.executable, "-m", "rig.cli", *args]


def rig(*args: str, timeout_s: float = 100.0, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``rig <args>`` to its end (at most ``timeout_s`` seconds); its output as text."""
    return subprocess.run(rig_command(*args), cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout_s)


def kill(proc: subprocess.Popen | None) -> None:
    """SIGKILL ``proc`` if it still runs, and reap it."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)


def processes_on_domain(domain_id: int, name: str | None = None) -> list[int]:
    """Pids of this user's processes (other than this one) started with ROS_DOMAIN_ID=domain_id,
    and, if ``name`` is given, running the executable ``name`` (from /proc)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        named = name is None or any(Path(a.decode(errors="replace")).name == name for a in cmd[:2])
        if named and f"ROS_DOMAIN_ID={domain_id}".encode() in env:
            found.append(int(d.name))
    return found


class Graph:
    """Processes of one test, on one domain, plus an rclpy node in the test process."""

    def __init__(self, domain_id: int, tmp_path):
        self.domain_id = domain_id
        self.env = ros_env(domain_id)
        self.log_dir = tmp_path / "logs"
        self.children = []
        self.node = None
        self.executor = None

    def start_node(self, executable_name: str, *ros_args: str, name: str | None = None, config: str = EXPERIMENT):
        argv = [executable(executable_name), "--ros-args", "--params-file", str(config_dir() / config), *ros_args]
        return self.start(name or executable_name, argv)

    def start(self, name: str, argv: list):
        """Start ``argv`` as process ``name`` on this graph's domain; :meth:`close` stops it."""
        child = start(name, argv, self.env, self.log_dir)
        self.children.append(child)
        return child

    def start_rig(self, plant_enabled: bool = True, config: str = EXPERIMENT):
        self.start_node(contract.PLANT_NODE, "-p", f"enabled:={'true' if plant_enabled else 'false'}", config=config)
        self.start_node(contract.ESTIMATOR_NODE, config=config)
        self.start_node(contract.CONTROLLER_NODE, config=config)

    def rclpy_node(self, name: str = "test_probe"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        os.environ.update(self.env)
        rclpy.init()
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        return self.node

    def collect(self, msg_type, topic: str, convert=lambda m: m, depth: int = contract.QOS_DEPTH) -> list:
        """Subscribe the probe node to ``topic`` (rig QoS); the returned list grows by
        ``convert(msg)`` for each message received while the test spins."""
        got = []
        self.node.create_subscription(msg_type, topic, lambda m: got.append(convert(m)), contract.rig_qos(depth))
        return got

    def kill(self, child) -> None:
        """SIGKILL one of this graph's processes (a fault the test injects) and reap it."""
        child.stopped_by_us = True
        kill(child.popen)

    def spin(self, timeout_s: float = 0.02):
        self.executor.spin_once(timeout_sec=timeout_s)
        for c in self.children:
            if not c.alive() and not c.stopped_by_us:
                raise AssertionError(f"{c.name} died (code {c.popen.returncode}): {c.tail(10)}")

    def wait(self, cond, timeout_s: float = 20.0, what: str = "condition"):
        return wait_for(cond, timeout_s, self.spin, what)

    def param_client(self, node_name: str):
        from rig.runtime.param import ParamClient

        return ParamClient(self.node, node_name, 10.0, self.executor)

    def close(self):
        stop(self.children)
        if self.node is not None:
            import rclpy

            self.node.destroy_node()
            self.node = None
            rclpy.shutdown()


# -- /dev/shm ---------------------------------------------------------------------------------------


def fastrtps_files() -> set[str]:
    """Names of the Fast DDS shared-memory files in /dev/shm: segments, ports and the ports' semaphores."""
    try:
        return {p.name for p in SHM.iterdir() if p.name.startswith(("fastrtps_", "sem.fastrtps_"))}
    except OSError:
        return set()


def _rclpy_running() -> bool:
    """Whether this process has a live rclpy context (whose own segments it still needs)."""
    rclpy = sys.modules.get("rclpy")
    return rclpy is not None and rclpy.ok()


def shm_in_use() -> set[str]:
    """Names of the /dev/shm files some live process maps or holds open. This process counts
    only while its rclpy runs: after ``rclpy.shutdown`` Fast DDS keeps the segments of the peers
    it talked to mapped until exit, and those of a killed peer are orphans all the same."""
    used = set()
    me = str(os.getpid())
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or (proc.name == me and not _rclpy_running()):
            continue
        try:
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    used.add(line.split("/dev/shm/", 1)[1].split()[0])
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(target[len("/dev/shm/") :].split()[0])
        except OSError:
            continue
    return used


@contextlib.contextmanager
def stale_shm_cleanup():
    """On exit, remove the fastrtps files that appeared inside the block and no live process
    has open or mapped (Fast DDS leaves them behind a SIGKILLed process, and never removes
    its ports' semaphores). conftest.py wraps every test in it."""
    before = fastrtps_files()
    try:
        yield
    finally:
        new = fastrtps_files() - before
        if new:
            for name in new - shm_in_use():
                with contextlib.suppress(OSError):
                    (SHM / name).unlink()


# -- real-time scheduling refused --------------------------------------------------------------------


def unprivileged(argv: list) -> list:
    """``argv`` run where a real-time request is refused: RLIMIT_RTPRIO 0, a 64 kB RLIMIT_MEMLOCK
    (``prlimit``) and, as root, without CAP_SYS_NICE and CAP_IPC_LOCK (``setpriv``)."""
    import shutil

    limits = [shutil.which("prlimit"), "--rtprio=0", f"--memlock={64 * 1024}"]
    if os.geteuid() != 0:
        return [*limits, *argv]
    drop = ["--bounding-set=-sys_nice,-ipc_lock", "--inh-caps=-sys_nice,-ipc_lock"]
    return [*limits, shutil.which("setpriv"), *drop, *argv]


# -- user laws --------------------------------------------------------------------------------------


@contextlib.contextmanager
def own_law_registry():
    """The user laws a test loads go into a registry of its own (controller_node.user_law.REGISTRY is
    process-wide), restored afterwards; the working directory is the repository (laws named by file)."""
    from controller_node import user_law

    saved, cwd = dict(user_law.REGISTRY), os.getcwd()
    user_law.REGISTRY.clear()
    os.chdir(REPO)
    try:
        yield user_law.REGISTRY
    finally:
        os.chdir(cwd)
        user_law.REGISTRY.clear()
        user_law.REGISTRY.update(saved)
