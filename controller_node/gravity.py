"""The controller's own nominal gravity model ĝ, as data.

The controller compensates the gravity it *believes* in (the robot file's
``nominal_gravity_nm``, the paper's printed coefficients), which may differ from the plant's
true gravity: that gap is the gravity mismatch the emulator can inject. It knows nothing of
the emulator. The closed form is :mod:`rig.base.gravity` (docs/model.md §1, §3).
"""

from __future__ import annotations

from rig.base.gravity import Gravity


def nominal_gravity(robot: dict) -> Gravity:
    """ĝ of a robot file (as :func:`rig.base.robots.load_robot` returns it): ``model``, ``nominal_gravity_nm``."""
    return Gravity.of(robot["model"], robot["nominal_gravity_nm"])
