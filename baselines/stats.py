"""Summary statistics of episode results: means with Student-t confidence intervals.

One implementation for every table of the project (the evaluation, the reproduction, the
observation env's summaries), on SciPy's Student-t quantiles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["mean_ci", "percent_gain", "proportion_ci", "t_quantile"]

Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""


def t_quantile(df: int, confidence: float = 0.95) -> float:
    """Two-sided ``confidence`` quantile of Student's t with ``df`` degrees of freedom
    (``scipy.stats.t.ppf((1 + confidence) / 2, df)``; 12.706 for df = 1, 2.040 for df = 31).

    Raises:
        ValueError: ``df < 1`` or ``confidence`` outside (0, 1).
    """
    from scipy import stats

    if isinstance(df, bool) or not isinstance(df, (int, np.integer)) or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(stats.t.ppf(0.5 + confidence / 2.0, int(df)))


def mean_ci(values: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    """Mean, sample standard deviation and 95 % CI half-width of the mean (Student t);
    the last two are NaN for fewer than two values."""
    values = np.asarray(values, dtype=np.float64)
    n = values.size
    if n == 0:
        raise ValueError("values must not be empty")
    mean = float(values.mean())
    if n < 2:
        return mean, math.nan, math.nan
    std = float(values.std(ddof=1))
    return mean, std, t_quantile(n - 1) * std / math.sqrt(n)


def proportion_ci(rate: float, n: int) -> float:
    """95 % half-width of a proportion by the normal approximation (Wald)."""
    return Z95 * math.sqrt(rate * (1.0 - rate) / n)


def percent_gain(reference_time: float, time_: float) -> float:
    """Percent gain in search time over a reference, ``((T_ref - T) / T_ref) * 100`` (Table 4.2)."""
    if not reference_time > 0:
        return math.nan
    return (reference_time - time_) / reference_time * 100.0
