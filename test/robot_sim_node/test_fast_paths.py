"""The plant kernels' closed forms and small solves equal the numpy oracles (to rounding)."""

import itertools

import numpy as np
import pytest

from rig.base.robots import load_robot
from robot_sim_node.dynamics import build_model
from robot_sim_node.rigid_body import solve_free

from oracles import dynamics as oracle


@pytest.mark.parametrize("name", ["buap_3dof", "sanchez_2dof"])
def test_constrained_dynamics_and_mass_bias_match_numpy(name):
    model = build_model(load_robot(name))
    n = model.n
    rng = np.random.default_rng(7)
    for _ in range(100):
        q, qd, u = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        M = oracle.mass_matrix(model, q)
        bias = oracle.coriolis_matrix(model, q, qd) @ qd + oracle.gravity(model, q)
        M_f, bias_f = model.mass_and_bias(tuple(q), tuple(qd))
        np.testing.assert_allclose(np.array(M_f), M, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(np.array(bias_f), bias, rtol=1e-12, atol=1e-12)
        for stuck in itertools.product([False, True], repeat=n):
            st = np.array(stuck)
            a = np.zeros(n)
            if (~st).any():
                a[~st] = np.linalg.solve(M[np.ix_(~st, ~st)], (u - bias)[~st])
            got = np.array(model.constrained_dynamics(tuple(q), tuple(qd), tuple(u), stuck))
            np.testing.assert_allclose(got, a, rtol=1e-12, atol=1e-12)
            assert np.all(got[st] == 0.0)


def test_solve_free_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(100):
        A = rng.normal(size=(3, 3))
        M = A @ A.T + 3 * np.eye(3)
        rhs = rng.normal(size=3)
        for stuck in itertools.product([False, True], repeat=3):
            st = np.array(stuck)
            a = np.zeros(3)
            if (~st).any():
                a[~st] = np.linalg.solve(M[np.ix_(~st, ~st)], rhs[~st])
            got = np.empty(3)
            solve_free(M, rhs, st, got)
            np.testing.assert_allclose(got, a, rtol=1e-12, atol=1e-12)
