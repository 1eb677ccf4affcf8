"""The search ParallelEnv: PettingZoo harness, determinism, infos, accessors, errors."""

import itertools
import math
import pickle

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import uavsurv_envs  # noqa: F401  (registers the ids)
from tests.helpers import lockstep
from uavsurv_envs import search_v0

MERGES = ["none", "bu", "avg", "wiog", "sdm"]
TOPOLOGIES = ["uav", "ground_station", "both"]


def small(**kw):
    base = dict(grid_shape=(4, 6), n_uavs=3, comm_range=2.5, max_cycles=40)
    base.update(kw)
    return base


@pytest.mark.parametrize(("merge", "topology"), list(itertools.product(MERGES, TOPOLOGIES)))
def test_pettingzoo_harness(merge, topology):
    kw = small(merge=merge, comm_topology=topology)
    parallel_api_test(search_v0.parallel_env(**kw), num_cycles=60)
    parallel_seed_test(lambda: search_v0.parallel_env(**kw))
    api_test(search_v0.env(**kw), num_cycles=60)


@pytest.mark.parametrize(
    "extra",
    [
        dict(relay="connected"),
        dict(packet_loss=0.3),
        dict(sensors=[(0.9, 0.2), (0.8, 0.1), (1.0, 0.0)], merge="sdm"),
        dict(start="ground_station", n_targets=2, termination="team"),
        dict(ground_station=None),
        dict(comm_range=0),
        dict(n_targets=0),
        dict(avg_unvisited="ignore", merge="avg"),
        dict(merge_simultaneous="lowest_index", start="ground_station"),
        dict(action_mask_in_obs=True),
    ],
)
def test_pettingzoo_harness_options(extra):
    kw = small(**extra)
    parallel_api_test(search_v0.parallel_env(**kw), num_cycles=60)
    api_test(search_v0.env(**kw), num_cycles=60)


def test_registry_make():
    par = pettingzoo.make("parallel", "uavsurv/search-v0", n_uavs=2, grid_shape=(3, 3))
    aec = pettingzoo.make("aec", "uavsurv/search-v0", n_uavs=2)
    assert isinstance(par, search_v0.CooperativeSearchEnv)
    assert aec.possible_agents == ["uav_0", "uav_1"]


def rollout(env, seed, n_steps=None):
    """Run an episode with actions from a generator seeded by ``seed``; record everything."""
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1000)
    trace = [(obs, infos)]
    k = 0
    while env.agents and (n_steps is None or k < n_steps):
        actions = {a: int(rng.integers(5)) for a in env.agents}
        trace.append(env.step(actions))
        k += 1
    return trace


def assert_same(x, y):
    if isinstance(x, dict):
        assert x.keys() == y.keys()
        for k in x:
            assert_same(x[k], y[k])
    elif isinstance(x, (tuple, list)):
        assert len(x) == len(y)
        for a, b in zip(x, y, strict=True):
            assert_same(a, b)
    elif isinstance(x, np.ndarray):
        assert np.array_equal(x, y)
    else:
        assert x == y


@pytest.mark.parametrize("merge", MERGES)
def test_same_seed_same_whole_episode(merge):
    kw = small(merge=merge, packet_loss=0.2, max_cycles=200)
    t1 = rollout(search_v0.parallel_env(**kw), seed=7)
    t2 = rollout(search_v0.parallel_env(**kw), seed=7)
    assert len(t1) > 2
    assert_same(t1, t2)


def test_different_seeds_differ():
    kw = small(max_cycles=100)
    t1 = rollout(search_v0.parallel_env(**kw), seed=1)
    t2 = rollout(search_v0.parallel_env(**kw), seed=2)
    with pytest.raises(AssertionError):
        assert_same(t1, t2)


def test_reset_without_seed_continues_the_generator():
    env = search_v0.parallel_env(**small())
    env.reset(seed=3)
    first = env.core.targets.copy(), env.core.pos.copy()
    env.reset()
    second = env.core.targets.copy(), env.core.pos.copy()
    env.reset(seed=3)
    assert np.array_equal(env.core.pos, first[1]) and np.array_equal(env.core.targets, first[0])
    assert not (np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1]))


