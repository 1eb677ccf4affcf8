"""The missions beyond the thesis (chapter 7): UAV loss, flight time, no-fly / outside-region and
occluded cells, delayed links -- hand-made cases, the API with each feature on, clear errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from uavsurv_envs import search_v0
from uavsurv_envs.analysis import bayes_update
from uavsurv_envs.search import SearchConfig
from uavsurv_envs.vector import SearchVectorEnv, to_sb3

STAY, NORTH, SOUTH, WEST, EAST = range(5)


def run(env, actions_per_step):
    """Step with one action list per step (for the agents alive, in possible_agents order)."""
    out = []
    for acts in actions_per_step:
        live = [a for a in env.possible_agents if a in env.agents]
        out.append(env.step(dict(zip(live, acts, strict=False))))
    return out


# -- UAV loss ------------------------------------------------------------------------------------


def test_a_scheduled_failure_removes_the_uav_the_pettingzoo_way():
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=2, start=[(0, 0), (2, 2)],
                                 target_cells=[(1, 1)], comm_range=np.inf)  # fmt: skip
    env.reset(seed=0, options={"failures": {"uav_1": 3}})
    (_, _, term2, _, _), (obs3, rew3, term3, trunc3, infos3) = run(env, [[STAY, STAY]] * 3)[1:]
    assert term2 == {"uav_0": False, "uav_1": False}
    assert set(obs3) == set(rew3) == set(term3) == set(infos3) == {"uav_0", "uav_1"}
    assert term3 == {"uav_0": False, "uav_1": True} and not any(trunc3.values())
    assert infos3["uav_1"]["detection"] is None or infos3["uav_1"]["detection"] == -1
    assert env.agents == ["uav_0"]
    obs4, *_, infos4 = env.step({"uav_0": STAY})
    assert set(obs4) == set(infos4) == {"uav_0"}
    with pytest.raises(ValueError, match="uav_1 at step 3"):
        env.step({"uav_0": STAY, "uav_1": STAY})
    # what uav_1 shared before (steps 1-2, unlimited range) stays with uav_0
    assert env.timestamps("uav_0")[2, 2] == 2
    stats = _finish(env)
    assert stats["lost_uavs"] == {"uav_1": 3} and stats["all_lost"] is False


def test_what_a_lost_uav_had_not_shared_is_lost_with_it():
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=2, start=[(0, 0), (2, 2)],
                                 target_cells=[(1, 1)], comm_range=0.0)  # fmt: skip
    env.reset(seed=0, options={"failures": {"uav_1": 3}})
    run(env, [[STAY, STAY]] * 4)
    assert env.timestamps("uav_0")[2, 2] == 0  # never heard of uav_1's readings
    assert env.belief("uav_0")[2, 2] == 0.5


def _finish(env):
    while env.agents:
        env.step({a: STAY for a in env.agents})
    return env.last_episode


def test_all_uavs_lost_ends_the_episode():
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=2, max_cycles=50)
    env.reset(seed=1, options={"failures": {"uav_0": 2, "uav_1": 4}})
    steps = 0
    while env.agents:
        *_, terms, _, _ = env.step({a: STAY for a in env.agents})
        steps += 1
    assert steps == 4 and all(terms.values())
    assert env.last_episode["all_lost"]
    assert env.last_episode["lost_uavs"] == {"uav_0": 2, "uav_1": 4}


def test_random_failures_are_reproducible_and_have_the_given_rate():
    def losses(seed):
        env = search_v0.parallel_env(n_uavs=4, uav_failure_prob=0.05, n_targets=0, max_cycles=60)
        env.reset(seed=seed)
        return _finish(env)["lost_uavs"]

    assert losses(3) == losses(3)
    steps = [s for seed in range(60) for s in losses(seed).values()]
    # each UAV survives a step with probability 0.95: P(lost within 60 steps) = 1 - 0.95^60
    share = len(steps) / (60 * 4)
    assert abs(share - (1 - 0.95**60)) < 0.08
    assert np.mean(steps) < 30


@pytest.mark.parametrize("bad", [{"uav_9": 3}, {"uav_0": 0}, ["uav_0"]])
def test_bad_failure_schedules_are_refused(bad):
    env = search_v0.parallel_env(n_uavs=2)
    with pytest.raises(ValueError, match="failures"):
        env.reset(seed=0, options={"failures": bad})


# -- flight time ---------------------------------------------------------------------------------


def _battery_env(flight_time, recharge_steps=2):
    env = search_v0.parallel_env(grid_shape=(1, 4), n_uavs=1, n_targets=0, merge="none",
                                 start="ground_station", ground_station=(0, 0),
                                 flight_time=flight_time, recharge_steps=recharge_steps,
                                 max_cycles=40)  # fmt: skip
    _, infos = env.reset(seed=0)
    assert infos["uav_0"]["battery"] == flight_time
    return env


def test_a_battery_that_empties_away_from_the_station_loses_the_uav():
    env = _battery_env(3)
    batteries = []
    for _ in range(3):
        _, _, terms, _, infos = env.step({"uav_0": EAST})
        batteries.append(infos["uav_0"]["battery"])
    assert batteries == [2.0, 1.0, 0.0]  # the third step empties it at (0, 3)
    assert terms["uav_0"] and env.agents == []
    assert env.last_episode["lost_uavs"] == {"uav_0": 3} and env.last_episode["all_lost"]


def test_a_battery_that_empties_at_the_station_recharges_while_parked():
    env = _battery_env(2, recharge_steps=2)
    out = run(env, [[EAST], [WEST], [STAY], [STAY], [STAY]])
    assert [o[4]["uav_0"]["battery"] for o in out] == [1.0, 0.0, 1.0, 2.0, 2.0]
    assert env.agents == ["uav_0"]  # landed empty at the station: not lost


def test_the_battery_is_in_the_observation_and_the_state():
    env = search_v0.parallel_env(grid_shape=(4, 4), n_uavs=2, flight_time=10,
                                 start="ground_station")  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert obs["uav_0"].shape == (6, 4, 4)  # the battery channel after the five
    np.testing.assert_allclose(obs["uav_0"][5], 1.0)
    obs, *_ = env.step({"uav_0": SOUTH, "uav_1": STAY})
    np.testing.assert_allclose(obs["uav_0"][5], 0.9)  # one flown step of ten
    np.testing.assert_allclose(obs["uav_1"][5], 1.0)  # parked at the station
    state = env.state()
    assert state.shape[0] == env.state_space.shape[0] == 2 + 2 * 3 + 1 + 2
    np.testing.assert_allclose(state[-2:, 0, 0], [0.9, 1.0])


# -- no-fly cells, the region, occlusion --------------------------------------------------------

REGION = [[1, 1, 1, 1, 0], [1, 1, 1, 1, 0], [1, 1, 1, 1, 1], [0, 1, 1, 1, 1]]
NO_FLY = [(1, 1), (1, 2)]


def test_targets_never_in_blocked_cells_and_masks_never_enter_them():
    env = search_v0.parallel_env(grid_shape=(4, 5), n_uavs=3, n_targets=3, region_mask=REGION,
                                 no_fly_cells=NO_FLY, start="random")  # fmt: skip
    blocked = ~env.config.enterable_cells.reshape(4, 5)
    assert blocked.sum() == 5
    rng = np.random.default_rng(0)
    for seed in range(40):
        _, infos = env.reset(seed=seed)
        assert not (env.core.targets[0].reshape(4, 5) & blocked).any()
        for _ in range(15):
            for a in env.agents:
                r, c = infos[a]["cell"]
                assert not blocked[r, c]
                for move, (dr, dc) in enumerate([(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]):
                    nr, nc = r + dr, c + dc
                    inside = 0 <= nr < 4 and 0 <= nc < 5
                    assert infos[a]["action_mask"][move] == (inside and not blocked[nr, nc])
            if not env.agents:
                break
            # masked moves are taken too: they leave the UAV in place
            _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})


def test_a_move_into_a_no_fly_cell_stays_in_place():
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=1, start=[(0, 1)],
                                 no_fly_cells=[(1, 1)], n_targets=0)  # fmt: skip
    env.reset(seed=0)
    _, _, _, _, infos = env.step({"uav_0": SOUTH})
    assert tuple(infos["uav_0"]["cell"]) == (0, 1)


@pytest.mark.parametrize("merge", ["none", "bu", "sdm"])
def test_an_occluded_cell_is_observed_with_its_own_sensor(merge):
    env = search_v0.parallel_env(grid_shape=(2, 2), n_uavs=1, start=[(0, 0)],
                                 target_cells=[(1, 1)], occluded_cells=[(0, 0)], occluded_p=0.6,
                                 occluded_q=0.3, merge=merge)  # fmt: skip
    for seed in range(6):
        env.reset(seed=seed)
        _, _, _, _, infos = env.step({"uav_0": STAY})
        det = infos["uav_0"]["detection"]
        # by hand: P = 0.6 / 0.9 = 2/3 after a detection, 0.4 / 1.1 = 4/11 after none
        expected = 2 / 3 if det == 1 else 4 / 11
        assert env.belief("uav_0")[0, 0] == pytest.approx(expected, abs=1e-12)
        assert expected == pytest.approx(bayes_update(0.5, det, 0.6, 0.3))


def test_blocked_and_occluded_channels():
    env = search_v0.parallel_env(grid_shape=(4, 5), region_mask=REGION, no_fly_cells=NO_FLY,
                                 occluded_cells=[(0, 0), (3, 4)], start="random")  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert obs["uav_0"].shape == (7, 4, 5)
    np.testing.assert_array_equal(obs["uav_0"][5], ~env.config.enterable_cells.reshape(4, 5))
    assert obs["uav_0"][6].sum() == 2 and obs["uav_0"][6][0, 0] == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"no_fly_cells": [(0, 0)]}, "ground_station"),
        ({"region_mask": [[1, 0]]}, "region_mask"),
        ({"region_mask": np.zeros((10, 10))}, "at least one cell"),
        ({"occluded_cells": [(3, 3)], "no_fly_cells": [(3, 3)]}, "occluded_cells"),
        ({"target_cells": [(4, 4)], "no_fly_cells": [(4, 4)]}, "target_cells"),
        ({"occluded_p": 0.4}, "occluded_p"),
        ({"flight_time": 0}, "flight_time"),
        ({"recharge_steps": 0}, "recharge_steps"),
        ({"uav_failure_prob": 1.0}, "uav_failure_prob"),
        ({"comm_delay": -1}, "comm_delay"),
        ({"comm_delay": 2, "relay": "connected"}, "relay"),
    ],
)
def test_bad_values_get_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SearchConfig.create(**kwargs)


# -- delayed links -------------------------------------------------------------------------------


@pytest.mark.parametrize("delay", [1, 3])
def test_a_delay_of_d_steps_merges_what_was_sent_d_steps_ago(delay):
    """Two UAVs hovering over their own cells, always linked: under BU, uav_0's value of uav_1's
    cell after step t is uav_1's own value after step t - d (and nothing before step d + 1)."""
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=2, start=[(0, 0), (2, 2)],
                                 target_cells=[(2, 2)], comm_delay=delay,
                                 max_cycles=30)  # fmt: skip
    env.reset(seed=4)
    sent = {}
    for t in range(1, 12):
        env.step({"uav_0": STAY, "uav_1": STAY})
        sent[t] = env.belief("uav_1")[2, 2]  # uav_0 never observes (2, 2): this is uav_1's own
        if t <= delay:
            assert env.timestamps("uav_0")[2, 2] == 0
        else:
            assert env.timestamps("uav_0")[2, 2] == t - delay
            assert env.belief("uav_0")[2, 2] == sent[t - delay]
        if not env.agents:
            break


