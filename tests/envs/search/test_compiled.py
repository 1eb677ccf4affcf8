"""The compiled step (kernel="numba") against the numpy reference (kernel="numpy"), bit for bit:
observations, rewards, terminations, truncations, infos and the whole core state, episode for
episode, over many settings (uavsurv_envs/search/kernels.py).

Why bit-for-bit holds on any CPU: both sides run in this process on this machine, so no number
recorded elsewhere is compared. The kernels are compiled with fastmath=False (IEEE order of
operations, no reassociation or FMA contraction); the logarithms that numpy computes in its
SIMD loops (log(n) of the averages, log(w), the sensor's constants) come into the kernels as
tables computed by those numpy calls; logaddexp goes through the C library's exp and log1p on
both sides, as numpy's scalar loop calls them; the belief channel's tanh stays in numpy on both
paths. A machine whose numba links another math library (Intel SVML via
icc_rt) would break this identity and show here, not silently elsewhere."""

from __future__ import annotations

import math
import pickle
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import deep_equal, random_actions
from uavsurv_envs import search_v0
from uavsurv_envs.search import SearchConfig, SearchCore, views
from uavsurv_envs.search.core import compilable
from uavsurv_envs.vector import SearchVectorEnv

pytest.importorskip("numba")

STATE = ("pos", "targets", "logodds", "stamps", "known", "cnt_pos", "cnt_neg",
         "team_declared", "links", "adjacency", "detection", "obs_llr", "t", "alive",
         "lost_at", "terminated", "truncated")  # fmt: skip
sensor = st.tuples(st.sampled_from([0.51, 0.7, 0.9, 1.0]), st.sampled_from([0.0, 0.1, 0.2, 0.49]))
fast = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def setting(draw, big: bool = False):
    """Small grids, every merge rule and reading, ranges, topologies, losses, relays."""
    rows, cols = draw(st.integers(1, 12 if big else 5)), draw(st.integers(1, 12 if big else 5))
    a = draw(st.integers(1, 8 if big else 4))
    kw = dict(
        grid_shape=(rows, cols),
        n_uavs=a,
        n_targets=draw(st.integers(0, min(2, rows * cols))),
        merge=draw(st.sampled_from(["none", "bu", "avg", "wiog", "sdm"])),
        comm_range=draw(st.sampled_from([0, 1, 1.5, 2, 3, math.inf])),
        zero_range=draw(st.sampled_from(["none", "same_cell"])),
        comm_topology=draw(st.sampled_from(["uav", "ground_station", "both"])),
        relay=draw(st.sampled_from(["none", "connected"])),
        packet_loss=draw(st.sampled_from([0.0, 0.0, 0.3])),
        avg_unvisited=draw(st.sampled_from(["ignore", "literal"])),
        merge_receivers=draw(st.sampled_from(["all", "outdated"])),
        merge_simultaneous=draw(st.sampled_from(["fuse", "lowest_index"])),
        wiog_weight=draw(st.sampled_from([0.0, 0.7, 1.0])),
        termination=draw(st.sampled_from(["any_holder", "team"])),
        theta_plus=draw(st.sampled_from([0.9, 0.99, 0.999999])),
        start=draw(st.sampled_from(["random", "ground_station"])),
        max_cycles=draw(st.integers(5, 60)),
    )
    if draw(st.booleans()):  # heterogeneous sensors (SDM's sensor classes)
        kw["sensors"] = draw(st.lists(sensor, min_size=a, max_size=a))
    if cols > 1 and kw["n_targets"] < rows * cols - 1 and draw(st.booleans()):
        kw["no_fly_cells"] = [(rows - 1, cols - 1)]
    return kw


def _pair(kw):
    return [search_v0.parallel_env(kernel=k, **kw) for k in ("numpy", "numba")]


def _same_state(ref, fast_core):
    for name in STATE:
        assert np.array_equal(getattr(ref, name), getattr(fast_core, name)), name


def _episodes(kw, seed, n_steps):
    """Step both kernels in lockstep (with resets) and compare everything after every step."""
    ref, fast_env = _pair(kw)
    out = [ref.reset(seed=seed), fast_env.reset(seed=seed)]
    assert deep_equal(out[0], out[1])
    rng = np.random.default_rng(seed)
    for _ in range(n_steps):
        if not ref.agents:
            assert not fast_env.agents
            out = [ref.reset(), fast_env.reset()]
            assert deep_equal(out[0], out[1])
        actions = random_actions(ref, rng, out[0][-1])
        out = [ref.step(actions), fast_env.step(dict(actions))]
        assert deep_equal(out[0], out[1])
        _same_state(ref.core, fast_env.core)
        assert np.array_equal(ref.state(), fast_env.state())
    assert deep_equal(ref.last_episode, fast_env.last_episode)
    return fast_env