def test_moves_and_action_mask_on_non_square_grid():
    env = search_v0.parallel_env(
        grid_shape=(3, 5), n_uavs=1, start=[(0, 4)], n_targets=0, max_cycles=50
    )
    _, infos = env.reset(seed=0)
    # top-right corner: north and east unavailable
    assert infos["uav_0"]["action_mask"].tolist() == [1, 0, 1, 1, 0]
    assert infos["uav_0"]["action_mask"].dtype == np.int8
    _, _, _, _, infos = env.step({"uav_0": 1})  # north: off the grid, stays
    assert tuple(infos["uav_0"]["cell"]) == (0, 4)
    _, _, _, _, infos = env.step({"uav_0": 2})  # south
    assert tuple(infos["uav_0"]["cell"]) == (1, 4)
    _, _, _, _, infos = env.step({"uav_0": 3})  # west
    assert tuple(infos["uav_0"]["cell"]) == (1, 3)
    obs, _, _, _, infos = env.step({"uav_0": 0})  # stay: observe again
    assert tuple(infos["uav_0"]["cell"]) == (1, 3)
    assert obs["uav_0"][1, 1, 3] == 1.0 and obs["uav_0"][1].sum() == 1.0
    assert env.observation_counts("uav_0")[1, 3] == 2
    assert env.observation_counts("uav_0").sum() == 4  # one observation per step


def test_observation_channels_and_state():
    env = search_v0.parallel_env(
        grid_shape=(4, 5),
        n_uavs=2,
        start=[(0, 0), (0, 2)],
        comm_range=2,
        ground_station=(3, 4),
        n_targets=0,
        max_cycles=30,
    )
    obs, _ = env.reset(seed=0)
    o = obs["uav_0"]
    assert o.shape == (5, 4, 5) and o.dtype == np.float32
    assert env.observation_space("uav_0").contains(o)
    assert np.all(o[0] == 0.5)
    assert o[2, 0, 2] == 1.0 and o[2].sum() == 1.0  # teammate two cells away: in range
    assert np.all(o[3] == 1.0)  # nothing observed yet: maximally stale
    assert o[4, 3, 4] == 1.0 and o[4].sum() == 1.0
    obs, *_ = env.step({"uav_0": 2, "uav_1": 4})  # (1, 0) and (0, 3): distance sqrt(10) > 2
    assert obs["uav_0"][2].sum() == 0.0
    assert obs["uav_0"][3, 1, 0] == 0.0  # just observed
    s = env.state()
    assert s.shape == env.state_space.shape and env.state_space.contains(s)


def test_episode_info_on_termination_and_error_flag():
    # A perfect sensor over the target cell declares it in one observation.
    env = search_v0.parallel_env(
        grid_shape=(3, 3), n_uavs=1, p=1.0, q=0.0, target_cells=[(1, 1)], start=[(0, 1)]
    )
    env.reset(seed=0)
    _, rewards, terms, truncs, _infos = env.step({"uav_0": 2})
    assert terms["uav_0"] and not truncs["uav_0"] and env.agents == []
    ep = env.last_episode
    assert ep["search_time"] == 1 and ep["declared_cells"] == [(1, 1)]
    assert ep["error"] is False and ep["fdr"] == 0.0 and ep["missed_targets"] == 0
    assert rewards["uav_0"] == pytest.approx(1.0 - 0.01)
    with pytest.raises(RuntimeError):
        env.step({"uav_0": 0})


def test_false_declaration_counts_as_error():
    # q close to 0.5 and a low threshold: a false alarm declares an empty cell at once
    env = search_v0.parallel_env(
        grid_shape=(2, 2),
        n_uavs=1,
        p=0.95,
        q=0.45,
        theta_plus=0.51,
        target_cells=[(1, 1)],
        start=[(0, 0)],
        max_cycles=500,
    )
    seeds_with_error = 0
    for seed in range(40):
        env.reset(seed=seed)
        while env.agents:
            _, _, _, _, _infos = env.step({"uav_0": 0})  # hover over the empty cell
        ep = env.last_episode
        if ep["terminated"]:
            assert ep["declared_cells"] == [(0, 0)] and ep["error"] and ep["fdr"] == 1.0
            seeds_with_error += 1
    assert seeds_with_error > 0


