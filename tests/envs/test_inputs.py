"""Bad input gets a clear error; numpy values that are unambiguous are accepted."""

import numpy as np
import pytest

from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs.multiscale import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.search import PARAMS as SEARCH_PARAMS
from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv, to_sb3

ENVS = {
    "search": (search_v0.parallel_env, SEARCH_PARAMS, {"grid_shape": (3, 4), "kernel": "numpy"}),
    "observation": (observation_v0.parallel_env, OBSERVATION_PARAMS, {"depth": 3,
                                                                      "kernel": "numpy"}),
}  # fmt: skip
CHOICES = {
    "search": {"scenario": "ch4", "start": "ground_station", "zero_range": "same_cell",
               "relay": "connected", "merge": "avg", "avg_unvisited": "ignore",
               "merge_receivers": "outdated", "merge_simultaneous": "lowest_index",
               "comm_topology": "both", "termination": "team",
               "info_format": "arrays", "kernel": "numpy", "render_mode": "rgb_array",
               "render_map": "uav_1"},
    "observation": {"scenario": "ch6", "start": "random_leaves", "info_format": "arrays",
                    "render_mode": "rgb_array", "kernel": "numpy"},
}  # fmt: skip
"""A valid value of every choice (string) argument of both envs."""
CHOICE_CASES = [
    (env, name, value) for env, table in CHOICES.items() for name, value in table.items()
]


def test_every_choice_argument_is_covered():
    for env, (_, params, _) in ENVS.items():
        assert [p.name for p in params if p.type.startswith("str")] == list(CHOICES[env])


@pytest.mark.parametrize("env, name, value", CHOICE_CASES)
def test_a_numpy_string_is_its_choice(env, name, value):
    make, _, base = ENVS[env]
    base = {} if name == "scenario" else {**base, name: value}
    plain = make(**{**base, name: value}).config
    for given in (np.str_(value), np.array(value)):
        config = make(**{**base, name: given}).config
        assert config == plain
        assert type(getattr(config, name)) is str


@pytest.mark.parametrize("env, name, value", CHOICE_CASES)
def test_an_array_or_another_type_is_no_choice(env, name, value):
    make, _, base = ENVS[env]
    for given in (np.array([value]), np.array([value, "x"]), np.array([[value]]), True, 1,
                  b"x", [value], 0.5):  # fmt: skip
        with pytest.raises(ValueError, match=f"{name}|scenario") as error:
            make(**{**base, name: given})
        assert "ambiguous" not in str(error.value)


@pytest.mark.parametrize("env", ENVS)
def test_no_argument_lets_numpy_judge_an_array(env):
    # any argument given an array (of its default, of two values, nested) is accepted as a
    # sequence or refused by name, never with numpy's "truth value of an array is ambiguous"
    make, params, base = ENVS[env]
    for p in params:
        default = p.default if p.default is not None else 1
        for given in (np.array([default, default], dtype=object), np.array([[default]]),
                      np.array([True, False])):  # fmt: skip
            try:
                make(**{**base, p.name: given})
            except (ValueError, TypeError) as error:
                assert p.name in str(error) or p.name in ("p", "q", "scenario"), str(error)
                assert "ambiguous" not in str(error)


def test_search_env_accepts_numpy_shapes_cells_and_flags():
    plain = search_v0.parallel_env(
        grid_shape=(6, 7),
        n_uavs=2,
        target_cells=[(1, 2)],
        start=[(0, 0), (5, 6)],
        ground_station=(0, 1),
        sensors=[(0.9, 0.2), (0.8, 0.1)],
        action_mask_in_obs=True,
    )
    arrays = search_v0.parallel_env(
        grid_shape=np.array([6, 7]),
        n_uavs=np.int64(2),
        target_cells=np.array([[1, 2]]),
        start=np.array([[0, 0], [5, 6]]),
        ground_station=np.array([0, 1]),
        sensors=np.array([[0.9, 0.2], [0.8, 0.1]]),
        action_mask_in_obs=np.True_,
    )
    assert arrays.config == plain.config
    obs_a, _ = plain.reset(seed=3)
    obs_b, _ = arrays.reset(seed=np.int64(3))
    assert all(np.array_equal(obs_a[a]["observation"], obs_b[a]["observation"]) for a in obs_a)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"grid_shape": np.array([10.0, 10.0])}, "grid_shape"),
        ({"grid_shape": np.array([10, 10, 2])}, "grid_shape"),
        ({"target_cells": np.array([[1, 2, 3]])}, "target_cells"),
        ({"ground_station": np.array([0, 99])}, "ground_station"),
        ({"state_targets": np.array([True, False])}, "state_targets"),
        ({"sensors": np.array([[0.9, 0.2]])}, "sensors"),
        ({"p": np.True_}, "p"),
    ],
)
def test_search_env_rejects_ambiguous_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        search_v0.parallel_env(**kwargs)


