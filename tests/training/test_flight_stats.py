"""benchmarks/flight_stats.py: where a search policy flies (docs/training.md's "what the policy
learned"), by hand and with a policy blind to one of its inputs."""

import numpy as np
import pytest


def test_flight_stats():
    """benchmarks/flight_stats.py on two short episodes: CS (a sweep) never stays; DDI's team
    starts together at the ground station, so it shares cells at the start."""
    from benchmarks.flight_stats import flight_stats

    kwargs = {"grid_shape": (5, 5), "n_uavs": 2, "n_targets": 1, "start": "ground_station"}
    cs = flight_stats("CS", kwargs, episodes=2)
    assert cs["stay_share"] == 0.0 and cs["mean_time"] > 0
    ddi = flight_stats("DDI", kwargs, episodes=2)
    assert 0.0 < ddi["shared_cell_share"] <= 1.0 and ddi["mean_pair_distance"] >= 0.0
    assert 0.0 <= ddi["stay_share"] <= 1.0
    assert 0.0 <= ddi["reversal_share"] <= 1.0 and 0.0 < ddi["first_visit_share"] <= 1.0


def test_flight_stats_blind_to_a_channel(monkeypatch):
    """A policy blind to a channel reads it as all ones while the env runs as always: CS ignores
    the staleness, so its flights do not change; a policy that reads only the staleness sees
    every cell alike; an unknown channel is refused by name."""
    from benchmarks import flight_stats as fs

    kwargs = {"grid_shape": (5, 5), "n_uavs": 2, "n_targets": 1, "start": "ground_station"}
    assert fs.flight_stats("CS", kwargs, 2, blind=("staleness",)) == fs.flight_stats(
        "CS", kwargs, 2
    )
    seen = []

    class Spy:
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def act(self, obs, infos):
            seen.append(next(iter(obs.values())).copy())
            return self.inner.act(obs, infos)

    import baselines.base as base

    real = base.make_policy
    monkeypatch.setattr(base, "make_policy", lambda *a, **k: Spy(real(*a, **k)))
    fs.flight_stats("CS", kwargs, 1, blind=("staleness",))
    from uavsurv_envs.search.views import CHANNELS

    assert seen and all((o[CHANNELS.index("staleness")] == 1.0).all() for o in seen)
    assert any((o[CHANNELS.index("belief")] != 1.0).any() for o in seen)
    with pytest.raises(ValueError, match=r"blind must be a list of channels out of .*'stale'"):
        fs.flight_stats("CS", kwargs, 1, blind=("stale",))
    with pytest.raises(ValueError, match=r"episodes must be an integer >= 1, got 0"):
        fs.flight_stats("CS", kwargs, 0)
    with pytest.raises(ValueError, match=r"not position: the ego frame.*'position'"):
        fs.flight_stats("CS", kwargs, 1, blind=("position",))  # as the training key refuses it


def test_trail_counts_by_hand():
    """Moves, back-and-forth reversals and first visits of one trail: (0,0) (0,1) (0,1) (0,0)
    (0,1) (1,1): four moves (the stay is none); (0,1) -> (0,0) returns two steps back only
    across the stay, so it is no reversal, (0,0) -> (0,1) after (0,1) -> (0,0) is one; first
    visits: (0,1) and (1,1)."""
    from benchmarks.flight_stats import trail_counts

    cells = [(0, 0), (0, 1), (0, 1), (0, 0), (0, 1), (1, 1)]
    assert trail_counts(np.array(cells)) == (4, 1, 2)
    assert trail_counts(np.array([(2, 2)])) == (0, 0, 0)
    assert trail_counts(np.array([(0, 0), (1, 0), (0, 0), (1, 0)])) == (3, 2, 1)
