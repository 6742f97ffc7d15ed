"""Shared fixtures. Tests that start ROS processes use ``graph``: its own domain id,
localhost-only discovery, and every process stopped at the end, pass or fail."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rosgraph import Graph, fresh_domain_id  # noqa: E402


@pytest.fixture
def domain_id():
    return fresh_domain_id()


@pytest.fixture
def graph(tmp_path, domain_id):
    g = Graph(domain_id, tmp_path)
    try:
        yield g
    finally:
        g.close()