@fast
@given(kw=setting(), seed=st.integers(0, 10_000))
def test_compiled_step_is_bit_identical(kw, seed):
    env = _episodes(kw, seed, 80)
    assert env.core.compiled


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=setting(big=True), seed=st.integers(0, 10_000))
def test_compiled_step_is_bit_identical_larger(kw, seed):
    _episodes(kw, seed, 300)


@st.composite
def delayed_setting(draw, big: bool = False):
    """:func:`setting` with delayed links (no relay), sometimes with UAV loss."""
    kw = draw(setting(big))
    kw.update(comm_delay=draw(st.integers(1, 3)), relay="none")
    kw.update(draw(st.sampled_from([{}, {}, {"uav_failure_prob": 0.05}, {"flight_time": 9}])))
    return kw


@fast
@given(kw=delayed_setting(), seed=st.integers(0, 10_000))
def test_compiled_delayed_merge_is_bit_identical(kw, seed):
    """comm_delay runs the reference step with the compiled delayed links
    (kernels.arriving_prefixes, kernels.merge_arriving): the same as the numpy reference."""
    env = _episodes(kw, seed, 80)
    assert env.core.comm.compiled_delay == (kw["merge"] != "none")


@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize(
    "merge",
    [
        {"merge": "bu"},
        {"merge": "avg"},
        {"merge": "avg", "avg_unvisited": "ignore", "merge_receivers": "outdated"},
        {"merge": "wiog", "wiog_weight": 0.7},
        {"merge": "wiog", "wiog_weight": 0.0, "merge_receivers": "outdated"},
        {"merge": "sdm"},
    ],
    ids=lambda kw: "-".join(str(v) for v in kw.values()),
)
def test_compiled_delayed_merge_of_a_large_team_is_bit_identical(merge, delay):
    """A team larger than the grid: dense arriving groups with many equal values (the sorted
    walk of kernels.merge_arriving), whole episodes with resets."""
    kw = dict(grid_shape=(3, 5), n_uavs=24, n_targets=2, comm_range=2.5, packet_loss=0.1,
              comm_topology="both", comm_delay=delay, max_cycles=40, **merge)  # fmt: skip
    _episodes(kw, delay, 90)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=setting(), seed=st.integers(0, 1000), n_envs=st.integers(1, 6), incremental=st.booleans())
def test_vector_env_with_auto_reset_is_bit_identical(kw, seed, n_envs, incremental):
    # incremental: the belief's tanh of changed cells only (views._belief_tanh), as large
    # batches use it, also on these small ones
    with mock.patch.object(views, "INCREMENTAL_TANH_MIN", 0 if incremental else 1 << 62):
        _vector_episodes(kw, seed, n_envs)


def _vector_episodes(kw, seed, n_envs):
    venvs = [SearchVectorEnv(n_envs, seed=seed, kernel=k, **kw) for k in ("numpy", "numba")]
    out = [v.reset() for v in venvs]
    assert deep_equal(out[0], out[1])
    rng = np.random.default_rng(seed)
    for _ in range(2 * kw["max_cycles"] + 3):  # every slot resets at least once
        actions = rng.integers(5, size=(n_envs, kw["n_uavs"]))
        out = [v.step(actions.copy()) for v in venvs]
        assert deep_equal(out[0], out[1])
        _same_state(venvs[0].core, venvs[1].core)
        assert np.array_equal(venvs[0].state(), venvs[1].state())


@pytest.mark.parametrize(
    "extra",
    [
        {"uav_failure_prob": 0.05},
        {"flight_time": 12, "recharge_steps": 2},
        {"occluded_cells": [(0, 0), (1, 2)]},
        {"comm_delay": 2},
    ],
)
def test_missions_fall_back_to_the_reference(extra):
    """Mission features the kernel does not compile run the numpy reference (and agree)."""
    kw = dict(grid_shape=(4, 4), n_uavs=3, n_targets=1, comm_range=2, max_cycles=40, **extra)
    assert not compilable(SearchConfig.create(**kw))
    env = _episodes(kw, 3, 60)
    assert not env.core.compiled


