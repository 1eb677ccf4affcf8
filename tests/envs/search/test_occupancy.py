"""Eq. 4.1 (Bayes update) in log-odds form, checked against hand-computed values."""

import numpy as np
import pytest

from uavsurv_envs.search.occupancy import (
    LOGODDS_CAP,
    bayes_update_logodds,
    log_likelihood_ratios,
    logodds_from_prob,
    prob_from_logodds,
    threshold_logodds,
)


def update(prior, obs, p, q):
    lp, ln = log_likelihood_ratios(p, q)
    return float(prob_from_logodds(bayes_update_logodds(logodds_from_prob(prior), obs, lp, ln)))


@pytest.mark.parametrize(
    ("prior", "obs", "p", "q", "expected"),
    [
        # 0.9*0.5 / (0.9*0.5 + 0.2*0.5) = 0.45 / 0.55
        (0.5, 1, 0.9, 0.2, 0.45 / 0.55),
        # 0.1*0.5 / (0.1*0.5 + 0.8*0.5) = 0.05 / 0.45 = 1/9
        (0.5, 0, 0.9, 0.2, 1.0 / 9.0),
        # 0.9*0.3 / (0.9*0.3 + 0.2*0.7) = 0.27 / 0.41
        (0.3, 1, 0.9, 0.2, 0.27 / 0.41),
        # 0.1*0.3 / (0.1*0.3 + 0.8*0.7) = 0.03 / 0.59
        (0.3, 0, 0.9, 0.2, 0.03 / 0.59),
        # 0.7*0.8 / (0.7*0.8 + 0.4*0.2) = 0.56 / 0.64
        (0.8, 1, 0.7, 0.4, 0.56 / 0.64),
    ],
)
def test_eq_4_1_hand_values(prior, obs, p, q, expected):
    assert update(prior, obs, p, q) == pytest.approx(expected, rel=1e-12)


def test_sequence_matches_probability_space_iteration():
    rng = np.random.default_rng(3)
    p, q = 0.85, 0.15
    obs = rng.integers(0, 2, size=60)
    prob = 0.5
    lp, ln = log_likelihood_ratios(p, q)
    lo = 0.0
    for o in obs:
        prob = (
            p * prob / (p * prob + q * (1 - prob))
            if o
            else (1 - p) * prob / ((1 - p) * prob + (1 - q) * (1 - prob))
        )
        lo = bayes_update_logodds(lo, o, lp, ln)
        assert float(prob_from_logodds(lo)) == pytest.approx(prob, rel=1e-9, abs=1e-300)


def test_perfect_sensor_saturates_without_nan():
    lp, ln = log_likelihood_ratios(1.0, 0.0)
    assert lp == LOGODDS_CAP and ln == -LOGODDS_CAP
    lo = bayes_update_logodds(0.0, 0, lp, ln)
    # exact in any libm: exp(-1000) is far below the smallest subnormal, so it rounds to 0
    assert float(prob_from_logodds(lo)) == 0.0
    # another positive can never make NaN
    lo = bayes_update_logodds(lo, 1, lp, ln)
    assert np.isfinite(lo) and 0.0 <= float(prob_from_logodds(lo)) <= 1.0


def test_many_observations_stay_finite():
    lp, ln = log_likelihood_ratios(0.9, 0.2)
    lo = np.zeros(3)
    for _ in range(5000):
        lo = bayes_update_logodds(lo, np.array([1, 0, 1]), lp, ln)
    prob = prob_from_logodds(lo)
    assert np.all(np.isfinite(prob)) and prob[0] == 1.0 and prob[1] == 0.0


def test_prob_logodds_round_trip_and_extremes():
    probs = np.array([1e-12, 0.1, 0.5, 0.9, 1 - 1e-12])
    assert np.allclose(prob_from_logodds(logodds_from_prob(probs)), probs, rtol=1e-9)
    assert prob_from_logodds(np.array([-1e6, 1e6])).tolist() == [0.0, 1.0]


def test_threshold_logodds():
    # log(0.5) and log1p(-0.5) are both -ln 2, which lies 0.21 ULP from its double: any libm
    # or SIMD log within 0.29 ULP before rounding (all of them) gives both the same double
    assert threshold_logodds(0.5) == 0.0
    assert threshold_logodds(0.99) == pytest.approx(np.log(99.0))


def test_the_forms_of_eq_4_1_agree():
    # probability form, log-odds form and the k-reading posterior are one equation
    from uavsurv_envs.search import occupancy as occ

    rng = np.random.default_rng(0)
    prior = rng.uniform(0.01, 0.99, 200)
    obs = rng.random(200) < 0.5
    p, q = 0.9, 0.2
    prob = occ.bayes_update(prior, obs, p, q)
    l_pos, l_neg = occ.log_likelihood_ratios(p, q)
    lo = occ.bayes_update_logodds(occ.logodds_from_prob(prior), obs, l_pos, l_neg)
    np.testing.assert_allclose(occ.prob_from_logodds(lo), prob, rtol=1e-12)
    # hand value: 0.5 -> positive -> 0.9 / 1.1
    assert occ.bayes_update(0.5, True, p, q) == pytest.approx(0.9 / 1.1)
    # two positives and a negative in one go equal three single updates
    post, evidence = occ.bayes_posterior(0.3, p * p * (1 - p), q * q * (1 - q))
    one = occ.bayes_update(occ.bayes_update(occ.bayes_update(0.3, True, p, q), True, p, q),
                           False, p, q)  # fmt: skip
    assert float(post) == pytest.approx(float(one), rel=1e-12)
    assert float(evidence) == pytest.approx(0.3 * 0.081 + 0.7 * 0.032)