def test_observation_env_accepts_numpy_region_start_and_shape_one_actions():
    plain = observation_v0.parallel_env(region_size=(512.0, 256.0), n_uavs=2, start=[(2, 0, 1)] * 2)
    arrays = observation_v0.parallel_env(
        region_size=np.array([512.0, 256.0]), n_uavs=2, start=np.array([[2, 0, 1], [2, 0, 1]])
    )
    assert arrays.config == plain.config
    plain.reset(seed=1)
    arrays.reset(seed=np.int64(1))
    out_a = plain.step({"uav_0": 3, "uav_1": 4})
    # the shape-(1,) arrays of the documented action shape, and 0-d arrays
    out_b = arrays.step({"uav_0": np.array([3]), "uav_1": np.array(4)})
    assert out_a[1] == out_b[1]
    with pytest.raises(ValueError, match="uav_0"):
        arrays.step({"uav_0": np.array([3, 4]), "uav_1": 0})
    with pytest.raises(ValueError, match="uav_0"):
        arrays.step({"uav_0": np.array([3.0]), "uav_1": 0})


@pytest.mark.parametrize("make", [search_v0.parallel_env, observation_v0.parallel_env])
def test_step_errors_say_what_is_wrong(make):
    env = make()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({a: 0 for a in env.possible_agents})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="dict mapping agent names"):
        env.step(None)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=1.5)


def test_search_env_accepts_shape_one_actions():
    env = search_v0.parallel_env(n_uavs=2)
    env.reset(seed=0)
    *_, infos = env.step({"uav_0": np.array([4]), "uav_1": np.int8(2)})
    assert infos["uav_0"]["step"] == 1


@pytest.mark.parametrize("cls", [SearchVectorEnv, ObservationVectorEnv])
def test_vector_env_seed_bounds(cls):
    with pytest.raises(ValueError, match="seed must be <= "):
        cls(2, seed=2**63 - 1)
    with pytest.raises(ValueError, match="seed"):
        cls(2, seed=-5)
    with pytest.raises(ValueError, match="n_envs"):
        cls(np.True_)
    venv = cls(2, seed=np.int64(2**62))
    venv.reset()
    assert venv.episode_seed.tolist() == [2**62, 2**62 + 1]


def test_sb3_view_refuses_to_truncate_float_actions():
    pytest.importorskip("stable_baselines3")
    view = to_sb3(SearchVectorEnv(1, seed=0, n_uavs=2))
    view.reset()
    with pytest.raises(ValueError, match=r"4\.9"):
        view.step(np.array([4.9, -0.7]))
    with pytest.raises(ValueError, match="one action per row"):
        view.step(np.array([1, 2, 3]))
    # whole-number floats are unambiguous
    obs = view.step(np.array([4.0, 2.0]))[0]
    assert obs.shape[0] == 2


def test_check_action_array():
    # the one check of (episodes, UAVs) action arrays (vector envs, batched cores, step_actions)
    from uavsurv_envs.validation import check_action_array

    good = np.array([[0, 4], [2, 1]])
    assert check_action_array(good, (2, 2), 5) is not None
    assert check_action_array(np.array([[0, 9], [2, 1]]), (2, 2), 5, rows=[1]).shape == (2, 2)
    with pytest.raises(ValueError, match=r"integer array of shape \(2, 2\), got float64"):
        check_action_array(good.astype(float), (2, 2), 5)
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        check_action_array(good, (3, 2), 5)
    with pytest.raises(ValueError, match=r"in \[0, 4\], got 0..9"):
        check_action_array(np.array([[0, 9], [2, 1]]), (2, 2), 5)
    with pytest.raises(ValueError, match=r"got -1..0"):
        check_action_array(np.array([[0, 9], [-1, 0]]), (2, 2), 5, rows=[1])
