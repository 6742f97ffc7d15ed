"""The tutorial's control law (docs/your_controller.md): PD on q̃ with gravity compensation, and
the velocity through a first-order low-pass filter.

    v_f,k = v_f,k−1 + a (q̇_k − v_f,k−1),   a = T / (T + τ_f)         (filter, time constant τ_f)
    τ_raw = Kp q̃ − Kv v_f + ĝ(q),           q̃ = q_d − q              [N·m]

The rig saturates τ_raw at the Table I limits itself. Only numpy and the law interface
(controller_node.user_law: ControlLaw, Param); load it as ``examples/my_law.py:FilteredPd``.
"""

import numpy as np

from controller_node.user_law import ControlLaw, Param


class FilteredPd(ControlLaw):
    """PD + ĝ with a low-pass filtered velocity; parameters ``fpd.kp_nm_per_rad``, ``fpd.kv_nms_per_rad``,
    ``fpd.filter_s``."""

    group = "fpd"
    parameters = (
        Param("kp_nm_per_rad", "double_array", [900.0, 3000.0, 200.0], "Kp", units="N·m/rad", min=0.0, size="joints"),
        Param("kv_nms_per_rad", "double_array", [80.0, 200.0, 10.0], "Kv", units="N·m·s/rad", min=0.0, size="joints"),
        Param("filter_s", "double", 0.005, "time constant τ_f of the velocity filter", units="s", min=0.0, max=1.0),
    )

    def __init__(self, robot, params):
        self.kp, self.kv = params["kp_nm_per_rad"], params["kv_nms_per_rad"]
        self.a = robot.sample_period_s / (robot.sample_period_s + params["filter_s"])
        self.gravity_nm = robot.gravity_nm
        self.v = np.zeros(robot.n)

    def torque(self, q, qd, q_d, k, t):
        """τ_raw [N·m], shape (n,), of q [rad], q̇ [rad/s] and q_d [rad] (k and t unused)."""
        self.v += self.a * (qd - self.v)
        return self.kp * (q_d - q) - self.kv * self.v + self.gravity_nm(q)