def test_truncation_and_max_cycles_default():
    env = search_v0.parallel_env(grid_shape=(3, 4), n_targets=0)
    assert env.config.max_cycles == 120
    env = search_v0.parallel_env(grid_shape=(3, 4), n_targets=0, max_cycles=5)
    env.reset(seed=0)
    for _ in range(5):
        _, _, terms, truncs, _infos = env.step({a: 0 for a in env.agents})
    assert truncs["uav_0"] and not terms["uav_0"] and env.last_episode["truncated"]
    assert env.agents == []


def test_ground_station_map_and_accessors():
    env = search_v0.parallel_env(
        grid_shape=(4, 4),
        n_uavs=2,
        start="ground_station",
        comm_topology="ground_station",
        comm_range=math.inf,
        n_targets=0,
        max_cycles=20,
    )
    env.reset(seed=0)
    env.step({"uav_0": 2, "uav_1": 4})
    gs = env.belief("ground_station")
    assert gs.shape == (4, 4) and gs.dtype == np.float64
    assert gs[1, 0] != 0.5 and gs[0, 1] != 0.5  # both UAVs' observations reached the station
    assert env.timestamps("ground_station")[1, 0] == 1
    assert env.observation_counts("ground_station").sum() == 2
    # UAVs do not talk to each other: uav_0 knows nothing of uav_1's cell yet
    assert env.belief("uav_0")[0, 1] == 0.5
    with pytest.raises(ValueError, match="unknown map holder"):
        env.belief("uav_9")
    with pytest.raises(ValueError, match="kind"):
        env.observation_counts("uav_0", kind="sometimes")


def test_render_rgb_array():
    env = search_v0.parallel_env(**small(render_mode="rgb_array", render_map="ground_station"))
    env.reset(seed=0)
    env.step({a: 1 for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.shape[0] > 4 * 6 and frame.std() > 0
    env.close()


def test_pickle_round_trip():
    env = search_v0.parallel_env(**small(merge="sdm"))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(p=0.5), "p must be > 0.5"),
        (dict(p=1.2), "p must be <= 1"),
        (dict(q=0.5), "q must be < 0.5"),
        (dict(q=-0.1), "q must be >= 0"),
        (dict(grid_shape=(0, 3)), "grid_shape"),
        (dict(grid_shape=(3,)), "grid_shape"),
        (dict(n_uavs=0), "n_uavs"),
        (dict(n_targets=101), "n_targets"),
        (dict(n_targets=2, target_cells=[(0, 0)]), "target_cells"),
        (dict(target_cells=[(10, 0)]), "target_cells"),
        (dict(n_targets=2, target_cells=[(0, 0), (0, 0)]), "same cell"),
        (dict(start="everywhere"), "start"),
        (dict(start=[(0, 0)], n_uavs=2), "start"),
        (dict(start="ground_station", ground_station=None), "ground_station"),
        (dict(ground_station=(3, 10)), "ground_station"),
        (dict(sensors=[(0.9, 0.2)]), "sensors"),
        (dict(n_uavs=1, sensors=[(0.4, 0.2)]), "sensors\\[0\\]"),
        (dict(theta_plus=1.0), "theta_plus"),
        (dict(theta_plus=0.3), "theta_plus"),
        (dict(max_cycles=0), "max_cycles"),
        (dict(comm_range=-1), "comm_range"),
        (dict(comm_range=float("nan")), "comm_range"),
        (dict(relay="mesh"), "relay"),
        (dict(zero_range="always"), "zero_range"),
        (dict(merge="max"), "merge"),
        (dict(wiog_weight=1.5), "wiog_weight"),
        (dict(avg_unvisited="skip"), "avg_unvisited"),
        (dict(comm_topology="star"), "comm_topology"),
        (dict(comm_topology="both", ground_station=None), "ground_station"),
        (dict(packet_loss=1.0), "packet_loss"),
        (dict(termination="never"), "termination"),
        (dict(penalty_time=-1), "penalty_time"),
        (dict(state_targets=1), "state_targets"),
        (dict(action_mask_in_obs="yes"), "action_mask_in_obs"),
        (dict(render_mode="ascii"), "render_mode"),
        (dict(render_map="uav_7"), "render_map"),
    ],
)
def test_invalid_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        search_v0.parallel_env(**kwargs)


