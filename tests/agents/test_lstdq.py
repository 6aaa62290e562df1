"""LSTDQ: exact on tabular problems, block form equals the dense form, rank-safe."""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.agents.basis import OneHotBasis, action_blocks
from gym_transfer.agents.lstdq import BlockLSTDQ, lstdq_matrices, solve_rank_safe

from ._chain import ChainWalk, chain_model


def _exact_samples(P: np.ndarray, R_next: np.ndarray, reps: int = 10):
    """Samples whose empirical model is exactly P: for each (s, a), reps samples with
    successors in proportion to P[s, a] (probabilities are multiples of 1/reps)."""
    n, n_a, _ = P.shape
    s_l, a_l, s2_l = [], [], []
    for s in range(n):
        for a in range(n_a):
            counts = np.rint(P[s, a] * reps).astype(int)
            assert counts.sum() == reps
            for s2, c in enumerate(counts):
                s_l += [s] * c
                a_l += [a] * c
                s2_l += [s2] * c
    s_arr, a_arr, s2_arr = (np.array(x) for x in (s_l, a_l, s2_l))
    return s_arr, a_arr, R_next[s2_arr], s2_arr


def test_lstdq_equals_closed_form_q_pi_on_chain():
    env = ChainWalk(n_states=5, reward_states=(1, 3))
    P, R = chain_model(env)
    gamma = 0.9
    pi = np.array([1, 0, 1, 1, 0])  # an arbitrary fixed policy
    # Closed form: Q^π = R + γ P V^π, V^π(s) = Q^π(s, π(s)) -> linear system in Q.
    n = env.n_states
    Pi = np.zeros((n, n * 2))
    Pi[np.arange(n), np.arange(n) * 2 + pi] = 1.0  # picks Q(s', π(s')) from vec(Q) (row-major s, a)
    M = np.eye(n * 2) - gamma * P.reshape(n * 2, n) @ Pi
    q_exact = np.linalg.solve(M, R.reshape(-1)).reshape(n, 2)

    r_next = np.array([1.0 if s in env.reward_states else 0.0 for s in range(n)])
    s, a, r, s2 = _exact_samples(P, r_next)
    psi = OneHotBasis(n).phi(s[:, None].astype(float))
    psi2 = OneHotBasis(n).phi(s2[:, None].astype(float))
    feats = action_blocks(psi, a, 2)
    nxt = action_blocks(psi2, pi[s2], 2)
    w = solve_rank_safe(*lstdq_matrices(feats, nxt, r, gamma))
    q_lstdq = w.reshape(2, n).T  # block a holds action a's weights
    np.testing.assert_allclose(q_lstdq, q_exact, rtol=0, atol=1e-10)
    w_blocks = solve_rank_safe(*BlockLSTDQ(psi, a, r, psi2, 2).matrices(pi[s2], gamma))  # what LSPI solves
    np.testing.assert_allclose(w_blocks.reshape(2, n).T, q_exact, rtol=0, atol=1e-10)


def test_absorbing_rows_are_zero_truncated_are_not():
    # One state, one action, reward 1. Absorbing successor: Q = 1. Non-absorbing
    # self-loop: Q = 1 / (1 - γ).
    psi = np.ones((1, 1))
    for absorbing, expected in ((True, 1.0), (False, 2.0)):
        system = BlockLSTDQ(psi, np.array([0]), np.ones(1), psi, 1, absorbing=np.array([absorbing]))
        w = solve_rank_safe(*system.matrices(np.array([0]), 0.5))
        assert w[0] == pytest.approx(expected)


def test_block_form_equals_dense_form():
    rng = np.random.default_rng(0)
    n, k, n_a = 200, 5, 3
    psi, psi2 = rng.normal(size=(n, k)), rng.normal(size=(n, k))
    a, a2 = rng.integers(n_a, size=n), rng.integers(n_a, size=n)
    r = rng.normal(size=n)
    absorbing = rng.random(n) < 0.2
    dense_next = action_blocks(psi2, a2, n_a) * ~absorbing[:, None]
    A_d, b_d = lstdq_matrices(action_blocks(psi, a, n_a), dense_next, r, 0.8, ridge=1e-3)
    A_b, b_b = BlockLSTDQ(psi, a, r, psi2, n_a, absorbing=absorbing, ridge=1e-3).matrices(a2, 0.8)
    np.testing.assert_allclose(A_b, A_d, atol=1e-10)
    np.testing.assert_allclose(b_b, b_d, atol=1e-10)


