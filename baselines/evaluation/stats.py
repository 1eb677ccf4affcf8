"""Summary statistics of episode results: means with Student-t confidence intervals, rates
with Wilson score intervals, and the summaries of the two envs' rows.

One implementation for every table of the project (the evaluation, the reproduction, the
observation env's summaries), on SciPy's Student-t and normal quantiles.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "mean_ci",
    "percent_gain",
    "proportion_ci",
    "summarize_observation",
    "summarize_search",
    "t_quantile",
    "wilson_ci",
]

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
    """95 % half-width of a proportion by the normal approximation (Wald); 0 when the rate is
    0 or 1, whatever ``n``: the tables use :func:`wilson_ci` instead (kept for ``error_ci95``)."""
    return Z95 * math.sqrt(rate * (1.0 - rate) / n)


def wilson_ci(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion: ``successes`` of ``n`` trials.

    ``(p + z²/2n ± z·sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)`` with ``p = successes / n`` and ``z``
    the two-sided normal quantile of ``confidence`` (1.96 at 95 %). Unlike the Wald interval it
    is not empty at 0 or ``n`` successes (0 of 100: [0, 0.037]) and stays in [0, 1]; it is
    asymmetric around ``p`` (5 of 100: [0.0215, 0.1118]).

    Returns:
        ``(low, high)``, both in [0, 1].

    Raises:
        ValueError: ``n < 1``, ``successes`` outside ``0..n`` (either not an integer), or
            ``confidence`` outside (0, 1).
    """
    for name, value in (("successes", successes), ("n", n)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..n (0..{n}), got {successes!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if confidence == 0.95:
        z = Z95
    else:
        from scipy import stats

        z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    n, p, z2 = int(n), int(successes) / int(n), z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At 0 or n successes one bound is exactly 0 or 1; rounding must not move it.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def percent_gain(reference_time: float, time_: float) -> float:
    """Percent gain in search time over a reference, ``((T_ref - T) / T_ref) * 100`` (Table 4.2)."""
    if not reference_time > 0:
        return math.nan
    return (reference_time - time_) / reference_time * 100.0


def summarize_search(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary statistics of search-env rows (:func:`run_episode`).

    Returns:
        ``runs``, ``mean_time``, ``std_time``, ``time_ci95`` (Student-t half-width),
        ``median_time``, ``error_rate`` with ``error_ci95`` (the half-width of the normal
        approximation, Wald: 0 when no run errs) and ``error_ci95_low``, ``error_ci95_high``
        (the 95 % Wilson score interval, :func:`wilson_ci`, what the tables print), ``fdr`` with
        ``fdr_ci95``, ``truncated_rate``, ``mean_obs_std``, ``mean_false_declarations``,
        ``mean_missed_targets``; with ``premerge`` rows also ``premerge_mean_time``,
        ``premerge_time_ci95``, ``premerge_error_rate``; with a loss feature (rows with
        ``all_lost``) also ``all_lost_rate`` and ``mean_lost`` (UAVs lost per episode).

    A run in which every UAV was lost never finishes its search: like a truncated run, it
    counts in T with ``max_cycles``.
    """
    if not rows:
        raise ValueError("rows must contain at least one episode")
    times = np.array([r["search_time"] for r in rows], dtype=np.float64)
    losses: dict[str, float] = {}
    if "all_lost" in rows[0]:
        all_lost = np.array([bool(r["all_lost"]) for r in rows])
        times = np.where(all_lost, [float(r["max_cycles"]) for r in rows], times)
        losses = {"all_lost_rate": float(all_lost.mean()),
                  "mean_lost": float(np.mean([r["n_lost"] for r in rows]))}  # fmt: skip
    errors = np.array([bool(r["error"]) for r in rows], dtype=np.float64)
    fdrs = np.array([r["fdr"] for r in rows], dtype=np.float64)
    n = len(rows)
    mean_time, std_time, time_ci = mean_ci(times)
    error_rate = float(errors.mean())
    error_low, error_high = wilson_ci(int(errors.sum()), n)
    fdr, _, fdr_ci = mean_ci(fdrs)
    extra: dict[str, float] = {}
    if "premerge_time" in rows[0]:
        pre = np.array([r["premerge_time"] for r in rows], dtype=np.float64)
        extra["premerge_mean_time"], _, extra["premerge_time_ci95"] = mean_ci(pre)
        extra["premerge_error_rate"] = float(np.mean([bool(r["premerge_error"]) for r in rows]))
    return {
        "runs": n,
        "mean_time": mean_time,
        "std_time": std_time,
        "time_ci95": time_ci,
        "median_time": float(np.median(times)),
        "error_rate": error_rate,
        "error_ci95": proportion_ci(error_rate, n),
        "error_ci95_low": error_low,
        "error_ci95_high": error_high,
        "fdr": fdr,
        "fdr_ci95": fdr_ci,
        "truncated_rate": float(np.mean([bool(r["truncated"]) for r in rows])),
        "mean_obs_std": float(np.mean([r["obs_std"] for r in rows])),
        "mean_false_declarations": float(np.mean([r["false_declarations"] for r in rows])),
        "mean_missed_targets": float(np.mean([r["missed_targets"] for r in rows])),
        **extra,
        **losses,
    }


def summarize_observation(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Means and 95% confidence half-widths of the rows of :func:`run_observation_episode`.

    Returns:
        ``runs`` and, for ``g``, ``upsilon``, ``psi``, ``cost``, ``cost_per_uav_step`` and every
        ``obs_depth_*`` / ``uav_depth_*`` key, the mean under the key and the half-width of a
        Student-t 95% interval under ``<key>_ci`` (NaN with fewer than two runs).
    """
    if not rows:
        raise ValueError("rows must contain at least one episode")
    keys = ["g", "upsilon", "psi", "cost", "cost_per_uav_step"]
    keys += sorted(
        (k for k in rows[0] if k.startswith(("obs_depth_", "uav_depth_"))),
        key=lambda k: (k.split("_depth_")[0], int(k.rsplit("_", 1)[1])),
    )
    out: dict[str, Any] = {"runs": len(rows)}
    for key in keys:
        out[key], _, out[f"{key}_ci"] = mean_ci([float(r[key]) for r in rows])
    return out
