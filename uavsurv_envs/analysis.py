"""Closed-form results of thesis section 5.2.2: the number of observations needed in a cell.

A cell's occupancy probability ``P`` is updated by Bayes' rule (Eq. 4.1, :func:`bayes_update`)
after each binary observation of a sensor with detection probability ``p`` and false-alarm
probability ``q``. In log-odds ``l = log(P / (1 - P))`` the update is an addition:

* positive observation: ``l += a``, ``a = log(p / q) > 0``;
* negative observation: ``l += b``, ``b = log((1 - p) / (1 - q)) < 0``.

From this follow the four counts of section 5.2.2 (``l0`` is the log-odds of the prior,
``l+`` and ``l-`` those of ``theta_plus`` and ``theta_minus``):

=================================  =========  ====================================  ==========
function                           thesis     quotient ``x`` counted                condition
=================================  =========  ====================================  ==========
:func:`min_observations_target`    Eq. 5.3/4  ``(l+ - l0) / a``                     ``>=``
:func:`mean_observations_target`   Eq. 5.7/8  ``(l+ - l0) / D(p||q)``               ``>=``
:func:`min_observations_empty`     Eq. 5.9    ``(l0 - l-) / -b``                    ``<``
:func:`mean_observations_empty`    Eq. 5.10   ``(l0 - l-) / D(q||p)``               ``<``
=================================  =========  ====================================  ==========

where ``D(p||q) = p log(p/q) + (1-p) log((1-p)/(1-q))`` is the expected log-odds gain of one
observation of a target cell and ``D(q||p) = q log(q/p) + (1-q) log((1-q)/(1-p))`` the expected
log-odds loss of one observation of an empty cell (the Kullback-Leibler divergences of the two
observation distributions; both are > 0 for an informative sensor).

*Minimum* counts (subscript sigma) assume every observation agrees with the truth (all positive
in a target cell, Eq. 5.2; all negative in an empty cell, Eq. 5.5). *Mean* counts (subscript mu)
assume the average mix of outcomes, ``m p`` positive and ``m (1 - p)`` negative observations in a
target cell (Eq. 5.6), ``m q`` and ``m (1 - q)`` in an empty cell; they are the thesis's
deterministic approximation, not the expected stopping time of the sequential test (which is
larger because the last observation overshoots the threshold).

Sign conventions, checked against the derivation: Eq. 5.4 and 5.8 as printed divide two negative
numbers; Eq. 5.9 and 5.10 as printed divide two positive numbers (``theta_minus < prior``), once
the ``P^m`` of Eq. 5.9 is read as ``theta_minus``. All four counts are therefore positive and are
computed here from the positive forms in the table above.

Thresholds, as in the thesis: a cell is a target cell when ``P >= theta_plus`` (section 3.2.2,
Eq. 3.9) and empty when ``P < theta_minus`` (strict, section 3.2.2). The counts are the smallest
integer ``m`` that satisfies the condition:

* target (``>=``): ``m = ceil(x)``; a quotient that is mathematically an integer counts as
  reached, so ``p = 0.9, q = 0.1, theta_plus = 0.9`` gives exactly 1.
* empty (``<``): ``m = floor(x) + 1``; a quotient that is mathematically an integer is *on* the
  threshold, which is not below it, so one more observation is needed. With ``p = 0.9, q = 0.2``
  one negative observation gives ``P = 1/9 = 0.1111...``; the thesis's ``theta_minus = 0.1111``
  is just below it, so two negative observations are needed, as section 5.4.2 says.

Rounding noise is absorbed by a tolerance of :data:`COUNT_TOL` in log-odds (the same value the
environment uses for its ``P >= theta_plus`` test), so a value within ``1e-9`` of a threshold in
log-odds counts as *on* it. If the prior already satisfies the condition (``prior >= theta_plus``
or ``prior < theta_minus``) the count is 0 rather than an error, so that the counts can be taken
with a visited cell's current ``P`` as the prior (CDI, Alg. 3, line 11); ``theta_minus == prior``
is allowed too (the thesis's ``theta_minus = 0.5`` on an unvisited cell: one observation).

Perfect sensors: with ``q = 0`` a single positive observation gives ``P = 1`` (``a`` is infinite),
so both target counts are 1; with ``p = 1`` a single negative observation gives ``P = 0`` (``b``
is infinite), so both empty counts are 1 (``D(q||p)`` is infinite). ``0 * log 0`` is taken as 0
in the divergences.

All functions broadcast over numpy arrays in every argument: scalars in, a Python ``float`` or
``int`` out; arrays in, a float64 or int64 array out.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs._core.validation import check_float
from uavsurv_envs.search import occupancy

__all__ = [
    "COUNTS",
    "COUNT_TOL",
    "bayes_update",
    "cell_counts",
    "cell_sensors",
    "mean_observations_empty",
    "mean_observations_target",
    "min_observations_empty",
    "min_observations_target",
]

COUNT_TOL = 1.0e-9
"""Tolerance in log-odds for deciding that a threshold is reached (see the module docstring)."""

ArrayOrFloat = np.ndarray | float
ArrayOrInt = np.ndarray | int


def _check_real(
    name: str,
    value: Any,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> np.ndarray:
    """Validate a real scalar or array within bounds; return it as a float64 array."""
    if np.ndim(value) == 0 and not isinstance(value, np.ndarray):
        return np.asarray(
            check_float(name, value, low, high, low_open=low_open, high_open=high_open)
        )
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a real number or an array of them, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    bad_low = ~(arr > low) if low_open else ~(arr >= low)
    bad_high = ~(arr < high) if high_open else ~(arr <= high)
    bad = np.flatnonzero(bad_low | bad_high)
    if bad.size:
        i = int(bad[0])
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise ValueError(
            f"{name} must lie in {interval}, got {arr.flat[i]!r} at index "
            f"{np.unravel_index(i, arr.shape)}"
        )
    return arr


def _check_sensor(p: Any, q: Any) -> tuple[np.ndarray, np.ndarray]:
    """Informative sensor (section 4.2): ``0.5 < p <= 1`` and ``0 <= q < 0.5``."""
    return (
        _check_real("p", p, 0.5, 1.0, low_open=True),
        _check_real("q", q, 0.0, 0.5, high_open=True),
    )


def _is_scalar(*values: Any) -> bool:
    return all(np.ndim(v) == 0 and not isinstance(v, np.ndarray) for v in values)


def _count_args(p: Any, q: Any, theta_name: str, theta: Any, prior: Any) -> tuple[Any, ...]:
    """The checked arguments of the observation counts and what the counts read:
    ``(scalar, p, q, gap, a, b)``, with ``gap = l(theta) - l(prior)`` the log-odds from the
    prior to the threshold and ``(a, b)`` the log-likelihood ratios (:func:`_log_ratios`)."""
    scalar = _is_scalar(p, q, theta, prior)
    p, q = _check_sensor(p, q)
    theta = _check_real(theta_name, theta, 0.0, 1.0, low_open=True, high_open=True)
    prior = _check_real("prior", prior, 0.0, 1.0, low_open=True, high_open=True)
    gap = occupancy.logodds_from_prob(theta) - occupancy.logodds_from_prob(prior)
    return (scalar, p, q, gap, *_log_ratios(p, q))


def _log_ratios(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a = log(p/q)`` (+inf if q = 0) and ``b = log((1-p)/(1-q))`` (-inf if p = 1): Eq. 4.1's
    log-likelihood ratios (:func:`~uavsurv_envs.search.occupancy.log_likelihood_ratios`) without
    the maps' saturation. A finite ratio of float64 probabilities stays below 745 in magnitude
    (the log of the smallest float64), so the saturated ones are exactly the infinite ones."""
    a, b = occupancy.log_likelihood_ratios(p, q)  # a > 0 > b; saturated at +cap, -cap
    cap = occupancy.LOGODDS_CAP
    return np.where(a >= cap, np.inf, a), np.where(b <= -cap, -np.inf, b)