def test_invalid_actions():
    env = search_v0.parallel_env(**small())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"uav_1.*7"):
        env.step({"uav_0": 0, "uav_1": 7, "uav_2": 0})
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": -1, "uav_1": 0, "uav_2": 0})
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": 1.5, "uav_1": 0, "uav_2": 0})
    with pytest.raises(ValueError, match="missing"):
        env.step({"uav_0": 0})
    with pytest.raises(ValueError, match="unknown agents"):
        env.step({"uav_0": 0, "uav_1": 0, "uav_2": 0, "uav_9": 0})
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": "3", "uav_1": 0, "uav_2": 0})
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": True, "uav_1": 0, "uav_2": 0})
    env.step({"uav_0": np.int64(1), "uav_1": np.array(0), "uav_2": 4})  # numpy integers are fine


def test_action_mask_in_obs_matches_infos():
    env = search_v0.parallel_env(**small(action_mask_in_obs=True))
    obs, infos = env.reset(seed=0)
    for _ in range(5):
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a])
            assert np.array_equal(obs[a]["action_mask"], infos[a]["action_mask"])
        obs, _, _, _, infos = env.step({a: 2 for a in env.agents})


@pytest.mark.parametrize("merge", ["bu", "sdm", "avg", "wiog"])
@pytest.mark.parametrize("topology", ["uav", "both"])
def test_unlimited_range_fast_path_equals_general_path(merge, topology):
    # comm_range=inf takes the dirty-cells fast path; the same env forced onto the general path
    # (links recomputed every step, merges over all cells) must give an identical whole state.
    kw = dict(
        grid_shape=(4, 5),
        n_uavs=4,
        merge=merge,
        comm_topology=topology,
        n_targets=2,
        sensors=[(0.9, 0.2), (0.8, 0.1), (0.9, 0.2), (0.95, 0.3)],
        max_cycles=80,
    )
    if merge in ("avg", "wiog"):
        # the fast path needs maps that stay identical: the option avg_unvisited="ignore" (under
        # Eq. 4.4 as printed, the default, the observer's map differs from the others')
        kw["avg_unvisited"] = "ignore"
    fast = search_v0.parallel_env(comm_range=math.inf, **kw)
    slow = search_v0.parallel_env(comm_range=math.inf, **kw)
    slow.core.comm.always_full = slow.core.comm.observed_cells_only = False
    assert fast.core.comm.observed_cells_only
    # a range covering the grid's diagonal (here sqrt(3^2 + 4^2) = 5) is unlimited too
    assert search_v0.parallel_env(comm_range=5.0, **kw).core.comm.observed_cells_only
    assert not search_v0.parallel_env(comm_range=4.99, **kw).core.comm.always_full
    for seed in range(3):
        lockstep(fast, slow, seed, ("logodds", "stamps", "cnt_pos", "cnt_neg", "known",
                                    "team_declared"))  # fmt: skip


def test_zero_range_same_cell_links_only_colocated_holders():
    # r = 0: no links at all by default (thesis section 3.2.6); with zero_range="same_cell" a
    # UAV standing on the ground station's cell (or on a teammate's) exchanges maps with it.
    kw = dict(
        grid_shape=(3, 3), n_uavs=2, comm_range=0, comm_topology="both", start="ground_station"
    )
    kw["info_format"] = "python"  # neighbours by name
    strict = search_v0.parallel_env(**kw)
    colocated = search_v0.parallel_env(zero_range="same_cell", **kw)
    _, infos = strict.reset(seed=0)
    _, infos_c = colocated.reset(seed=0)
    assert infos["uav_0"]["neighbours"] == ()
    assert set(infos_c["uav_0"]["neighbours"]) == {"uav_1", "ground_station"}
    *_, infos_c = colocated.step({"uav_0": 0, "uav_1": 4})  # uav_1 leaves the station
    assert infos_c["uav_0"]["neighbours"] == ("ground_station",)
    assert infos_c["uav_1"]["neighbours"] == ()
    # the station now holds uav_0's observation of its cell
    assert colocated.timestamps("ground_station")[0, 0] == 1
    assert colocated.timestamps("ground_station")[0, 1] == 0


# -- edge cases: r = 0 on one cell, large teams, default infos, unknown keywords ------------------


