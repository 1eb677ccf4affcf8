"""Occupancy probabilities: the Bayes update of Eq. 4.1, in probability and log-odds form.

This module is the one place where Eq. 4.1 is written: :func:`bayes_posterior` (probability
form, for any likelihoods: one reading, or ``j`` positives among ``k`` readings),
:func:`bayes_update` (one reading), and :func:`bayes_update_logodds` with
:func:`log_likelihood_ratios` (the form the env's maps use). A test checks that the forms
agree.

The search maps are stored as log-odds ``l = log(P / (1 - P))``. Eq. 4.1 then becomes an
addition of the observation's log-likelihood ratio,

* positive observation (O = 1): ``l += log(p / q)``,
* negative observation (O = 0): ``l += log((1 - p) / (1 - q))``,

which is exact and stays finite over any number of observations. A perfect sensor (``p = 1`` or
``q = 0``) makes one of the ratios infinite (P becomes exactly 0 or 1, as the thesis notes after
Eq. 4.1); such ratios, and any sum, are saturated at ``±LOGODDS_CAP``, where the probability is
exactly 0 or 1 in float64, so that no ``inf - inf`` (NaN) can ever arise.
"""

from __future__ import annotations

import numpy as np

LOGODDS_CAP = 1.0e3
"""Saturation of log-odds; ``sigmoid(±1000)`` is exactly 1 or 0 in float64."""

DECLARE_TOL = 1.0e-9
"""Tolerance (in log-odds) for threshold tests such as ``P >= theta_plus``, so that a value that
is mathematically on the threshold (e.g. P = 0.9 after one positive observation with p = 0.9,
q = 0.1) is not missed through rounding."""


def log_likelihood_ratios(
    p: np.ndarray | float, q: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Log-likelihood ratios of a positive and a negative observation (Eq. 4.1 in log-odds).

    Args:
        p: detection probability(ies), in (0.5, 1].
        q: false-alarm probability(ies), in [0, 0.5).

    Returns:
        ``(l_pos, l_neg)`` float64 arrays: ``log(p/q)`` and ``log((1-p)/(1-q))``, saturated at
        ``±LOGODDS_CAP``.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    with np.errstate(divide="ignore"):
        l_pos = np.log(p) - np.log(q)
        l_neg = np.log1p(-p) - np.log1p(-q)
    return (np.clip(l_pos, -LOGODDS_CAP, LOGODDS_CAP), np.clip(l_neg, -LOGODDS_CAP, LOGODDS_CAP))


def prob_from_logodds(logodds: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Occupancy probability ``P = 1 / (1 + exp(-l))``, computed without overflow.

    ``out`` may be a float32 or float64 array of the same shape to write into.
    """
    logodds = np.asarray(logodds, dtype=np.float64)
    e = np.exp(-np.abs(logodds))
    prob = np.where(logodds >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e))
    if out is None:
        return prob
    out[...] = prob
    return out


def logodds_from_prob(prob: np.ndarray | float) -> np.ndarray:
    """Log-odds of a probability, saturated at ``±LOGODDS_CAP`` (P = 0 or 1 allowed)."""
    prob = np.asarray(prob, dtype=np.float64)
    with np.errstate(divide="ignore"):
        lo = np.log(prob) - np.log1p(-prob)
    return np.clip(lo, -LOGODDS_CAP, LOGODDS_CAP)


def log_sigmoid(x: np.ndarray) -> np.ndarray:
    """``log(sigmoid(x)) = -log(1 + exp(-x))``, stable for all finite ``x``."""
    return -np.logaddexp(0.0, -x)


def bayes_update_logodds(
    logodds: np.ndarray, detection: np.ndarray, l_pos: np.ndarray, l_neg: np.ndarray
) -> np.ndarray:
    """Eq. 4.1 in log-odds: add ``l_pos`` where ``detection`` is 1, ``l_neg`` where it is 0.

    All arguments broadcast; the result is saturated at ``±LOGODDS_CAP``.
    """
    step = np.where(np.asarray(detection, dtype=bool), l_pos, l_neg)
    return np.clip(logodds + step, -LOGODDS_CAP, LOGODDS_CAP)


def threshold_logodds(theta: float) -> float:
    """Log-odds of a probability threshold, for tests like ``P >= theta``."""
    return float(logodds_from_prob(theta))


def bayes_posterior(
    prior: np.ndarray | float, like_target: np.ndarray | float, like_empty: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4.1 for readings of likelihood ``P(O | X = 1) = like_target`` and
    ``P(O | X = 0) = like_empty``: ``(posterior, evidence)`` with ``evidence = like_target P +
    like_empty (1 - P)`` and ``posterior = like_target P / evidence``. Where the evidence is 0 (a
    reading impossible under a certain prior) the prior is returned: certainty stays certainty,
    as the thesis notes after Eq. 4.1. All arguments broadcast."""
    prior = np.asarray(prior, dtype=np.float64)
    joint = like_target * prior
    evidence = joint + like_empty * (1.0 - prior)
    posterior = np.where(evidence > 0.0, joint / np.maximum(evidence, 1e-300), prior)
    return posterior, evidence


def bayes_update(
    prior: np.ndarray | float,
    observation: np.ndarray | bool,
    p: np.ndarray | float,
    q: np.ndarray | float,
) -> np.ndarray:
    """Eq. 4.1 for one binary reading: ``P' = p P / (p P + q (1 - P))`` after a positive one,
    ``(1 - p) P / ((1 - p) P + (1 - q) (1 - P))`` after a negative one (arrays broadcast)."""
    positive = np.asarray(observation, dtype=bool)
    like_target = np.where(positive, p, 1.0 - np.asarray(p, dtype=np.float64))
    like_empty = np.where(positive, q, 1.0 - np.asarray(q, dtype=np.float64))
    return bayes_posterior(prior, like_target, like_empty)[0]
