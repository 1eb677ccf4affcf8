"""The compiled planner decisions against their numpy references: decision for
decision over whole episodes, on many configurations (hypothesis), and the invariances the
fast paths rely on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines import make_policy
from baselines.planning import solve_mtsp, solve_tsp
from baselines.policies.entropy import EntropyTableCache, entropy_reduction_table
from tests.baselines.helpers import policy_lockstep
from uavsurv_envs import search_v0
from uavsurv_envs.search.occupancy import prob_from_logodds

WALL = [(0, 2), (1, 2)]  # column 2 blocked but for the rows below 2 (grids of >= 3 rows)


def lockstep(name, seed, policy_kwargs=None, options=None, **env_kwargs):
    """One episode driven by the fast policy, the reference deciding alongside from the same
    observations; every step's actions and every generator state must agree. Returns the
    number of steps."""
    return policy_lockstep(search_v0, name, seed, policy_kwargs, env_kwargs, options=options,
                           rng=lambda policy: policy._rng)  # fmt: skip


MISSIONS = {
    "plain": {},
    "limited range": {"comm_range": 2.0},
    "packet loss": {"comm_range": 3.0, "packet_loss": 0.3},
    "sensors": {"sensors": "mixed"},
    "no-fly": {"no_fly_cells": WALL},
    "occluded": {"occluded_cells": [(0, 1), (1, 1), (2, 3)]},
    "flight time": {"flight_time": 14, "start": "ground_station"},
    "failures": {"uav_failure_prob": 0.02},
    "delay": {"comm_delay": 2, "comm_range": 3.0},
    "targets": {"n_targets": 3},
}


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mission=st.sampled_from(sorted(MISSIONS)),
    shape=st.tuples(st.integers(3, 7), st.integers(4, 7)),
    n_uavs=st.integers(1, 4),
    horizon=st.integers(1, 3),
    discount=st.sampled_from([0.5, 0.9, 1.0]),
    start=st.sampled_from(["random", "ground_station"]),
    seed=st.integers(0, 10_000),
)
def test_dcs_fast_equals_reference(mission, shape, n_uavs, horizon, discount, start, seed):
    env_kwargs = {"grid_shape": shape, "n_uavs": n_uavs, "start": start, "max_cycles": 60}
    env_kwargs.update(MISSIONS[mission])
    if env_kwargs.get("sensors") == "mixed":
        env_kwargs["sensors"] = [(0.9, 0.2), (0.8, 0.1), (0.95, 0.3), (0.7, 0.05)][:n_uavs]
    lockstep("DCS", seed, {"horizon": horizon, "discount": discount}, **env_kwargs)


@pytest.mark.parametrize("n_uavs", [2, 5])
def test_dcs_fast_equals_reference_on_the_thesis_set_up(n_uavs):
    for seed in range(3):  # Fig. 5.6: 10 x 10, r = 14, start at the ground station
        lockstep("DCS", seed, grid_shape=(10, 10), n_uavs=n_uavs, start="ground_station",
                 comm_range=14.0)  # fmt: skip


def test_dcs_reference_argument():
    assert make_policy("DCS").reference is False
    assert make_policy("DCS", reference=True).reference is True
    with pytest.raises(ValueError, match="reference must be True or False"):
        make_policy("DCS", reference="yes")


# --- the invariances of the memo ---------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    logodds=st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=120),
    k_max=st.integers(0, 16),
    extra=st.integers(1, 8),
    sensor=st.sampled_from([(0.9, 0.2), (0.8, 0.1), (0.6, 0.45), (1.0, 0.0)]),
    data=st.data(),
)
def test_entropy_columns_do_not_depend_on_the_other_cells_nor_on_k_max(
    logodds, k_max, extra, sensor, data
):
    lo = np.array(logodds)
    prob = prob_from_logodds(lo)
    full = entropy_reduction_table(prob, k_max, *sensor)
    subset = data.draw(st.lists(st.integers(0, lo.size - 1), min_size=1, unique=True))
    # exact on any CPU: the same ufuncs on the same values, elementwise (numpy's SIMD loops
    # compute an element alike wherever it sits), and reductions over the outcomes of one k
    assert np.array_equal(prob_from_logodds(lo[subset]), prob[subset])
    assert np.array_equal(entropy_reduction_table(prob[subset], k_max, *sensor), full[:, subset])
    wider = entropy_reduction_table(prob, k_max + extra, *sensor)
    assert np.array_equal(wider[: k_max + 1], full)
    cache = EntropyTableCache()
    for part in (lo[subset], lo):
        columns, index = cache.lookup(part, k_max + extra, *sensor)
        expected = entropy_reduction_table(prob_from_logodds(part), k_max + extra, *sensor)
        assert np.array_equal(columns[:, index], expected)


def test_a_draw_from_one_choice_takes_nothing_from_the_generator():
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    assert all(a.integers(1) == 0 for _ in range(100))
    assert a.bit_generator.state == b.bit_generator.state


# --- the planners: compiled and memoised TSP/MTSP against the numpy solver --------------------


@settings(max_examples=60, deadline=None)
@given(
    side=st.integers(2, 12),
    data=st.data(),
    metric=st.sampled_from(["euclidean", "manhattan"]),
    ends=st.sampled_from(["open", "closed", "free", "in cells"]),
    n_vehicles=st.integers(1, 5),
)
def test_builtin_solver_fast_equals_reference(side, data, metric, ends, n_vehicles):
    flat = data.draw(
        st.lists(st.integers(0, side * side - 1), min_size=1, max_size=60, unique=True)
    )
    cells = [(i // side, i % side) for i in flat]
    start = {"open": (0, 0), "closed": (0, 0), "free": None, "in cells": cells[0]}[ends]
    end = {"open": None, "closed": (0, 0), "free": None, "in cells": cells[-1]}[ends]
    for _ in range(2):  # solved, then from the memo
        assert solve_tsp(cells, start, end, metric=metric) == solve_tsp(
            cells, start, end, metric=metric, reference=True
        )
        for back in (True, False):
            kw = {"return_to_depot": back, "metric": metric}
            assert solve_mtsp(cells, n_vehicles, start, **kw) == solve_mtsp(
                cells, n_vehicles, start, reference=True, **kw
            )


def test_solver_results_are_copies_and_reference_is_checked():
    cells = [(0, 1), (2, 2), (1, 0), (3, 3)]
    first = solve_mtsp(cells, 2, (0, 0))
    first[0].append((9, 9))
    assert solve_mtsp(cells, 2, (0, 0)) == solve_mtsp(cells, 2, (0, 0), reference=True)
    with pytest.raises(ValueError, match="reference"):
        solve_tsp(cells, (0, 0), reference="no")


PLANNER_MISSIONS = {
    "plain": {},
    "limited range": {"comm_range": 2.0},
    "targets": {"n_targets": 2},
    "no-fly": {"no_fly_cells": WALL},
    "failures": {"uav_failure_prob": 0.02},
}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["CCT", "CDI", "DDI", "DCI"]),
    mission=st.sampled_from(sorted(PLANNER_MISSIONS)),
    shape=st.tuples(st.integers(3, 7), st.integers(4, 7)),
    n_uavs=st.integers(1, 4),
    metric=st.sampled_from(["euclidean", "manhattan"]),
    seed=st.integers(0, 10_000),
)
def test_planners_fast_equal_reference(name, mission, shape, n_uavs, metric, seed):
    env_kwargs = {"grid_shape": shape, "n_uavs": n_uavs, "max_cycles": 80}
    lockstep(name, seed, {"metric": metric}, **env_kwargs, **PLANNER_MISSIONS[mission])


@pytest.mark.parametrize("name", ["sweep", "US", "CS"])
def test_sweep_open_grid_path_equals_the_general_loop(name):
    for seed in range(4):
        fast, general = make_policy(name), make_policy(name)
        env = search_v0.parallel_env(**fast.env_kwargs({"grid_shape": (6, 7), "n_uavs": 3}))
        obs, infos = env.reset(seed=seed)
        fast.reset(env, seed=seed)
        general.reset(env, seed=seed)
        general._ranged = np.ones(env.grid_shape, dtype=bool)  # forces the general loop
        while env.agents:
            actions = fast.act(obs, infos)
            assert actions == general.act(obs, infos)
            obs, _, _, _, infos = env.step(actions)


@settings(max_examples=60, deadline=None)
@given(
    counts=st.lists(
        st.one_of(st.integers(2, 200), st.integers(2**31, 2**32 - 1)), min_size=1, max_size=8
    ),
    seed=st.integers(0, 10_000),
    before=st.integers(0, 3),
)
def test_compiled_integers_equal_numpy_generator_integers(counts, seed, before):
    # The compiled tie-break draw (_core.pcg64.integers, Lemire's rejection on PCG64's buffered
    # next_uint32) gives Generator.integers(count)'s values and leaves the same state, also
    # after other draws (an odd number of 32-bit halves used: before) and for counts near
    # 2**32, where rejections are frequent.
    from uavsurv_envs._core.pcg64 import NEXT_UINT32 as _PCG64_NEXT_UINT32
    from uavsurv_envs._core.pcg64 import integers as _integers

    ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
    for g in (ours, theirs):
        g.integers(2**31, size=before, dtype=np.uint32)  # leaves a buffered half or not
    for count in counts:
        address = np.uint64(ours.bit_generator.ctypes.state_address)
        assert _integers(_PCG64_NEXT_UINT32, address, count) == theirs.integers(count)
        assert ours.bit_generator.state == theirs.bit_generator.state


def test_dcs_decides_a_step_in_one_call_where_it_can():
    def fused(**env_kwargs):
        policy = make_policy("DCS")
        env = search_v0.parallel_env(**policy.env_kwargs({"grid_shape": (5, 5), **env_kwargs}))
        env.reset(seed=0)
        policy.reset(env, seed=0)
        return policy._fused

    assert fused(n_uavs=3, comm_range=2.0, packet_loss=0.2)
    assert not fused(n_uavs=2, sensors=[(0.9, 0.2), (0.8, 0.1)])  # one memo key per sensor
    assert not fused(n_uavs=2, no_fly_cells=[(2, 2)])  # walking distances: a call per UAV
    assert not fused(n_uavs=2, occluded_cells=[(2, 2)])