@pytest.mark.parametrize("zero_range, linked", [("none", False), ("same_cell", True)])
def test_zero_range_on_a_single_cell(zero_range, linked):
    # r = 0 links nobody under the thesis's reading (section 3.2.6), even when every holder is
    # in the one cell of a 1 x 1 grid (which a range "covering the diagonal" would suggest)
    env = search_v0.parallel_env(
        grid_shape=(1, 1),
        n_uavs=2,
        comm_range=0,
        zero_range=zero_range,
        n_targets=0,
        info_format="python",
    )
    env.reset(seed=0)
    *_, infos = env.step({"uav_0": 0, "uav_1": 0})
    expected = ("uav_1",) if linked else ()
    assert infos["uav_0"]["neighbours"] == expected
    assert env.observation_counts("uav_0").sum() == (2 if linked else 1)


@pytest.mark.parametrize("n_uavs", [64, 70])
def test_neighbours_of_large_teams(n_uavs):
    # 64 or more holders overflowed the int64 bit codes ("ground_station" appeared among the
    # neighbours under the UAV-only topology)
    env = search_v0.parallel_env(grid_shape=(5, 5), n_uavs=n_uavs, comm_range=1.5, n_targets=0,
                                 info_format="python")  # fmt: skip
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        *_, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        links = env.core.links[0]
        for i, agent in enumerate(env.possible_agents):
            expected = tuple(f"uav_{j}" for j in np.flatnonzero(links[i, :n_uavs]))
            assert infos[agent]["neighbours"] == expected
            assert "ground_station" not in infos[agent]["neighbours"]


def test_neighbour_cache_stays_bounded():
    # 30 UAVs with a lossy finite range: the cache of neighbour tuples grew without bound
    env = search_v0.parallel_env(
        grid_shape=(8, 8), n_uavs=30, comm_range=4, packet_loss=0.5, n_targets=0, max_cycles=400
    )
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        while env.agents:
            env.step({a: int(rng.integers(5)) for a in env.agents})
            assert len(env._neighbour_cache) <= 4097 + 30


@pytest.mark.parametrize("merge", ["bu", "avg", "wiog"])
def test_large_team_memory_grows_with_links_not_with_a_squared_cells(merge):
    # 100 x 100 cells, 100 UAVs, r = 10: the dense merge needed (H, H, C) arrays (BU 61 MiB,
    # AVG 326 MiB per step); over links it is the observations' 20 MiB plus a little
    import tracemalloc

    env = search_v0.parallel_env(
        grid_shape=(100, 100), n_uavs=100, comm_range=10, start="random", n_targets=0, merge=merge
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(15):
        env.step({a: int(rng.integers(5)) for a in env.agents})
    tracemalloc.start()
    try:
        for _ in range(3):
            env.step({a: int(rng.integers(5)) for a in env.agents})
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 48 * 2**20


def test_python_infos_hold_no_none_detection_is_minus_one_at_reset():
    """The "python" infos: Python values, none of them None; ``detection`` is the int -1 at
    reset (no reading yet), as in the "arrays" format (the default), and 0/1 after a step."""
    env = search_v0.parallel_env(**small(), info_format="python")
    _, infos = env.reset(seed=0)
    for info in infos.values():
        assert not any(v is None for v in info.values())
        assert type(info["detection"]) is int and info["detection"] == -1
        assert type(info["cell"]) is tuple and type(info["step"]) is int
    *_, infos = env.step({a: 0 for a in env.agents})
    assert all(type(i["detection"]) is int and i["detection"] in (0, 1) for i in infos.values())


def test_an_unknown_keyword_has_pythons_wording_and_a_suggestion():
    """Python's "got an unexpected keyword argument 'x'" (what wrappers such as TorchRL's
    GymEnv match to drop an optional argument), with the closest valid name."""
    with pytest.raises(TypeError, match=r"got an unexpected keyword argument 'frameskip'"):
        search_v0.parallel_env(frameskip=1)
    with pytest.raises(
        TypeError,
        match=r"got an unexpected keyword argument 'comm_rang' \(did you mean 'comm_range'\?\), "
        r"and 'frameskip'; valid arguments: scenario, ",
    ):
        search_v0.parallel_env(comm_rang=2.0, frameskip=1)