def test_rank_safe_solve_with_an_unseen_action():
    rng = np.random.default_rng(1)
    n, k = 50, 3
    psi = rng.normal(size=(n, k))
    a = np.zeros(n, dtype=int)  # action 1 never taken: its block of A is all zeros
    w = solve_rank_safe(*BlockLSTDQ(psi, a, rng.normal(size=n), psi, 2).matrices(a, 0.9))
    assert np.all(np.isfinite(w))
    np.testing.assert_array_equal(w[k:], 0.0)  # minimum-norm: unseen block stays 0


def test_block_form_with_an_unseen_action_before_seen_ones():
    # Action 0 is never taken, actions 1 and 2 are: the block loop must skip action 0's
    # empty slice and still fill the Φᵀ Φ′ blocks of the actions after it (a `break` there,
    # a mutant that survived mutmut, leaves them zero and A = Φᵀ Φ).
    rng = np.random.default_rng(3)
    n, k, n_a = 120, 4, 3
    psi, psi2 = rng.normal(size=(n, k)), rng.normal(size=(n, k))
    a = rng.integers(1, n_a, size=n)
    a2 = rng.integers(n_a, size=n)
    r = rng.normal(size=n)
    A_d, b_d = lstdq_matrices(action_blocks(psi, a, n_a), action_blocks(psi2, a2, n_a), r, 0.9)
    A_b, b_b = BlockLSTDQ(psi, a, r, psi2, n_a).matrices(a2, 0.9)
    np.testing.assert_allclose(A_b, A_d, atol=1e-10)
    np.testing.assert_allclose(b_b, b_d, atol=1e-10)


def test_solve_rank_safe_singular_matches_lstsq():
    A = np.array([[1.0, 1.0], [1.0, 1.0]])
    b = np.array([2.0, 2.0])
    np.testing.assert_allclose(solve_rank_safe(A, b), [1.0, 1.0])


def test_lstdq_shape_and_gamma_errors():
    with pytest.raises(ValueError, match="'gamma' parameter of lstdq must be in"):
        lstdq_matrices(np.ones((2, 1)), np.ones((2, 1)), np.ones(2), 1.0)
    with pytest.raises(ValueError, match="lstdq needs features"):
        lstdq_matrices(np.ones((2, 1)), np.ones((3, 1)), np.ones(2), 0.5)
    system = BlockLSTDQ(np.ones((2, 1)), np.zeros(2, dtype=int), np.ones(2), np.ones((2, 1)), 1)
    with pytest.raises(ValueError, match="'gamma' parameter of lstdq must be in"):
        system.matrices(np.zeros(2, dtype=int), 1.0)
    with pytest.raises(ValueError, match="BlockLSTDQ needs state_features"):
        BlockLSTDQ(np.ones((2, 1)), np.zeros(2, dtype=int), np.ones(2), np.ones((3, 1)), 1)
    with pytest.raises(ValueError, match=r"BlockLSTDQ needs actions in \[0, 1\)"):
        BlockLSTDQ(np.ones((2, 1)), np.array([0, 1]), np.ones(2), np.ones((2, 1)), 1)


def test_gamma_zero_is_accepted_and_drops_the_successor_term():
    # γ = 0 is in [0, 1): the system is then plain regression of r on Φ (Φ′ plays no part).
    rng = np.random.default_rng(4)
    phi, nxt, r = rng.normal(size=(30, 3)), rng.normal(size=(30, 3)), rng.normal(size=30)
    A, b = lstdq_matrices(phi, nxt, r, 0.0)
    np.testing.assert_allclose(A, phi.T @ phi, atol=1e-12)
    np.testing.assert_allclose(b, phi.T @ r, atol=1e-12)
    a = rng.integers(2, size=30)
    A_b, _ = BlockLSTDQ(phi, a, r, nxt, 2).matrices(rng.integers(2, size=30), 0.0)
    np.testing.assert_allclose(A_b, action_blocks(phi, a, 2).T @ action_blocks(phi, a, 2), atol=1e-12)


@pytest.mark.parametrize("bad", ["actions", "rewards"])
def test_block_lstdq_refuses_each_wrong_shape_alone(bad):
    # Each of the shapes is checked on its own (an `and` between the checks would let one
    # wrong array through); the message starts with the class's name and lists all shapes.
    n = 4
    actions = np.zeros(n - 1 if bad == "actions" else n, dtype=int)
    rewards = np.ones(n - 1 if bad == "rewards" else n)
    expected = "Got (4, 2), (4, 2), (3,) and (4,)" if bad == "actions" else "Got (4, 2), (4, 2), (4,) and (3,)"
    with pytest.raises(ValueError, match=r"^BlockLSTDQ needs state_features \(n, k\), next_state_features") as info:
        BlockLSTDQ(np.ones((n, 2)), actions, rewards, np.ones((n, 2)), 1)
    assert expected in str(info.value)


