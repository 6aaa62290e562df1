"""InterTaskMapping's defaults and input checks, exactly (issue 15, from mutmut's survivors).

The paper's defaults, the whole text of each refusal of fit / predict / decode_actions /
transfer (parameter, owner, expected and got parts), the boundaries that are accepted
(2 samples, a callable metric, the cvxpy solver) and transfer's warning for samples of
another env. Small synthetic tasks (test_inter_task_wiring.synthetic_pair): fast.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from test_inter_task_wiring import _fit, synthetic_pair

from gym_transfer import Transitions
from gym_transfer.exceptions import ConvergenceWarning
from gym_transfer.mapping import InterTaskMapping


def _exactly(msg: str) -> str:
    return "^" + re.escape(msg) + "$"


def _param(param: str, owner: str, expected: str, got: str) -> str:
    return _exactly(f"The '{param}' parameter of {owner} must be {expected}. Got {got} instead.")


@pytest.fixture(scope="module")
def fitted():
    source, target = synthetic_pair(40, 50, seed=11)
    return source, target, _fit(source, target, n_atoms=6, n_pseudo_inputs=5, gp_max_iter=3, sc_max_iter=2)


def _with_env_id(t: Transitions, env_id: str) -> Transitions:
    return Transitions(obs=t.obs, actions=t.actions, rewards=t.rewards, next_obs=t.next_obs, terminated=t.terminated,
                       truncated=t.truncated, action_values=t.action_values, env_id=env_id)


def test_the_defaults_are_the_papers():
    """d_n = 100 atoms, β = 0.2, σ² = ½, c = 1, 10 outer iterations, coordinate descent,
    Euclidean Alg. 4, no rewards, M = 100, 100 L-BFGS iterations, one shared SPGP, CPU,
    progress bars on (the values themselves: the docstring check cannot see them under
    mutmut, whose trampoline keeps the original signature)."""
    params = InterTaskMapping().get_params()
    assert params == dict(n_atoms=100, beta=0.2, sigma=math.sqrt(0.5), c=1.0, sc_max_iter=10, projection_solver="cd",
                          metric="euclidean", include_rewards=False, n_pseudo_inputs=100, gp_max_iter=100,
                          gp_multi_output="shared", device="cpu", random_state=None, verbose=1)
    assert params["sigma"] ** 2 == pytest.approx(0.5, rel=1e-15)


def test_fit_refuses_what_is_not_two_sample_sets_exactly():
    source, target = synthetic_pair(20, 20, seed=12)
    owner = "InterTaskMapping.fit"
    cases = [
        ((source.triplets(), target), TypeError, _param("source", owner, "a gym_transfer.Transitions", "'ndarray'")),
        ((source, target.triplets()), TypeError, _param("target", owner, "a gym_transfer.Transitions", "'ndarray'")),
        ((source, None), TypeError, _param("target", owner, "a gym_transfer.Transitions", "'NoneType'")),
        ((source[:1], target), ValueError,
         _param("source", owner, "a Transitions with at least 2 samples", "'1 samples'")),
        ((source, target[:1]), ValueError,
         _param("target", owner, "a Transitions with at least 2 samples", "'1 samples'")),
    ]
    for args, exc, msg in cases:
        chi = InterTaskMapping(verbose=0)
        with pytest.raises(exc, match=msg):
            chi.fit(*args)
        assert not hasattr(chi, "gp_")
    chi = InterTaskMapping(random_state="x", verbose=0)
    with pytest.raises(TypeError, match=_param("random_state", "InterTaskMapping",
                                               "None, a non-negative int or a numpy Generator", "'x'")):
        chi.fit(source, target)
    assert not hasattr(chi, "gp_")


def test_two_samples_of_each_task_are_enough():
    source, target = synthetic_pair(2, 2, seed=9)
    chi = _fit(source, target, n_atoms=3, n_pseudo_inputs=2, gp_max_iter=2, sc_max_iter=2)
    assert chi.pairs_.shape == (2, 2) and chi.predict(source.triplets()).shape == (2, 7)


def test_predict_and_decode_refuse_bad_triplets_exactly(fitted):
    source, target, chi = fitted
    for method, param, width in (("predict", "source_triplets", 5), ("decode_actions", "target_triplets", 7)):
        owner, call = f"InterTaskMapping.{method}", getattr(chi, method)
        with pytest.raises(TypeError, match=_param(param, owner, "an array of triplets (use .triplets())",
                                                   "'a Transitions'")):
            call(source if width == 5 else target)
        with pytest.raises(ValueError, match=_param(param, owner, "a 2-D array", f"'an array of shape ({width},)'")):
            call(np.zeros(width))
        with pytest.raises(ValueError, match=_param(param, owner, "a 2-D array",
                                                    f"'an array of shape (1, 2, {width})'")):
            call(np.zeros((1, 2, width)))
        bad = np.zeros((3, width))
        bad[1, 0], bad[2, 2] = np.nan, np.inf
        with pytest.raises(ValueError, match=_param(param, owner, "finite (no NaN or inf)", "'2 non-finite values'")):
            call(bad)
        with pytest.raises(ValueError, match=_param(param, owner, "non-empty", "'0 rows'")):
            call(np.zeros((0, width)))
        assert call(np.zeros((1, width))).shape[0] == 1  # one row is enough


def test_a_callable_metric_and_the_cvxpy_solver_are_accepted_and_used():
    source, target = synthetic_pair(30, 40, seed=9)
    small = dict(n_atoms=6, n_pseudo_inputs=5, gp_max_iter=3, sc_max_iter=2)
    calls = []

    def euclidean(a, b):
        calls.append(1)
        return float(np.sqrt(((a - b) ** 2).sum()))

    by_callable = _fit(source, target, metric=euclidean, **small)
    assert len(calls) > 0
    np.testing.assert_array_equal(by_callable.pairs_, _fit(source, target, **small).pairs_)
    # the interior-point solver solves every sample of Eq. 8 (no duality-gap stragglers)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi = InterTaskMapping(projection_solver="cvxpy", random_state=0, verbose=0, **small).fit(source, target)
    assert chi.converged_["alg3_projection"] is True
    texts = [str(w.message) for w in caught if issubclass(w.category, ConvergenceWarning)]
    assert len(texts) == 1 and "Alg. 3" not in texts[0]


def test_transfer_warns_for_samples_of_another_env_at_the_callers_line(fitted):
    source, target, _ = fitted
    src, tgt = _with_env_id(source, "Src-v0"), _with_env_id(target, "Tgt-v0")
    chi = _fit(src, tgt, n_atoms=6, n_pseudo_inputs=5, gp_max_iter=3, sc_max_iter=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi.transfer(_with_env_id(source[:5], "Other-v0"), target_pool=_with_env_id(target, "Pool-v0"))
    assert [(str(w.message), w.category, w.filename) for w in caught] == [
        ("InterTaskMapping.transfer: target_pool come from 'Pool-v0', the fit's target samples from 'Tgt-v0'; fine "
         "if intended (same action values and widths), a mistake otherwise.", UserWarning, __file__),
        ("InterTaskMapping.transfer: source_transitions come from 'Other-v0', the fit's source samples from "
         "'Src-v0'; fine if intended (same action values and widths), a mistake otherwise.", UserWarning, __file__),
    ]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi.transfer(src[:5], target_pool=tgt)  # same envs: silent
        chi.transfer(source[:5], target_pool=target)  # env unknown: silent
    assert caught == []


def test_transfer_keyword_rules_are_checked_before_anything_else(fitted):
    """The mode rules of the keyword options come first (also without an env), naming transfer."""
    source, _, chi = fitted
    owner = "InterTaskMapping.transfer"
    with pytest.raises(ValueError, match=_param("k_nearest", owner,
                                                "left at its default when mode='simulate' (no pool look-up)", "2")):
        chi.transfer(source, mode="simulate", k_nearest=2)
    with pytest.raises(ValueError, match=_param("replace", owner,
                                                "left at its default when mode='simulate' (no pool look-up)",
                                                "False")):
        chi.transfer(source, mode="simulate", replace=False)
    with pytest.raises(ValueError, match=_param("actions", owner,
                                                "'decoded' when mode='nearest' (a pool sample has one action)",
                                                "'all'")):
        chi.transfer(source, actions="all")
