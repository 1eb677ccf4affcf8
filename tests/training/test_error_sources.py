"""benchmarks/error_sources.py: where a search policy's false declarations come from (docs/
training.md's "what still limits the error rate"): the levels by hand, and the identity that
makes the error rate q times the last-chance looks at empty cells."""

import numpy as np
import pytest


def test_look_levels_by_hand():
    """p = 0.9, q = 0.2, θ+ = 0.99: a positive reading adds log(4.5) = 1.504, a negative one
    log(0.125) = -2.079, θ+ is log(99) = 4.595. Two positives (3.008) are one positive short of
    4.512 < 4.595, so still "raised"; three (4.512) are a last chance, as are four positives and a
    negative (3.937); one positive and one negative (-0.575) is below the prior."""
    from benchmarks.error_sources import LEVELS, look_levels

    pos, neg, theta = np.log(0.9 / 0.2), np.log(0.1 / 0.8), np.log(99.0)
    before = np.array([0.0, neg, pos, 2 * pos, 3 * pos, 4 * pos + neg, pos + neg])
    got = [LEVELS[i] for i in look_levels(before, np.full(7, pos), theta)]
    assert got == ["unseen", "below", "raised", "raised", "last_chance", "last_chance", "below"]


def test_every_error_has_its_last_chance_look():
    """One UAV (no merges, one look per step): an episode errs only through a positive reading
    at a last-chance look of the empty cell it declares, so that cell is among the last-chance
    looks of every erring episode, and over the episodes the error rate is q times their mean
    number (Wald's identity; within four binomial standard errors)."""
    from benchmarks.error_sources import LEVELS, episode_looks, error_sources

    kwargs = {"grid_shape": (4, 4), "n_uavs": 1, "n_targets": 1, "p": 0.7, "q": 0.3,
              "theta_plus": 0.9, "start": "ground_station"}  # fmt: skip
    erred = 0
    for ep, level, cell, _, together in episode_looks("CS", kwargs, episodes=150, seed=5):
        if ep["error"]:
            erred += 1
            (r, c), cols = ep["declared_cells"][0], 4
            assert r * cols + c in set(cell[level == LEVELS.index("last_chance")])
        assert not together.any()  # one UAV looks at one cell per step
    assert erred >= 10  # the check above ran on enough erring episodes
    stats = error_sources("CS", kwargs, episodes=150, seed=5)
    se = np.sqrt(stats["error"] * (1 - stats["error"]) / 150)
    assert abs(stats["error"] - stats["predicted_error"]) <= 4 * se
    assert stats["error"] == erred / 150
    assert stats["looks_last_chance"] >= stats["cells_last_chance"] > 0


def test_error_sources_refuses_several_targets_and_no_episodes():
    from benchmarks.error_sources import error_sources

    with pytest.raises(ValueError, match=r"episodes must be an integer >= 1, got 0"):
        error_sources("CS", {"grid_shape": (4, 4), "n_uavs": 1}, episodes=0)

    with pytest.raises(ValueError, match=r"n_targets must be 1 .* got 2"):
        error_sources("CS", {"grid_shape": (4, 4), "n_uavs": 1, "n_targets": 2}, episodes=1)


def test_error_sources_command(capsys):
    """The command names its setting (range and packet loss included) and prints one line per
    policy; a grid that is not ROWSxCOLS is refused by name."""
    from benchmarks.error_sources import main

    argv = ["--grid", "4x4", "--n-uavs", "2", "--comm-range", "2", "--packet-loss", "0.1",
            "--episodes", "2", "--algos", "CS"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "4x4, A = 2, r = 2, packet loss 0.1, 2 episodes from seed 0"
    assert out[1].startswith("CS: mean_time ") and "predicted_error" in out[1]
    with pytest.raises(SystemExit):
        main(["--grid", "4by4", "--algos", "CS"])
    assert "--grid must be ROWSxCOLS, e.g. 12x12; got '4by4'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--grid", "4x4", "--episodes", "0", "--algos", "CS"])
    assert "episodes must be an integer >= 1, got 0" in capsys.readouterr().err