def _count_reached(excess: np.ndarray, step: np.ndarray, satisfied: np.ndarray) -> np.ndarray:
    """Smallest ``m`` with ``m * step >= excess`` (``>=`` thresholds); 0 where ``satisfied``."""
    with np.errstate(invalid="ignore"):
        m = np.ceil((excess - COUNT_TOL) / step)
    return np.where(satisfied, 0, np.maximum(m, 1)).astype(np.int64)


def _count_below(excess: np.ndarray, step: np.ndarray, satisfied: np.ndarray) -> np.ndarray:
    """Smallest ``m`` with ``m * step > excess`` (``<`` thresholds); 0 where ``satisfied``."""
    with np.errstate(invalid="ignore"):
        m = np.floor((excess + COUNT_TOL) / step) + 1
    return np.where(satisfied, 0, np.maximum(m, 1)).astype(np.int64)


def _result(counts: np.ndarray, scalar: bool) -> ArrayOrInt:
    return int(counts) if scalar else counts


def bayes_update(prior: Any, observation: Any, p: Any, q: Any) -> ArrayOrFloat:
    """Occupancy probability after one observation, Bayes' rule (thesis Eq. 4.1).

    ``P' = p P / (p P + q (1 - P))`` after a positive observation and
    ``P' = (1 - p) P / ((1 - p) P + (1 - q) (1 - P))`` after a negative one. Where the denominator
    is 0 (an observation that is impossible given a certain prior, e.g. ``prior = 0``,
    ``observation = 1``, ``q = 0``) the prior is returned unchanged: certainty stays certainty, as
    the thesis notes after Eq. 4.1.

    Args:
        prior: occupancy probability(ies) before the observation, in [0, 1].
        observation: 1 (positive) or 0 (negative); bool arrays are accepted.
        p: detection probability, 0.5 < p <= 1.
        q: false-alarm probability, 0 <= q < 0.5.

    Returns:
        The updated probability, a ``float`` if all arguments are scalars, else a float64 array
        of the broadcast shape.

    Raises:
        ValueError: if an argument is out of range or ``observation`` is not 0 or 1.
    """
    scalar = _is_scalar(prior, observation, p, q)
    p_arr, q_arr = _check_sensor(p, q)
    prior_arr = _check_real("prior", prior, 0.0, 1.0)
    obs = np.asarray(observation)
    if obs.dtype.kind not in "biuf" or not np.all((obs == 0) | (obs == 1)):
        raise ValueError(f"observation must be 0 or 1 (or an array of them), got {observation!r}")
    post = occupancy.bayes_update(prior_arr, obs.astype(bool), p_arr, q_arr)
    return float(post) if scalar else post.astype(np.float64)