def test_scheduled_failures_take_the_reference_step_for_that_episode():
    kw = dict(grid_shape=(4, 4), n_uavs=3, merge="avg", comm_range=2, max_cycles=30)
    ref, fast_env = _pair(kw)
    options = {"failures": {"uav_1": 4}}
    assert deep_equal(ref.reset(seed=1, options=options), fast_env.reset(seed=1, options=options))
    assert fast_env.core.compiled and fast_env.core.losses_possible  # compiled, bypassed here
    rng = np.random.default_rng(0)
    for _ in range(12):
        actions = random_actions(ref, rng)
        assert deep_equal(ref.step(actions), fast_env.step(dict(actions)))
        _same_state(ref.core, fast_env.core)
    # the next episode, without failures, is compiled again
    assert deep_equal(ref.reset(seed=2), fast_env.reset(seed=2))
    for _ in range(12):
        actions = random_actions(ref, rng)
        assert deep_equal(ref.step(actions), fast_env.step(dict(actions)))
        _same_state(ref.core, fast_env.core)


def test_column_merge_off_runs_the_dense_reference():
    kw = dict(grid_shape=(4, 4), n_uavs=3, merge="wiog", comm_range=1.5, max_cycles=30)
    ref, fast_env = _pair(kw)
    fast_env.core.comm.column_merge = False
    ref.reset(seed=0)
    fast_env.reset(seed=0)
    rng = np.random.default_rng(0)
    while ref.agents:
        actions = random_actions(ref, rng)
        assert deep_equal(ref.step(actions), fast_env.step(dict(actions)))


def test_a_copy_mid_episode_continues_alike():
    env = search_v0.parallel_env(grid_shape=(5, 5), n_uavs=3, comm_range=2, max_cycles=50)
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(5):
        env.step(random_actions(env, rng))
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        actions = random_actions(env, rng)
        assert deep_equal(env.step(actions), twin.step(dict(actions)))


def test_kernel_parameter():
    assert search_v0.parallel_env().config.kernel == "numba"  # numba is a core dependency
    assert not SearchCore(SearchConfig.create(kernel="numpy")).compiled
    with pytest.raises(ValueError, match=r"kernel must be one of \('numba', 'numpy'\), got 'cuda'"):
        search_v0.parallel_env(kernel="cuda")


def test_kernel_numba_without_numba_is_a_clear_error(monkeypatch):
    from uavsurv_envs._core import params

    monkeypatch.setattr(params, "numba_available", lambda: False)
    with pytest.raises(ValueError, match=r'kernel="numba" needs the numba package'):
        search_v0.parallel_env(kernel="numba")
    assert search_v0.parallel_env(kernel="numpy").config.kernel == "numpy"


@pytest.mark.parametrize(
    "extra", [{}, {"merge": "sdm", "comm_range": 2.0}, {"merge": "avg", "ground_station": (0, 0)}]
)
@pytest.mark.parametrize("capacity", [None, 2])
def test_incremental_belief_tanh_equals_the_whole_map(extra, capacity):
    """views._belief_tanh on a large batch (the cells the compiled step changed) is
    np.tanh(logodds / 2) of the whole map after every step, across auto-resets, reference steps
    (the dense merge for a few steps), a pickle and steps without observations; with a change
    list of 2 entries most steps overflow it (the whole episode is recomputed)."""
    venv = SearchVectorEnv(64, seed=3, grid_shape=(6, 6), n_uavs=3, max_cycles=40, **extra)
    assert 64 * 3 * 36 >= views.INCREMENTAL_TANH_MIN
    if capacity is not None:
        venv.core._dirty = np.zeros((64, capacity), dtype=np.int64)
    venv.reset()
    rng = np.random.default_rng(0)
    for k in range(120):
        core = venv.core
        core.comm.column_merge = not 20 <= k < 24  # steps 20-23: the reference step
        if 60 <= k < 70:  # steps whose observations nobody asks for
            core.step(rng.integers(5, size=(64, 3)))
            continue
        venv.step(rng.integers(5, size=(64, 3)))
        if k == 50:
            venv = pickle.loads(pickle.dumps(venv))  # the kept tanh is not pickled: rebuilt
            core = venv.core
        want = np.tanh(core.logodds[:, :3] * 0.5)
        assert np.array_equal(views._belief_tanh(core), want)