def test_matrices_against_the_formula_written_out():
    """A = Φᵀ(Φ − γΦ′) + n·ridge·I and b = Φᵀr by explicit sums, for the dense and the
    block form (which the test above only compares with each other)."""
    rng = np.random.default_rng(1)
    n, k, n_a, gamma, ridge = 60, 3, 2, 0.7, 0.05
    psi, psi2 = rng.normal(size=(n, k)), rng.normal(size=(n, k))
    a, a2 = rng.integers(n_a, size=n), rng.integers(n_a, size=n)
    r = rng.normal(size=n)
    absorbing = rng.random(n) < 0.3
    Phi = action_blocks(psi, a, n_a)
    Phi2 = action_blocks(psi2, a2, n_a) * ~absorbing[:, None]
    A_ref = sum(np.outer(Phi[i], Phi[i] - gamma * Phi2[i]) for i in range(n)) + n * ridge * np.eye(k * n_a)
    b_ref = sum(Phi[i] * r[i] for i in range(n))
    for A, b in (lstdq_matrices(Phi, Phi2, r, gamma, ridge=ridge),
                 BlockLSTDQ(psi, a, r, psi2, n_a, absorbing=absorbing, ridge=ridge).matrices(a2, gamma)):
        np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-12)
    # and a second call with other next actions / gamma reuses nothing stale
    sys_ = BlockLSTDQ(psi, a, r, psi2, n_a, absorbing=absorbing, ridge=ridge)
    sys_.matrices(a2, gamma)
    A2, _ = sys_.matrices(1 - a2, 0.3)
    Phi2b = action_blocks(psi2, 1 - a2, n_a) * ~absorbing[:, None]
    np.testing.assert_allclose(A2, Phi.T @ (Phi - 0.3 * Phi2b) + n * ridge * np.eye(k * n_a), rtol=1e-12, atol=1e-12)


def test_float32_inputs_are_solved_in_float64_and_integer_flags_as_booleans():
    # session 5, from mutmut's survivors: the systems are built in float64 whatever the input's
    # dtype (float32 arithmetic would round A), and absorbing flags given as 0/1 integers mean
    # what the booleans mean (`~` of an integer array is bitwise: -1, -2)
    rng = np.random.default_rng(3)
    n, k, n_a = 40, 3, 2
    psi32, nxt32 = (rng.normal(size=(n, k)).astype(np.float32) for _ in range(2))
    acts, nxt_acts = rng.integers(n_a, size=n), rng.integers(n_a, size=n)
    r32 = rng.normal(size=n).astype(np.float32)
    phi32, phi_nxt32 = (action_blocks(x, a, n_a).astype(np.float32) for x, a in ((psi32, acts), (nxt32, nxt_acts)))
    A, b = lstdq_matrices(phi32, phi_nxt32, r32, 0.9)
    A64, b64 = lstdq_matrices(phi32.astype(np.float64), phi_nxt32.astype(np.float64), r32.astype(np.float64), 0.9)
    assert A.dtype == b.dtype == np.float64
    np.testing.assert_array_equal(A, A64)
    np.testing.assert_array_equal(b, b64)
    block = BlockLSTDQ(psi32, acts, r32, nxt32, n_a)
    ref = BlockLSTDQ(psi32.astype(np.float64), acts, r32.astype(np.float64), nxt32.astype(np.float64), n_a)
    for got, want in zip(block.matrices(nxt_acts, 0.9), ref.matrices(nxt_acts, 0.9), strict=True):
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want)
    flags = rng.random(n) < 0.3
    as_ints = BlockLSTDQ(psi32, acts, r32, nxt32, n_a, absorbing=flags.astype(np.int64))
    as_bools = BlockLSTDQ(psi32, acts, r32, nxt32, n_a, absorbing=flags)
    for got, want in zip(as_ints.matrices(nxt_acts, 0.9), as_bools.matrices(nxt_acts, 0.9), strict=True):
        np.testing.assert_array_equal(got, want)
    assert flags.any() and not np.array_equal(as_bools.matrices(nxt_acts, 0.9)[0], block.matrices(nxt_acts, 0.9)[0])