def test_a_delay_under_sdm_counts_each_reading_once():
    env = search_v0.parallel_env(grid_shape=(3, 3), n_uavs=2, start=[(0, 0), (2, 2)],
                                 target_cells=[(1, 1)], merge="sdm", comm_delay=2,
                                 max_cycles=30)  # fmt: skip
    env.reset(seed=0)
    for t in range(1, 9):
        env.step({"uav_0": STAY, "uav_1": STAY})
        assert env.observation_counts("uav_0")[2, 2] == max(0, t - 2)
        assert env.observation_counts("uav_0")[0, 0] == t


@pytest.mark.parametrize("merge", ["bu", "avg", "wiog"])
def test_the_delayed_merge_over_groups_equals_its_dense_reference(merge):
    kwargs = dict(grid_shape=(5, 5), n_uavs=4, merge=merge, comm_range=2.5, comm_delay=2,
                  packet_loss=0.2, uav_failure_prob=0.01, comm_topology="both",
                  max_cycles=80)  # fmt: skip
    fast, ref = search_v0.parallel_env(**kwargs), search_v0.parallel_env(**kwargs)
    ref.core.comm.column_merge = False
    rng = np.random.default_rng(1)
    for seed in range(3):
        fast.reset(seed=seed)
        ref.reset(seed=seed)
        while fast.agents:
            acts = {a: int(rng.integers(5)) for a in fast.agents}
            fast.step(acts)
            ref.step(acts)
            np.testing.assert_array_equal(fast.core.logodds, ref.core.logodds)
            np.testing.assert_array_equal(fast.core.stamps, ref.core.stamps)
        assert fast.last_episode == ref.last_episode


