"""Flight time (``flight_time``, ``recharge_steps``): the battery stays in ``[0, flight_time]``,
so the observation's and ``state()``'s battery fractions stay in their spaces
(uavsurv_envs/search/stages.py, ``stages.fly``). Hand-made cases on non-square grids, and a
property test over random (also blocked) actions."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavsurv_envs import search_v0

STAY, NORTH, SOUTH, WEST, EAST = range(5)


def _in_spaces(env, obs) -> None:
    for agent, o in obs.items():
        assert env.observation_space(agent).contains(o), agent
    assert env.state_space.contains(env.state())


def _battery(env) -> np.ndarray:
    return env.core.battery[0].copy()


def test_a_blocked_move_at_the_station_parks_like_a_stay():
    """The repro: a UAV at the station pushing against the grid's edge, for many steps."""
    env = search_v0.parallel_env(grid_shape=(1, 2), n_uavs=1, flight_time=2, start="ground_station",
                                 n_targets=0, max_cycles=200)  # fmt: skip
    obs, _ = env.reset(seed=0)
    _in_spaces(env, obs)
    for _ in range(150):
        obs, _, term, trunc, infos = env.step({"uav_0": WEST})
        _in_spaces(env, obs)
        assert infos["uav_0"]["battery"] == 2.0  # parked: full, and it stays full
        assert not term["uav_0"] and not trunc["uav_0"]
    assert env.core.pos[0, 0] == 0 and env.core.alive.all()


def test_a_blocked_move_at_the_station_recharges():
    env = search_v0.parallel_env(grid_shape=(1, 3), n_uavs=1, flight_time=4, recharge_steps=4,
                                 start="ground_station", n_targets=0, max_cycles=50)  # fmt: skip
    env.reset(seed=0)
    out = [(EAST, 3.0), (EAST, 2.0), (WEST, 1.0), (WEST, 0.0)]  # home, empty: not lost
    blocked = [(NORTH, 1.0), (WEST, 2.0), (SOUTH, 3.0), (STAY, 4.0), (WEST, 4.0)]
    for action, battery in out + blocked:
        env.step({"uav_0": action})
        assert _battery(env)[0] == battery, action
    assert env.core.alive.all()


def test_leaving_the_station_empty_loses_the_uav_at_zero():
    env = search_v0.parallel_env(grid_shape=(1, 3), n_uavs=2, flight_time=2, start="ground_station",
                                 n_targets=0, max_cycles=50)  # fmt: skip
    env.reset(seed=0)
    env.step({"uav_0": EAST, "uav_1": STAY})  # uav_0: 1 left
    env.step({"uav_0": WEST, "uav_1": STAY})  # lands empty at the station: not lost
    assert env.core.alive.all() and _battery(env)[0] == 0.0
    obs, _, term, _, _ = env.step({"uav_0": EAST, "uav_1": STAY})  # flies off empty
    assert term["uav_0"] and not env.core.alive[0, 0]
    assert _battery(env)[0] == 0.0  # not -1
    _in_spaces(env, obs)
    for _ in range(5):
        obs, *_ = env.step({"uav_1": STAY})
        _in_spaces(env, obs)
        assert _battery(env)[0] == 0.0


def test_a_fractional_remainder_is_spent_whole_and_the_loss_step_is_unchanged():
    # flight_time 3, recharge_steps 2: 1.5 a parked step
    env = search_v0.parallel_env(grid_shape=(1, 4), n_uavs=1, flight_time=3, recharge_steps=2,
                                 start="ground_station", n_targets=0, max_cycles=50)  # fmt: skip
    env.reset(seed=0)
    expected = [(EAST, 2.0), (WEST, 1.0), (STAY, 2.5), (EAST, 1.5), (EAST, 0.5)]
    for action, battery in expected:
        env.step({"uav_0": action})
        assert _battery(env)[0] == battery
    assert env.core.alive.all()
    obs, _, term, _, _ = env.step({"uav_0": EAST})  # 0.5 - 1 -> 0, away from the station: lost
    assert term["uav_0"] and env.core.lost_at[0, 0] == len(expected) + 1
    assert _battery(env)[0] == 0.0
    _in_spaces(env, obs)


@st.composite
def flight_setting(draw):
    rows, cols = draw(st.integers(1, 4)), draw(st.integers(1, 5))
    kw = dict(
        grid_shape=(rows, cols),
        n_uavs=draw(st.integers(1, 3)),
        n_targets=draw(st.integers(0, 1)),
        flight_time=draw(st.integers(1, 6)),
        recharge_steps=draw(st.integers(1, 4)),
        start=draw(st.sampled_from(["random", "ground_station"])),
        ground_station=(draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))),
        merge=draw(st.sampled_from(["bu", "sdm"])),
        comm_delay=draw(st.sampled_from([0, 1])),
        max_cycles=draw(st.integers(5, 60)),
    )
    gs = kw["ground_station"]
    if rows * cols > 2 and draw(st.booleans()):
        blocked = next((r, c) for r in range(rows) for c in range(cols) if (r, c) != gs)
        if kw["n_targets"] < rows * cols - 1:
            kw["no_fly_cells"] = [blocked]
    return kw


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=flight_setting(), seed=st.integers(0, 10_000))
def test_observations_and_state_stay_in_their_spaces_with_flight_time(kw, seed):
    env = search_v0.parallel_env(**kw)
    rng = np.random.default_rng(seed)
    for episode in range(2):
        obs, _ = env.reset(seed=seed + episode)
        _in_spaces(env, obs)
        while env.agents:
            # any action, also the masked ones: a blocked move stays in place
            obs, *_ = env.step({a: int(rng.integers(5)) for a in env.agents})
            _in_spaces(env, obs)
            battery = env.core.battery
            assert ((battery >= 0.0) & (battery <= kw["flight_time"])).all()
