"""A law whose import leaves a mark: the file $DD_RIG_MARKER is created when this module is imported.
A runtime ``law`` set naming it must be refused without importing it (test_user_law_node.py)."""

import os
from pathlib import Path

Path(os.environ.get("DD_RIG_MARKER", os.devnull)).touch()


class Marker:
    parameters = ()

    def __init__(self, robot, params):
        pass

    def torque(self, q, qd, q_d, k, t):
        return [0.0] * len(q)