# -- the API with each feature on ----------------------------------------------------------------

FEATURES = {
    "loss": {"uav_failure_prob": 0.02},
    "flight_time": {"flight_time": 25, "start": "ground_station"},
    "no_fly": {"grid_shape": (4, 5), "region_mask": REGION, "no_fly_cells": NO_FLY},
    "occluded": {"occluded_cells": [(1, 1), (2, 2)], "merge": "sdm"},
    "delay": {"comm_delay": 2, "comm_range": 3.0},
}


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_the_pettingzoo_api_and_seeds_with_each_feature(name):
    env = search_v0.parallel_env(n_uavs=3, max_cycles=120, **FEATURES[name])
    parallel_api_test(env, num_cycles=150)

    def episode(seed):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        trace = []
        while env.agents:
            acts = {a: int(rng.integers(5)) for a in env.agents}
            obs, rewards, *_ = env.step(acts)
            trace.append((sorted(obs), sum(rewards.values())))
        return trace, env.last_episode

    assert episode(7) == episode(7)
    copy_env = copy.deepcopy(env)
    assert copy_env.config == env.config


def test_the_vector_env_and_sb3_view_keep_lost_rows():
    venv = SearchVectorEnv(n_envs=3, seed=0, grid_shape=(4, 4), n_uavs=2, uav_failure_prob=0.2,
                           flight_time=12, start="ground_station", max_cycles=40)  # fmt: skip
    obs, infos = venv.reset()
    assert infos["alive"].all() and (infos["battery"] == 12).all()
    rng = np.random.default_rng(0)
    seen_lost = False
    for _ in range(30):
        obs, _, _, _, infos = venv.step(rng.integers(0, 5, size=(3, 2)))
        dead = ~infos["alive"]
        if dead.any():
            seen_lost = True
            assert (obs[dead] == 0).all()
            np.testing.assert_array_equal(
                infos["action_mask"][dead], [[1, 0, 0, 0, 0]] * dead.sum()
            )
    assert seen_lost
    pytest.importorskip("stable_baselines3")
    view = to_sb3(venv)
    view.reset()
    view.step_async(np.zeros(view.num_envs, dtype=np.int64))
    _, _, _, row_infos = view.step_wait()
    assert {"alive", "battery"} <= set(row_infos[0])
