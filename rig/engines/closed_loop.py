"""The batch engine's closed loop: the graph's order of the node kernels, compiled as one loop.

At every sample k = 0 … N (t = k·T), as the lockstep graph runs them (docs/model.md §1, §2)::

    counts_k = quantize(q_k)                       robot_sim_node.encoder.quantize_into
    (q̂_k, v̂_k) = estimate(counts_k)               encoder_node.estimator.estimate
    (τ_k, τ_raw,k) = regulate(q̂_k, v̂_k)            controller_node.laws.regulate
    and for k < N:  plant_step(τ_k + noise_k)      robot_sim_node.stick_slip (clamp, ZOH, RK4)

The sample k = N is sensed and answered but not applied: in a lockstep run the plant
publishes the counts of its final state and the graph answers them before the run ends, so
a batch run holds the same messages.
"""

from __future__ import annotations

import numpy as np

from controller_node.laws import regulate
from encoder_node.estimator import estimate
from rig.base.jit import jit, jit_noalloc
from robot_sim_node.encoder import quantize_into
from robot_sim_node.stick_slip import FLAG_ROWS, ROWS, plant_step_into


@jit
def run_loop(
    kind,
    c,
    fr,
    drive_limit,
    dt,
    substeps,
    q0,
    cpr,
    rad_per_count,
    law,
    lam,
    K,
    target,
    ctl_limit,
    gkind,
    gcoef,
    noise,
    n_samples,
    q_log,
    qd_log,
    counts_log,
    q_est_log,
    qd_est_log,
    tau_log,
    raw_log,
    applied_log,
    q,
    qd,
):
    """N = ``n_samples`` periods of the closed loop from rest at ``q0`` (module docstring).

    Parameters
    ----------
    kind, c, fr, drive_limit, dt, substeps
        The plant (:func:`robot_sim_node.stick_slip.plant_step`).
    q0 : ndarray, shape (n,)
        Initial angle [rad] (at rest).
    cpr, rad_per_count : ndarray, shape (n,)
        The encoders (counts per revolution as float64, 2π/cpr [rad]).
    law, lam, K, target, ctl_limit, gkind, gcoef
        The regulator (:func:`controller_node.laws.regulate`).
    noise : ndarray, shape (N, n) or (0, n)
        Drive torque noise [N·m] added to the command of sample k, or none.
    q_log, qd_log, applied_log : ndarray, shape (N, n)
        Receive the true state at t_k [rad, rad/s] and the torque applied over [t_k, t_k+1) [N·m].
    counts_log (int64), q_est_log, qd_est_log, tau_log, raw_log : ndarray, shape (N + 1, n)
        Receive the counts, estimate [rad, rad/s] and command [N·m] of samples 0 … N.
    q, qd : ndarray, shape (n,)
        Receive the state at t = N·T.
    """
    n = q0.shape[0]
    for i in range(n):
        q[i] = q0[i]
        qd[i] = 0.0
    last = np.zeros(n, dtype=np.int64)
    unwrapped = np.zeros(n, dtype=np.int64)
    counts = np.zeros(n, dtype=np.int64)
    q_est = np.zeros(n)
    v_est = np.zeros(n)
    tau = np.zeros(n)
    raw = np.zeros(n)
    cmd = np.zeros(n)
    applied = np.zeros(n)
    work = np.empty((ROWS, n))
    flags = np.zeros((FLAG_ROWS, n), dtype=np.bool_)
    A = np.empty((n, n + 1))
    free = np.empty(n, dtype=np.int64)
    # The kernel's argument list, packed as in its signature.
    # fmt: off
    _samples(kind, c, fr, drive_limit, dt, substeps, cpr, rad_per_count, law, lam, K, target, ctl_limit,
             gkind, gcoef, noise, n_samples, q_log, qd_log, counts_log, q_est_log, qd_est_log, tau_log,
             raw_log, applied_log, q, qd, last, unwrapped, counts, q_est, v_est, tau, raw, cmd, applied,
             work, flags, A, free)
    # fmt: on


# fmt: off
@jit_noalloc
def _samples(kind, c, fr, drive_limit, dt, substeps, cpr, rad_per_count, law, lam, K, target, ctl_limit,
             gkind, gcoef, noise, n_samples, q_log, qd_log, counts_log, q_est_log, qd_est_log, tau_log,
             raw_log, applied_log, q, qd, last, unwrapped, counts, q_est, v_est, tau, raw, cmd, applied,
             work, flags, A, free):
    """:func:`run_loop`'s samples on its preallocated state and scratch (no NRT inside the loop)."""
    n = q.shape[0]
    noisy = noise.shape[0] > 0
    for k in range(n_samples + 1):
        quantize_into(q, cpr, counts)
        estimate(counts, last, unwrapped, k == 0, rad_per_count, dt, q_est, v_est)
        regulate(law, lam, K, target, ctl_limit, gkind, gcoef, q_est, v_est, tau, raw)
        for i in range(n):
            counts_log[k, i] = counts[i]
            q_est_log[k, i] = q_est[i]
            qd_est_log[k, i] = v_est[i]
            tau_log[k, i] = tau[i]
            raw_log[k, i] = raw[i]
        if k == n_samples:
            break
        for i in range(n):
            q_log[k, i] = q[i]
            qd_log[k, i] = qd[i]
            cmd[i] = tau[i] + noise[k, i] if noisy else tau[i]
        plant_step_into(kind, c, fr, drive_limit, dt, substeps, q, qd, cmd, applied, work, flags, A, free)
        for i in range(n):
            applied_log[k, i] = applied[i]
# fmt: on
