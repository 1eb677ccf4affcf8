"""The comparison figure: its title (the preset by name and what differs from it) and the
sideways dodge of the algorithms' error bars."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.evaluation.plots import comparison_title, dodge_offsets, plot_comparison
from baselines.evaluation.scenario import common, resolve


def _shared(env: str, *kwargs: dict) -> dict:
    return common(env, [resolve(env, k) for k in kwargs])


def test_title_names_the_preset_and_nothing_else_when_unchanged():
    rows = [{"scenario": "ch5", "n_uavs": n, "merge": m} for n in (2, 3) for m in ("bu", "none")]
    title = comparison_title("search", _shared("search", *rows))
    assert title == "search: scenario 'ch5'"


def test_title_lists_only_what_differs_from_the_preset():
    shared = _shared("search", {"scenario": "ch5", "p": 0.8, "comm_range": 4.0, "n_uavs": 3})
    title = comparison_title("search", shared)
    assert title == "search: scenario 'ch5', n_uavs=3, p=0.8, comm_range=4.0"
    for hidden in ("kernel", "info_format", "render_map", "sensors", "\n"):
        assert hidden not in title


def test_title_without_a_preset_lists_what_differs_from_the_env_defaults():
    shared = _shared("search", {"grid_shape": (4, 5), "n_uavs": 3, "kernel": "numpy"})
    title = comparison_title("search", shared)
    assert title.startswith("search: env defaults, grid_shape=(4, 5), n_uavs=3")
    assert "kernel='numpy'" in title and "render_map" not in title
    assert comparison_title("observation", _shared("observation", {})) == (
        "observation: env defaults"
    )


def test_title_of_a_scenario_read_back_from_json():
    shared = _shared("search", {"scenario": "ch4", "n_uavs": 2})
    assert comparison_title("search", json.loads(json.dumps(shared))) == comparison_title(
        "search", shared
    )


def test_title_rejects_an_unknown_env():
    with pytest.raises(ValueError, match="env must be 'search' or 'observation', got 'grid'"):
        comparison_title("grid", {})


def test_dodge_offsets_are_centred_and_stay_within_a_gap():
    offsets = dodge_offsets(3, [2, 3, 5])
    assert np.allclose(offsets, [-0.15, 0.0, 0.15])
    assert np.all(np.diff(dodge_offsets(8, [2, 4])) > 0)
    assert np.ptp(dodge_offsets(8, [2, 4])) == pytest.approx(0.6)
    assert not dodge_offsets(3, [3]).any() and not dodge_offsets(1, [2, 3]).any()


def test_plot_comparison_with_wilson_bounds_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    summaries = [
        {"label": label, "n_uavs": n, "mean_time": 10.0 + n, "time_ci95": 1.0,
         "error_rate": 0.0, "error_ci95": 0.0, "error_ci95_low": 0.0, "error_ci95_high": 0.1}
        for label in ("CS", "DDI") for n in (2, 3)
    ]  # fmt: skip
    path = plot_comparison(summaries, str(tmp_path / "c.png"), title="search: scenario 'ch5'")
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.endswith("c.png")