def min_observations_target(p: Any, q: Any, theta_plus: Any, prior: Any = 0.5) -> ArrayOrInt:
    """Minimum number of observations to declare a target cell, m_sigma (thesis Eq. 5.3/5.4).

    The number of consecutive positive observations after which ``P >= theta_plus`` (Eq. 5.2):
    ``m = ceil(log(P0 (1 - theta+) / (theta+ (1 - P0))) / log(q / p))``.

    Args:
        p: detection probability, 0.5 < p <= 1.
        q: false-alarm probability, 0 <= q < 0.5 (``q = 0``: one positive observation suffices).
        theta_plus: declaration threshold, in (0, 1).
        prior: occupancy probability before the observations, in (0, 1); 0.5 = no knowledge.

    Returns:
        The count (``int``, or an int64 array if any argument is an array); 0 if
        ``prior >= theta_plus`` already.

    Raises:
        ValueError: if an argument is out of range.
    """
    scalar, p, q, gap, a, _ = _count_args(p, q, "theta_plus", theta_plus, prior)
    return _result(_count_reached(gap, a, gap <= COUNT_TOL), scalar)


def mean_observations_target(p: Any, q: Any, theta_plus: Any, prior: Any = 0.5) -> ArrayOrInt:
    """Average number of observations to declare a target cell, m_mu (thesis Eq. 5.7/5.8).

    With ``m p`` positive and ``m (1 - p)`` negative observations (Eq. 5.6), ``P >= theta_plus``
    once ``m >= log(P0 (1 - theta+) / (theta+ (1 - P0))) / ((1-p) log((1-q)/(1-p)) + p log(q/p))``.
    Numerator and denominator are both negative; the denominator is ``-D(p||q)``.

    Args:
        p: detection probability, 0.5 < p <= 1.
        q: false-alarm probability, 0 <= q < 0.5 (``q = 0``: the count is 1).
        theta_plus: declaration threshold, in (0, 1).
        prior: occupancy probability before the observations, in (0, 1).

    Returns:
        The count (``int``, or an int64 array); 0 if ``prior >= theta_plus`` already.

    Raises:
        ValueError: if an argument is out of range.
    """
    scalar, p, q, gap, a, b = _count_args(p, q, "theta_plus", theta_plus, prior)
    with np.errstate(invalid="ignore"):
        gain = p * a + np.where(p < 1.0, (1.0 - p) * b, 0.0)  # D(p||q), 0 log 0 = 0
    return _result(_count_reached(gap, gain, gap <= COUNT_TOL), scalar)


