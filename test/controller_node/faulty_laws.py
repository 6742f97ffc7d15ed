"""User laws for the tests (loaded as ``test/controller_node/faulty_laws.py:<Class>``).

:class:`Flaky` is PD + ĝ that misbehaves as its runtime parameter ``flaky.fault`` says, so that
one running node goes through every fault and back: 0 none, 1 raises, 2 returns a NaN,
3 returns the wrong length, 4 returns a wrong type, 5 returns an inf.
"""

import numpy as np

from controller_node.user_law import ControlLaw, Param

FAULTS = {1: "raised ZeroDivisionError", 2: "non-finite", 3: "expected (3,)", 4: "returned str", 5: "non-finite"}


class Flaky(ControlLaw):
    group = "flaky"
    parameters = (
        Param("kp_nm_per_rad", "double_array", [900.0, 3000.0, 200.0], "Kp", units="N·m/rad", min=0.0, size="joints"),
        Param("kv_nms_per_rad", "double_array", [80.0, 200.0, 10.0], "Kv", units="N·m·s/rad", min=0.0, size="joints"),
        Param("fault", "int", 0, "which fault to show (module docstring)", min=0, max=5),
    )

    def __init__(self, robot, params):
        self.kp, self.kv, self.fault = params["kp_nm_per_rad"], params["kv_nms_per_rad"], params["fault"]
        self.gravity_nm = robot.gravity_nm

    def torque(self, q, qd, q_d, k, t):
        tau = self.kp * (q_d - q) - self.kv * qd + self.gravity_nm(q)
        if self.fault == 1:
            return tau * (1 / (self.fault - 1))  # a bug: ZeroDivisionError
        if self.fault == 2:
            tau[0] = np.nan
        if self.fault == 3:
            return tau[:2]
        if self.fault == 4:
            return "tau"
        if self.fault == 5:
            tau[1] = np.inf
        return tau


class Huge(ControlLaw):
    """Asks for far more torque than the drives have: the rig clips it to ±τ_max."""

    def __init__(self, robot, params):
        self.n = robot.n

    def torque(self, q, qd, q_d, k, t):
        return [1e6 * (-1) ** i for i in range(self.n)]


class Clock(ControlLaw):
    """Returns k and t as torques (to check what the rig passes)."""

    def __init__(self, robot, params):
        self.n = robot.n

    def torque(self, q, qd, q_d, k, t):
        return np.array([float(k), t, 0.0][: self.n])


class Broken(ControlLaw):
    """Its constructor raises."""

    def __init__(self, robot, params):
        raise RuntimeError("no calibration table")

    def torque(self, q, qd, q_d, k, t):
        return np.zeros(3)
