"""Tests of uavsurv_envs.analysis: Eq. 4.1 and the required-observation counts of section 5.2.2.

Hand computations use natural logarithms; with p = 0.9, q = 0.2:
log(p/q) = log 4.5 = 1.504077, log((1-q)/(1-p)) = log 8 = 2.079442,
D(p||q) = 0.9 log 4.5 + 0.1 log 0.125 = 1.353670 - 0.207944 = 1.145725,
D(q||p) = 0.8 log 8 + 0.2 log(2/9) = 1.663553 - 0.300815 = 1.362738.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from uavsurv_envs.analysis import (
    bayes_update,
    mean_observations_empty,
    mean_observations_target,
    min_observations_empty,
    min_observations_target,
)

COUNTS = [
    min_observations_target,
    mean_observations_target,
    min_observations_empty,
    mean_observations_empty,
]


def iterate(prior: float, observation: int, m: int, p: float, q: float) -> float:
    """P after ``m`` identical observations, by repeated Eq. 4.1."""
    for _ in range(m):
        prior = bayes_update(prior, observation, p, q)
    return prior


def mean_mix_probability(m: float, p: float, q: float, prior: float, frac_pos: float) -> float:
    """Eq. 5.6 with ``m * frac_pos`` positive and ``m * (1 - frac_pos)`` negative observations,
    evaluated in log space (real exponents, no underflow)."""
    pos, neg = m * frac_pos, m * (1.0 - frac_pos)
    with np.errstate(divide="ignore"):
        log_target = pos * np.log(p) + neg * np.log1p(-p) + math.log(prior)
        log_empty = pos * np.log(q) + neg * np.log1p(-q) + math.log1p(-prior)
    return float(np.exp(log_target - np.logaddexp(log_target, log_empty)))


# --- Eq. 4.1 by hand -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("prior", "obs", "p", "q", "expected"),
    [
        (0.5, 1, 0.9, 0.2, 0.45 / 0.55),  # 0.45 / (0.45 + 0.10) = 0.818182
        (0.5, 0, 0.9, 0.2, 0.05 / 0.45),  # 0.05 / (0.05 + 0.40) = 0.111111
        (0.3, 1, 0.9, 0.2, 0.27 / 0.41),  # 0.9*0.3 / (0.27 + 0.2*0.7) = 0.658537
        (0.3, 0, 0.9, 0.2, 0.03 / 0.59),  # 0.1*0.3 / (0.03 + 0.8*0.7) = 0.050847
        (0.7, 0, 0.9, 0.2, 0.07 / 0.31),  # 0.1*0.7 / (0.07 + 0.8*0.3) = 0.225806
        (0.6, 1, 0.75, 0.25, 0.45 / 0.55),  # 0.75*0.6 / (0.45 + 0.25*0.4) = 0.818182
        (0.2, 1, 1.0, 0.0, 1.0),  # perfect sensor: a positive observation is certain
        (0.2, 0, 1.0, 0.3, 0.0),  # p = 1: a negative observation is certain
        (0.0, 1, 0.9, 0.0, 0.0),  # impossible observation (0/0): certainty stays
        (1.0, 0, 1.0, 0.2, 1.0),  # likewise
    ],
)
def test_bayes_update_by_hand(prior, obs, p, q, expected):
    got = bayes_update(prior, obs, p, q)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_bayes_update_vectorised_matches_scalars():
    prior = np.array([[0.5, 0.3, 0.7], [0.0, 1.0, 0.9]])  # (2, 3), non-square
    obs = np.array([[1, 0, 0], [1, 0, True]])
    out = bayes_update(prior, obs, 0.9, 0.2)
    assert out.shape == (2, 3)
    assert out.dtype == np.float64
    for idx in np.ndindex(prior.shape):
        assert out[idx] == bayes_update(float(prior[idx]), int(obs[idx]), 0.9, 0.2)


def test_bayes_update_broadcasts_sensor_arrays():
    out = bayes_update(0.5, 1, np.array([0.9, 0.75]), np.array([0.2, 0.25]))
    np.testing.assert_allclose(out, [0.45 / 0.55, 0.75])


@settings(max_examples=200, deadline=None)
@given(
    prior=st.floats(0.0, 1.0),
    p=st.floats(0.5, 1.0, exclude_min=True),
    q=st.floats(0.0, 0.5, exclude_max=True),
)
def test_bayes_update_properties(prior, p, q):
    pos = bayes_update(prior, 1, p, q)
    neg = bayes_update(prior, 0, p, q)
    for value in (pos, neg):
        assert math.isfinite(value)
        assert 0.0 <= value <= 1.0
    # An informative sensor (p > q): a positive observation never lowers P below a negative one,
    # and the update moves P up (down) after a positive (negative) observation.
    assert pos >= neg
    assert pos >= prior - 1e-15
    assert neg <= prior + 1e-15


# --- the counts by hand --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("func", "p", "q", "theta", "prior", "expected"),
    [
        # log(0.01/0.99) / log(0.2/0.9) = -4.595120 / -1.504077 = 3.0551 -> 4
        (min_observations_target, 0.9, 0.2, 0.99, 0.5, 4),
        # prior 0.3: (log 99 + log(7/3)) / log 4.5 = (4.595120 + 0.847298) / 1.504077 = 3.6185 -> 4
        (min_observations_target, 0.9, 0.2, 0.99, 0.3, 4),
        # prior 0.8: (4.595120 - log 4) / 1.504077 = 3.208825 / 1.504077 = 2.1334 -> 3
        (min_observations_target, 0.9, 0.2, 0.99, 0.8, 3),
        # -4.595120 / -(1.145725) = 4.0106 -> 5   (Eq. 5.8: both terms negative)
        (mean_observations_target, 0.9, 0.2, 0.99, 0.5, 5),
        # prior 0.8: 3.208825 / 1.145725 = 2.8007 -> 3
        (mean_observations_target, 0.9, 0.2, 0.99, 0.8, 3),
        # theta- = 0.01: log 99 / log 8 = 4.595120 / 2.079442 = 2.2098 -> 3
        # (2 negatives: P = 1/65 = 0.0154 >= 0.01; 3 negatives: P = 0.00195)
        (min_observations_empty, 0.9, 0.2, 0.01, 0.5, 3),
        # 4.595120 / 1.362738 = 3.3720 -> 4
        (mean_observations_empty, 0.9, 0.2, 0.01, 0.5, 4),
        # prior 0.3, theta- = 0.05: log(0.3*0.95/(0.05*0.7)) = log 8.142857 = 2.097141;
        # / 2.079442 = 1.0085 -> 2 ; / 1.362738 = 1.5389 -> 2
        (min_observations_empty, 0.9, 0.2, 0.05, 0.3, 2),
        (mean_observations_empty, 0.9, 0.2, 0.05, 0.3, 2),
        # p = 0.75, q = 0.25, theta+ = 0.95: log 19 / log 3 = 2.944439 / 1.098612 = 2.680 -> 3;
        # D = 0.5 log 3 = 0.549306 -> 5.360 -> 6
        (min_observations_target, 0.75, 0.25, 0.95, 0.5, 3),
        (mean_observations_target, 0.75, 0.25, 0.95, 0.5, 6),
    ],
)
def test_counts_by_hand(func, p, q, theta, prior, expected):
    got = func(p, q, theta, prior=prior)
    assert isinstance(got, int)
    assert got == expected


@pytest.mark.parametrize(
    ("func", "p", "q", "theta", "expected"),
    [
        # Quotients that are mathematically integers must not be rounded up by float noise.
        (min_observations_target, 0.9, 0.1, 0.9, 1),  # log 9 / log 9 = 1
        (min_observations_target, 0.8, 0.2, 16 / 17, 2),  # odds 16 = 4^2
        (min_observations_target, 0.9, 0.1, 729 / 730, 3),  # odds 729 = 9^3
        # Strict "<" for empty cells: P = 1/9 after one negative is *on* theta- = 1/9, not below.
        (min_observations_empty, 0.9, 0.2, 1 / 9, 2),  # log 8 / log 8 = 1 -> 2
        (min_observations_empty, 0.8, 0.2, 1 / 17, 3),  # log 16 / log 4 = 2 -> 3
    ],
)
def test_counts_on_integer_quotients(func, p, q, theta, expected):
    assert func(p, q, theta) == expected


def test_thesis_theta_minus_values():
    # Section 5.4.2: theta- = 0.5 means one observation decides; theta- = 0.1111 "corresponds to
    # two negative observations". log(0.8889/0.1111) / log 8 = 2.079555 / 2.079442 = 1.00005 -> 2
    # (0.1111 is just below P = 1/9 = 0.11111 after one negative observation, so one is not
    # enough). The mean count, 2.079555 / 1.362738 = 1.526, is also 2.
    assert min_observations_empty(0.9, 0.2, 0.1111) == 2
    assert mean_observations_empty(0.9, 0.2, 0.1111) == 2
    assert iterate(0.5, 0, 1, 0.9, 0.2) >= 0.1111
    assert iterate(0.5, 0, 2, 0.9, 0.2) < 0.1111
    # theta- = prior = 0.5: P < 0.5 needs one (negative) observation.
    assert min_observations_empty(0.9, 0.2, 0.5) == 1
    assert mean_observations_empty(0.9, 0.2, 0.5) == 1


def test_threshold_already_satisfied_gives_zero():
    assert min_observations_target(0.9, 0.2, 0.99, prior=0.995) == 0
    assert mean_observations_target(0.9, 0.2, 0.99, prior=0.99) == 0  # >= : on it counts
    assert min_observations_empty(0.9, 0.2, 0.1111, prior=0.05) == 0
    assert mean_observations_empty(0.9, 0.2, 0.1111, prior=0.05) == 0


def test_perfect_sensor():
    # q = 0: one positive observation gives P = 1 (log(p/q) infinite).
    assert min_observations_target(0.9, 0.0, 0.99) == 1
    assert mean_observations_target(0.9, 0.0, 0.99) == 1
    assert iterate(0.5, 1, 1, 0.9, 0.0) == 1.0
    # p = 1: one negative observation gives P = 0.
    assert min_observations_empty(1.0, 0.2, 0.01) == 1
    assert mean_observations_empty(1.0, 0.2, 0.01) == 1
    assert iterate(0.5, 0, 1, 1.0, 0.2) == 0.0
    # p = 1 keeps the target counts finite: log 99 / log 5 = 2.855 -> 3; D(1||0.2) = log 5 -> 3.
    assert min_observations_target(1.0, 0.2, 0.99) == 3
    assert mean_observations_target(1.0, 0.2, 0.99) == 3
    # q = 0: D(0||0.9) = log 10 = 2.302585; log 99 / 2.302585 = 1.996 -> 2.
    assert mean_observations_empty(0.9, 0.0, 0.01) == 2


def test_counts_vectorised():
    prior = np.array([[0.5, 0.3], [0.8, 0.995], [0.6, 0.9]])  # (3, 2)
    for func, theta in zip(COUNTS, (0.99, 0.99, 0.1111, 0.1111), strict=True):
        out = func(0.9, 0.2, theta, prior=prior)
        assert out.shape == (3, 2)
        assert out.dtype == np.int64
        for idx in np.ndindex(prior.shape):
            assert out[idx] == func(0.9, 0.2, theta, prior=float(prior[idx]))
    # log 99 / log(0.9/q): q = 0 -> 1 (perfect), 0.1 -> 4.595/2.197 = 2.09 -> 3,
    # 0.2 -> 3.06 -> 4, 0.3 -> 4.595/1.099 = 4.18 -> 5
    q = np.array([0.0, 0.1, 0.2, 0.3])  # quotients 0.06 or more from an integer: exact anywhere
    np.testing.assert_array_equal(min_observations_target(0.9, q, 0.99), [1, 3, 4, 5])


# --- cross-checks by iterating Eq. 4.1 -----------------------------------------------------

sensor = {
    "p": st.floats(0.55, 1.0),
    "q": st.floats(0.0, 0.45),
    "prior": st.floats(0.05, 0.95),
}


def _log_odds(x: float) -> float:
    return math.log(x) - math.log1p(-x)


@settings(max_examples=150, deadline=None)
@given(theta=st.floats(0.5, 0.999), **sensor)
def test_min_target_matches_iteration(p, q, theta, prior):
    assume(theta > prior + 1e-3)
    if q > 0:  # keep clear of exact-boundary cases, where the tolerance decides
        x = (_log_odds(theta) - _log_odds(prior)) / math.log(p / q)
        assume(abs(x - round(x)) > 1e-6)
    m = min_observations_target(p, q, theta, prior=prior)
    assert m >= 1
    assert iterate(prior, 1, m, p, q) >= theta
    assert iterate(prior, 1, m - 1, p, q) < theta


@settings(max_examples=150, deadline=None)
@given(theta=st.floats(0.001, 0.5), **sensor)
def test_min_empty_matches_iteration(p, q, theta, prior):
    assume(theta < prior - 1e-3)
    if p < 1:
        x = (_log_odds(prior) - _log_odds(theta)) / math.log((1 - q) / (1 - p))
        assume(abs(x - round(x)) > 1e-6)
    m = min_observations_empty(p, q, theta, prior=prior)
    assert m >= 1
    assert iterate(prior, 0, m, p, q) < theta
    assert iterate(prior, 0, m - 1, p, q) >= theta


mixed = dict(p=st.floats(0.55, 0.999), q=st.floats(0.001, 0.45), prior=st.floats(0.05, 0.95))


@settings(max_examples=150, deadline=None)
@given(theta=st.floats(0.5, 0.999), **mixed)
def test_mean_target_matches_eq_5_6(p, q, theta, prior):
    assume(theta > prior + 1e-3)
    m = mean_observations_target(p, q, theta, prior=prior)
    lo, hi = mean_mix_probability(m - 1, p, q, prior, p), mean_mix_probability(m, p, q, prior, p)
    assume(hi == 1.0 or abs(_log_odds(hi) - _log_odds(theta)) > 1e-6)
    assert hi >= theta
    assert lo < theta
    # Mixed outcomes never beat all-positive ones.
    assert m >= min_observations_target(p, q, theta, prior=prior)


@settings(max_examples=150, deadline=None)
@given(theta=st.floats(0.001, 0.5), **mixed)
def test_mean_empty_matches_eq_5_6(p, q, theta, prior):
    assume(theta < prior - 1e-3)
    m = mean_observations_empty(p, q, theta, prior=prior)
    lo, hi = mean_mix_probability(m - 1, p, q, prior, q), mean_mix_probability(m, p, q, prior, q)
    assume(abs(_log_odds(lo) - _log_odds(theta)) > 1e-6)
    assert hi < theta
    assert lo >= theta
    assert m >= min_observations_empty(p, q, theta, prior=prior)


def test_default_example_by_iteration():
    # The 4 of the first hand-computed case: P after 3 positives = 91.125/92.125 = 0.98915 < 0.99,
    # after 4 positives = 410.06/411.06 = 0.99757 >= 0.99.
    assert iterate(0.5, 1, 3, 0.9, 0.2) == pytest.approx(91.125 / 92.125)
    assert iterate(0.5, 1, 3, 0.9, 0.2) < 0.99 <= iterate(0.5, 1, 4, 0.9, 0.2)


# --- invalid input -------------------------------------------------------------------------


@pytest.mark.parametrize("func", COUNTS)
@pytest.mark.parametrize(
    ("kwargs", "name", "shown"),
    [
        ({"p": 0.5}, "p", "0.5"),
        ({"p": 1.2}, "p", "1.2"),
        ({"q": 0.5}, "q", "0.5"),
        ({"q": -0.1}, "q", "-0.1"),
        ({"theta": 0.0}, "theta", "0.0"),
        ({"theta": 1.0}, "theta", "1.0"),
        ({"prior": 0.0}, "prior", "0.0"),
        ({"prior": 1.0}, "prior", "1.0"),
        ({"prior": float("nan")}, "prior", "NaN"),
        ({"prior": np.array([0.5, 1.5])}, "prior", "1.5"),
        ({"p": "high"}, "p", "high"),
    ],
)
def test_counts_reject_invalid(func, kwargs, name, shown):
    args = {"p": 0.9, "q": 0.2, "theta": 0.5, "prior": 0.5} | kwargs
    with pytest.raises(ValueError, match=name) as info:
        func(args["p"], args["q"], args["theta"], prior=args["prior"])
    assert shown in str(info.value)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((1.5, 1, 0.9, 0.2), "prior"),
        ((-0.1, 1, 0.9, 0.2), "prior"),
        ((np.array([0.5, np.nan]), 1, 0.9, 0.2), "prior"),
        ((0.5, 2, 0.9, 0.2), "observation"),
        ((0.5, np.array([0, 1, 0.5]), 0.9, 0.2), "observation"),
        ((0.5, 1, 0.4, 0.2), "p"),
        ((0.5, 1, 0.9, 0.6), "q"),
    ],
)
def test_bayes_update_rejects_invalid(args, name):
    with pytest.raises(ValueError, match=name):
        bayes_update(*args)
