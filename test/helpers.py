"""Helpers for tests that start real ROS processes.

Each test gets its own ROS_DOMAIN_ID and localhost-only discovery (see
:func:`rig.base.processes.ros_env`), waits on conditions with timeouts, and stops every
process it started (the ``graph`` fixture in conftest.py does it even on failure).
"""

from __future__ import annotations

import itertools
import os
import time

from rig.base import contract
from rig.base.processes import executable, ros_env, start, stop
from rig.base.robots import config_dir

_counter = itertools.count()

#: Domain ids this suite uses: 1–59 (60–99 are left to the bag tests).
DOMAIN_RANGE = (1, 59)


def fresh_domain_id() -> int:
    lo, hi = DOMAIN_RANGE
    return lo + (os.getpid() * 7 + next(_counter)) % (hi - lo + 1)


def wait_for(cond, timeout_s: float, spin=None, what: str = "condition"):
    """Spin (if given) until ``cond()`` is truthy; fail the test after ``timeout_s``."""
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


class Graph:
    """Processes of one test, on one domain, plus an rclpy node in the test process."""

    def __init__(self, domain_id: int, tmp_path):
        self.domain_id = domain_id
        self.env = ros_env(domain_id)
        self.log_dir = tmp_path / "logs"
        self.children = []
        self.node = None
        self.executor = None

    def start_node(self, executable_name: str, *ros_args: str, name: str | None = None,
                   config: str = "buap_45_45_90.yaml"):
        argv = [executable(executable_name), "--ros-args", "--params-file", str(config_dir() / config), *ros_args]
        child = start(name or executable_name, argv, self.env, self.log_dir)
        self.children.append(child)
        return child

    def start_rig(self, plant_enabled: bool = True, config: str = "buap_45_45_90.yaml"):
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
