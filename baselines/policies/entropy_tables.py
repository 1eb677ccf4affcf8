"""DCS's information measure: the expected entropy reduction ``g_k(P)`` of ``k`` observations
of a cell (mutual information, Bayes' rule Eq. 4.1 applied ``k`` times), and its memo by
log-odds value for the compiled path (:class:`EntropyTableCache`)."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from uavsurv_envs.search.occupancy import bayes_posterior, prob_from_logodds

__all__ = ["EntropyTableCache", "entropy_reduction_table", "expected_entropy_reduction"]


def _entropy(prob: np.ndarray) -> np.ndarray:
    """Binary Shannon entropy in nats of probabilities in [0, 1], 0 at 0 and 1."""
    other = 1.0 - prob
    return -(prob * np.log(np.maximum(prob, 1e-300)) + other * np.log(np.maximum(other, 1e-300)))


@functools.lru_cache(maxsize=64)
def _outcome_terms(k_max: int, p: float, q: float) -> tuple[np.ndarray, ...]:
    """Per ``(k, j)`` pair, ``j <= k <= k_max``: binomial coefficient, ``P(seq | target)``,
    ``P(seq | empty)`` of one sequence with ``j`` positives in ``k``, and the pair's ``k``."""
    ks, js = zip(*[(k, j) for k in range(k_max + 1) for j in range(k + 1)], strict=True)
    k_arr, j_arr = np.array(ks), np.array(js)
    comb = np.array([math.comb(k, j) for k, j in zip(ks, js, strict=True)], dtype=np.float64)
    like_t = np.power(p, j_arr) * np.power(1.0 - p, k_arr - j_arr)
    like_e = np.power(q, j_arr) * np.power(1.0 - q, k_arr - j_arr)
    return comb, like_t, like_e, k_arr


def entropy_reduction_table(prob: Any, k_max: int, p: float, q: float) -> np.ndarray:
    """Expected entropy reduction ``g_k(P)`` for ``k = 0 .. k_max`` observations (DCS).

    ``g_k(P) = H(P) - sum_j P(j positives in k) H(P | j positives in k)``, Bayes' rule (Eq. 4.1)
    applied ``k`` times: the mutual information between ``k`` observations of a cell by a sensor
    ``(p, q)`` and its occupancy, in nats.

    Args:
        prob: occupancy probabilities, shape ``(n,)`` (or any shape, flattened).
        k_max: largest number of observations, >= 0.
        p: detection probability.
        q: false-alarm probability.

    Returns:
        ``(k_max + 1, n)`` float64 array, row ``k`` is ``g_k``; row 0 is 0.
    """
    prob = np.asarray(prob, dtype=np.float64).ravel()
    comb, like_t, like_e, k_arr = _outcome_terms(int(k_max), p, q)
    post, evidence = bayes_posterior(prob[None, :], like_t[:, None], like_e[:, None])  # (pairs, n)
    terms = comb[:, None] * evidence * _entropy(post)
    starts = np.searchsorted(k_arr, np.arange(int(k_max) + 1))
    expected = np.add.reduceat(terms, starts, axis=0)  # (k_max + 1, n)
    return np.maximum(_entropy(prob)[None, :] - expected, 0.0)


def expected_entropy_reduction(prob: Any, k: Any, p: float, q: float) -> np.ndarray:
    """``g_k(P)`` elementwise for arrays ``prob`` and ``k`` (see :func:`entropy_reduction_table`).

    Returns:
        float64 array of the broadcast shape of ``prob`` and ``k``, >= 0.
    """
    prob, k = np.broadcast_arrays(np.asarray(prob, dtype=np.float64), np.asarray(k, dtype=int))
    table = entropy_reduction_table(prob.ravel(), int(k.max(initial=0)), p, q)
    return table[k.ravel(), np.arange(prob.size)].reshape(prob.shape)


_EMPTY = np.zeros(0)


class EntropyTableCache:
    """:func:`entropy_reduction_table` memoised by log-odds value (the fast DCS path).

    ``g_k(P)`` is a function of each cell's own ``P`` (and ``k``, ``p``, ``q``), and a map holds
    few distinct values (sums of a few sensors' log-likelihood ratios), so each value's column
    is computed once and looked up afterwards. The memo is keyed by the log-odds ``l`` of the
    env's maps (``env.logodds``, no conversion per step); a column is that of
    ``P = prob_from_logodds(l)``, the probability ``env.belief`` returns. The columns equal
    those that :func:`entropy_reduction_table` computes for a whole map, bit for bit: its
    arithmetic (and :func:`~uavsurv_envs.search.occupancy.prob_from_logodds`') is elementwise
    per cell and the reduction runs over the outcomes of one ``k`` at a time, so a column
    depends neither on the other cells in the call nor on ``k_max`` beyond its own rows
    (``tests/baselines/test_fast_planners.py`` checks both).
    """

    max_values = 1 << 16
    """Columns kept per ``(k_max, p, q)`` before the memo starts afresh (a bound on memory)."""

    def __init__(self) -> None:
        self._known: dict[tuple[int, float, float], tuple[np.ndarray, np.ndarray]] = {}

    def lookup(
        self, logodds: np.ndarray, k_max: int, p: float, q: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(columns, index)`` with ``columns[:, index] ==
        entropy_reduction_table(prob_from_logodds(logodds), k_max, p, q)`` bit for bit
        (``columns`` is ``(k_max + 1, K)``, ``index`` int64 of ``logodds``' size)."""
        key = (int(k_max), float(p), float(q))
        values, columns = self.known(k_max, p, q)
        index = np.searchsorted(values, logodds)
        hit = values[np.minimum(index, values.size - 1)] == logodds if values.size else index < 0
        if not hit.all():
            if values.size > self.max_values:
                self._known.clear()
                return self.lookup(logodds, k_max, p, q)
            new = np.unique(logodds[~hit])
            table = entropy_reduction_table(prob_from_logodds(new), k_max, p, q)
            values = np.concatenate([values, new])
            order = np.argsort(values, kind="stable")
            columns = np.concatenate([columns, table], axis=1)[:, order]
            values, columns = values[order], np.ascontiguousarray(columns)
            self._known[key] = (values, columns)
            index = np.searchsorted(values, logodds)
        return columns, index

    def known(self, k_max: int, p: float, q: float) -> tuple[np.ndarray, np.ndarray]:
        """``(values, columns)`` memoised for ``(k_max, p, q)``: the sorted log-odds and their
        ``(k_max + 1, K)`` columns (K = 0 if none yet)."""
        empty = (_EMPTY, np.zeros((int(k_max) + 1, 0)))
        return self._known.get((int(k_max), float(p), float(q)), empty)

    def known_for(self, key: tuple[int, float, float]) -> tuple[np.ndarray, np.ndarray] | None:
        """:meth:`known` for the key ``(k_max, p, q)`` (ints and floats), None if none yet."""
        return self._known.get(key)

    def clear(self) -> None:
        """Forget every memoised column."""
        self._known.clear()