def min_observations_empty(p: Any, q: Any, theta_minus: Any, prior: Any = 0.5) -> ArrayOrInt:
    """Minimum number of observations to declare an empty cell, m̄_sigma (thesis Eq. 5.9).

    The number of consecutive negative observations after which ``P < theta_minus`` (Eq. 5.5):
    ``m = floor(log(P0 (1 - theta-) / (theta- (1 - P0))) / log((1 - q) / (1 - p))) + 1``.
    Eq. 5.9 writes the threshold as ``P^m`` and rounds with a ceiling; the strict ``<`` makes a
    quotient that is exactly an integer ``k`` need ``k + 1`` observations (the two agree
    otherwise). Numerator and denominator are both positive.

    Args:
        p: detection probability, 0.5 < p <= 1 (``p = 1``: one negative observation suffices).
        q: false-alarm probability, 0 <= q < 0.5.
        theta_minus: emptiness threshold, in (0, 1).
        prior: occupancy probability before the observations, in (0, 1).

    Returns:
        The count (``int``, or an int64 array); 0 if ``prior < theta_minus`` already. With
        ``theta_minus == prior`` (the thesis's ``theta_minus = 0.5``) it is 1.

    Raises:
        ValueError: if an argument is out of range.
    """
    scalar, p, q, gap, _, b = _count_args(p, q, "theta_minus", theta_minus, prior)
    excess = -gap  # l(prior) - l(theta)
    return _result(_count_below(excess, -b, excess < -COUNT_TOL), scalar)


def mean_observations_empty(p: Any, q: Any, theta_minus: Any, prior: Any = 0.5) -> ArrayOrInt:
    """Average number of observations to declare an empty cell, m̄_mu (thesis Eq. 5.10).

    With ``m q`` positive and ``m (1 - q)`` negative observations, ``P < theta_minus`` once
    ``m > log(P0 (1 - theta-) / (theta- (1 - P0))) / ((1-q) log((1-q)/(1-p)) + q log(q/p))``.
    Numerator and denominator are both positive; the denominator is ``D(q||p)``.

    Args:
        p: detection probability, 0.5 < p <= 1 (``p = 1``: the count is 1).
        q: false-alarm probability, 0 <= q < 0.5.
        theta_minus: emptiness threshold, in (0, 1).
        prior: occupancy probability before the observations, in (0, 1).

    Returns:
        The count (``int``, or an int64 array); 0 if ``prior < theta_minus`` already.

    Raises:
        ValueError: if an argument is out of range.
    """
    scalar, p, q, gap, a, b = _count_args(p, q, "theta_minus", theta_minus, prior)
    excess = -gap  # l(prior) - l(theta)
    with np.errstate(invalid="ignore"):
        loss = -(np.where(q > 0.0, q * a, 0.0) + (1.0 - q) * b)  # D(q||p), 0 log 0 = 0
    return _result(_count_below(excess, loss, excess < -COUNT_TOL), scalar)


COUNTS = {
    "min_target": min_observations_target,
    "mean_target": mean_observations_target,
    "min_empty": min_observations_empty,
    "mean_empty": mean_observations_empty,
}


def cell_sensors(config: Any, uav: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(p, q)``, each an ``(L, W)`` float64 array, of UAV ``uav``'s sensor in every cell of a
    search env's :class:`~uavsurv_envs.search.SearchConfig`: its own ``(p, q)``, and
    ``(occluded_p, occluded_q)`` in the ``occluded_cells``; NaN in cells that cannot be entered
    (outside ``region_mask``, no-fly), where no observation is ever taken."""
    p_uav, q_uav = config.sensors[uav]
    shape = config.grid_shape
    occluded = config.occluded_mask.reshape(shape)
    p = np.where(occluded, config.occluded_p, p_uav).astype(np.float64)
    q = np.where(occluded, config.occluded_q, q_uav).astype(np.float64)
    blocked = ~config.enterable_cells.reshape(shape)
    p[blocked] = np.nan
    q[blocked] = np.nan
    return p, q


def cell_counts(config: Any, kind: str, theta: float, prior: Any = 0.5, uav: int = 0) -> np.ndarray:
    """The count ``kind`` (``"min_target"`` Eq. 5.3/4, ``"mean_target"`` Eq. 5.7/8,
    ``"min_empty"`` Eq. 5.9, ``"mean_empty"`` Eq. 5.10) in every cell of a search env's config,
    with each cell's sensor (:func:`cell_sensors`: occluded cells need more observations):
    an ``(L, W)`` int64 array, -1 in cells that cannot be entered.

    Raises:
        ValueError: unknown ``kind`` or an out-of-range threshold or prior.
    """
    if kind not in COUNTS:
        raise ValueError(f"kind must be one of {sorted(COUNTS)}, got {kind!r}")
    p, q = cell_sensors(config, uav)
    blocked = np.isnan(p)
    counts = COUNTS[kind](np.where(blocked, 0.9, p), np.where(blocked, 0.2, q), theta, prior)
    return np.where(blocked, -1, np.asarray(counts, dtype=np.int64))
