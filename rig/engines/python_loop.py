"""The batch engine's closed loop with a user law in Python: the kernels of
:mod:`rig.engines.closed_loop` in the same order, the law called from Python between the
estimate and the plant step (a user law is not compiled into :func:`rig.engines.closed_loop.run_loop`).

For a pure-Python law (deterministic, no numba) this gives the lockstep graph's bits: the
law sees the very float64 estimate the controller node receives, the rig saturates its
torque with the same :func:`rig.base.saturation.saturate`, and the plant steps with the same
:func:`robot_sim_node.stick_slip.plant_step_into`.
"""

from __future__ import annotations

import numpy as np

from controller_node.guarded import Guard
from encoder_node.estimator import estimate
from rig.base.errors import LawError
from robot_sim_node.encoder import quantize_into
from robot_sim_node.stick_slip import FLAG_ROWS, ROWS, plant_step_into


def run_python_loop(plant_args, q0, cpr, rad_per_count, regulator, noise, n_samples, logs, q, qd):
    """:func:`run_loop` with a Python law (:class:`controller_node.guarded.UserRegulator`): the same
    kernels in the same order, the law called from Python between the estimate and the plant step.

    Parameters
    ----------
    plant_args : tuple
        ``(kind, c, fr, drive_limit, dt, substeps)`` of :func:`robot_sim_node.stick_slip.plant_step_into`.
    q0, cpr, rad_per_count, noise, n_samples, q, qd
        As :func:`run_loop`.
    regulator : controller_node.guarded.UserRegulator
    logs : dict of ndarray
        ``q``, ``qd``, ``tau_applied`` of shape (N, n) and ``counts``, ``q_est``, ``qd_est``,
        ``tau_cmd``, ``tau_raw`` of shape (N + 1, n), filled as :func:`run_loop` fills its logs.

    Raises
    ------
    rig.base.errors.LawError
        At the first sample the law gives no usable torque (the graph would withhold that command).
    """
    n = q0.shape[0]
    q[:], qd[:] = q0, 0.0
    last, unwrapped, counts = (np.zeros(n, dtype=np.int64) for _ in range(3))
    q_est, v_est, applied = np.zeros(n), np.zeros(n), np.zeros(n)
    work, flags = np.empty((ROWS, n)), np.zeros((FLAG_ROWS, n), dtype=np.bool_)
    A, free = np.empty((n, n + 1)), np.empty(n, dtype=np.int64)
    guard = Guard()
    for k in range(n_samples + 1):
        quantize_into(q, cpr, counts)
        estimate(counts, last, unwrapped, k == 0, rad_per_count, plant_args[4], q_est, v_est)
        out = guard.command(regulator, q_est, v_est)
        if out is None:
            raise LawError(f"{guard.reason} at sample {k}: the batch engine stops (a node would withhold the command)")
        tau, raw = out
        for name, value in (
            ("counts", counts),
            ("q_est", q_est),
            ("qd_est", v_est),
            ("tau_cmd", tau),
            ("tau_raw", raw),
        ):
            logs[name][k] = value
        if k == n_samples:
            break
        logs["q"][k], logs["qd"][k] = q, qd
        cmd = tau + noise[k] if noise.shape[0] > 0 else tau
        plant_step_into(*plant_args, q, qd, cmd, applied, work, flags, A, free)
        logs["tau_applied"][k] = applied
