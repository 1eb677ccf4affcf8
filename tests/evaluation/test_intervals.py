"""The intervals of the evaluation's tables: Wilson score intervals of rates (hand-computed
values), Student-t means, and the footer that names both."""

from __future__ import annotations

import math

import pytest

from baselines.evaluation.stats import summarize_search, wilson_ci
from baselines.evaluation.tables import SEARCH_FOOTER, observation_table, search_table

# Hand-computed at z = 1.959964 (z² = 3.841459):
#   0 of 100: high = z² / (n + z²) = 3.841459 / 103.841459 = 0.036994
#   5 of 100: centre = (0.05 + z²/200) / (1 + z²/100) = 0.0692073 / 1.0384146 = 0.066647,
#             half = z / 1.0384146 * sqrt(0.05 * 0.95 / 100 + z² / 40000) = 0.045104
#   1 of 2:   centre = 0.5, half = z / 2.9207295 * sqrt(0.125 + z² / 16) = 0.405467
WILSON_95 = [
    (0, 100, 0.0, 0.036994),
    (5, 100, 0.021543, 0.111751),
    (100, 100, 0.963006, 1.0),
    (1, 2, 0.094533, 0.905467),
]


@pytest.mark.parametrize(("k", "n", "low", "high"), WILSON_95)
def test_wilson_ci_hand_computed(k, n, low, high):
    lo, hi = wilson_ci(k, n)
    assert lo == pytest.approx(low, abs=2e-6)
    assert hi == pytest.approx(high, abs=2e-6)


def test_wilson_ci_is_asymmetric_and_not_empty_at_zero():
    lo, hi = wilson_ci(0, 100)
    assert lo == 0.0 and hi > 0.03  # the Wald interval is [0, 0] here
    lo, hi = wilson_ci(5, 100)
    assert 0.05 - lo < hi - 0.05


def test_wilson_ci_other_confidence_is_narrower_below_95():
    lo90, hi90 = wilson_ci(5, 100, confidence=0.9)
    lo95, hi95 = wilson_ci(5, 100)
    assert lo95 < lo90 < 0.05 < hi90 < hi95


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [
        ({"successes": 3, "n": 0}, "n must be >= 1, got 0"),
        ({"successes": 5, "n": 4}, "successes must be in 0..n (0..4), got 5"),
        ({"successes": -1, "n": 4}, "successes must be in 0..n (0..4), got -1"),
        ({"successes": 0.5, "n": 4}, "successes must be an integer, got 0.5"),
        ({"successes": 1, "n": 4, "confidence": 1.0}, "confidence must be in (0, 1), got 1.0"),
    ],
)
def test_wilson_ci_rejects_bad_input_by_name(kwargs, names):
    with pytest.raises(ValueError, match=names.replace("(", r"\(").replace(")", r"\)")):
        wilson_ci(**kwargs)


def _rows(errors: int, n: int) -> list[dict]:
    return [
        {"search_time": 10 + i % 3, "error": i < errors, "fdr": 0.0, "truncated": False,
         "obs_std": 0.0, "false_declarations": 0, "missed_targets": 0}
        for i in range(n)
    ]  # fmt: skip


def test_summary_keeps_wald_half_width_and_adds_wilson_bounds():
    summary = summarize_search(_rows(5, 100))
    assert summary["error_rate"] == 0.05
    assert summary["error_ci95"] == pytest.approx(1.959964 * math.sqrt(0.05 * 0.95 / 100))
    assert summary["error_ci95_low"] == pytest.approx(0.021543, abs=2e-6)
    assert summary["error_ci95_high"] == pytest.approx(0.111751, abs=2e-6)


def _table_summary(errors: int, n: int, label: str = "DDI") -> dict:
    return {**summarize_search(_rows(errors, n)), "label": label, "n_uavs": 3, "solver": None}


def test_search_table_prints_wilson_interval_and_names_methods():
    table = search_table([_table_summary(0, 100), _table_summary(5, 100, "CS")], "DDI")
    lines = table.splitlines()
    assert "e [95% CI]" in lines[0]
    assert "0.0% [0.0, 3.7]" in lines[2]
    assert "5.0% [2.2, 11.2]" in lines[3]
    assert lines[-1] == SEARCH_FOOTER == "means: 95 % Student-t; rates: 95 % Wilson score"


def test_search_table_reads_summaries_without_wilson_bounds():
    old = _table_summary(5, 100)
    del old["error_ci95_low"], old["error_ci95_high"]
    assert " 5.0%  " in search_table([old], None)


def test_observation_table_footer():
    summary = {"label": "quadtree-greedy", "n_uavs": 2, "runs": 2}
    for key in ("g", "upsilon", "psi", "cost"):
        summary[key], summary[f"{key}_ci"] = 0.5, 0.1
    assert observation_table([summary]).splitlines()[-1] == "means: 95 % Student-t"
