"""Shared fixtures. A test that starts ROS processes takes ``domain_id`` (or ``graph``, which
uses it): its own domain id with localhost-only discovery; at the end every process of
the graph is stopped, pass or fail, and no process on the domain may remain. After every
test the Fast DDS shared-memory files that killed processes left are removed (test/helpers.py)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from helpers import Graph, fresh_domain_id, processes_on_domain, stale_shm_cleanup, wait_for

#: How long processes of a finished test may take to exit [s].
EXIT_TIMEOUT_S = 15.0


@pytest.fixture(autouse=True)
def _no_stale_shm():
    """Every test: the Fast DDS files its (killed) processes left in /dev/shm are removed."""
    with stale_shm_cleanup():
        yield


@pytest.fixture
def domain_id():
    domain = fresh_domain_id()
    yield domain
    wait_for(lambda: not processes_on_domain(domain), EXIT_TIMEOUT_S, what=f"every process on domain {domain} to exit")


@pytest.fixture
def graph(tmp_path, domain_id):
    g = Graph(domain_id, tmp_path)
    try:
        yield g
    finally:
        g.close()
