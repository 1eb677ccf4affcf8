"""Every size is bounded and bad values fail at construction, before allocating, with a
ValueError naming the argument, the value and what is allowed (both envs, their vector envs and
coordinators); zero targets play like any other search; reset's failure schedule stays within
the episode; the observation env's state stays finite."""

from __future__ import annotations

import math
import tracemalloc
import warnings

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavsurv_envs  # noqa: F401  (registers the ids)
from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs._core.params import MAX_ENVS, MAX_STEPS, MEMORY_BUDGET_VARIABLE
from uavsurv_envs.multiscale import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.multiscale.config import MAX_NOISE, MAX_TARGETS
from uavsurv_envs.multiscale.config import MAX_UAVS as OBSERVATION_MAX_UAVS
from uavsurv_envs.search import PARAMS as SEARCH_PARAMS
from uavsurv_envs.search.config import MAX_GRID_SIDE, SearchConfig
from uavsurv_envs.search.config import MAX_UAVS as SEARCH_MAX_UAVS
from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv

SEARCH = dict(grid_shape=(3, 4), n_uavs=2, max_cycles=20, kernel="numpy")
OBSERVATION = dict(depth=3, n_uavs=2, n_targets=3, max_cycles=20, kernel="numpy")
MEMORY = r"would need about .* GiB of memory \(.*\), more than the budget of 8 GiB"


def _play(env, steps: int = 1) -> None:
    """reset and a few steps; the state stays finite and inside its space."""
    env.reset(seed=0)
    for _ in range(steps):
        if not env.agents:
            break
        env.step({a: env.action_space(a).sample() for a in env.agents})
    state = env.state()
    assert np.isfinite(state).all()
    assert env.state_space.contains(state)


# -- sizes ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_uavs": 10**9}, r"n_uavs must be <= 1000, got 1000000000"),
        ({"n_uavs": 2**63}, r"n_uavs must be <= 1000, got 9223372036854775808"),
        ({"grid_shape": (10**6, 10**6)}, r"grid_shape\[0\] must be <= 32768, got 1000000"),
        ({"grid_shape": (2**63, 2)}, r"grid_shape\[0\] must be <= 32768"),
        ({"grid_shape": (2, -(2**63))}, r"grid_shape\[1\] must be >= 1"),
        ({"comm_delay": 2**40}, r"comm_delay must be <= 1000 \(a message must be able to arrive "
                                r"within max_cycles=1000\), got 1099511627776"),
        ({"max_cycles": 2**64}, r"max_cycles must be <= 2147483647, got 18446744073709551616"),
        ({"max_cycles": 10**5000}, r"max_cycles must be <= 2147483647, got <an integer of about "
                                   r"5001 digits>"),
        ({"flight_time": 2**70}, r"flight_time must be <= 2147483647"),
        ({"recharge_steps": 10**400}, r"recharge_steps must be <= 2147483647"),
        ({"reward_correct": 1e300}, r"reward_correct must be <= 1e\+09"),
        ({"penalty_time": 10**400}, r"penalty_time must be finite"),
        ({"grid_shape": (20000, 20000)}, r"grid_shape=\(20000, 20000\) with n_uavs=2 " + MEMORY),
        ({"grid_shape": (100, 100), "n_uavs": 1000}, r"grid_shape=\(100, 100\) with n_uavs=1000 "
                                                     + MEMORY),
        ({"grid_shape": (400, 400), "n_uavs": 20, "comm_range": 3, "comm_delay": 400},
         r"comm_delay=400 would need about .* GiB of memory \(delayed messages \(comm_delay\) "),
    ],
)  # fmt: skip
def test_search_sizes_are_bounded(kwargs, match):
    with pytest.raises(ValueError, match=match):
        search_v0.parallel_env(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_targets": 2**63}, r"n_targets must be <= 65536, got 9223372036854775808"),
        ({"n_uavs": 10**6}, r"n_uavs must be <= 1000, got 1000000"),
        ({"max_cycles": 2**64}, r"max_cycles must be <= 2147483647"),
        ({"n_uavs": 1000, "n_targets": 65536}, r"depth=5, n_uavs=1000 with n_targets=65536 "
                                               + MEMORY),
        ({"region_size": (1e300, 10.0)}, r"region_size\[0\] must be <= 1e\+09 \(metres\)"),
        ({"region_size": (10.0, 1e-300)}, r"region_size\[1\] must be >= 0.001 \(metres\)"),
    ],
)  # fmt: skip
def test_observation_sizes_are_bounded(kwargs, match):
    with pytest.raises(ValueError, match=match):
        observation_v0.parallel_env(**kwargs)


@pytest.mark.parametrize("cls", [SearchVectorEnv, ObservationVectorEnv])
def test_vector_env_sizes_are_bounded(cls):
    with pytest.raises(ValueError, match=r"n_envs must be <= 1048576, got 1000000000"):
        cls(10**9)
    with pytest.raises(ValueError, match=r"n_envs must be <= 1048576"):
        cls(2**64)
    with pytest.raises(ValueError, match=r"n_envs=1000000 episodes of .*" + MEMORY):
        cls(10**6)
    with pytest.raises(ValueError, match="n_uavs must be <= 1000"):
        cls(2, n_uavs=10**9)
    assert cls(np.int64(3), seed=0).n_envs == 3


def test_coordinators_are_bounded_like_the_envs():
    with pytest.raises(ValueError, match="n_uavs must be <= 1000"):
        gymnasium.make("uavsurv/SearchCoordinator-v0", n_uavs=10**9)
    with pytest.raises(ValueError, match=r"grid_shape=\(20000, 20000\) with n_uavs=2 " + MEMORY):
        gymnasium.make("uavsurv/SearchCoordinator-v0", grid_shape=(20000, 20000))
    with pytest.raises(ValueError, match="n_targets must be <= 65536"):
        gymnasium.make("uavsurv/ObservationCoordinator-v0", n_targets=2**63)


@pytest.mark.parametrize(
    "build",
    [
        lambda: search_v0.parallel_env(grid_shape=(20000, 20000)),
        lambda: search_v0.parallel_env(grid_shape=(100, 100), n_uavs=1000),
        lambda: observation_v0.parallel_env(n_uavs=1000, n_targets=65536),
        lambda: SearchVectorEnv(200_000, grid_shape=(30, 30)),
        lambda: ObservationVectorEnv(MAX_ENVS, n_targets=1000),
    ],
)
def test_memory_is_refused_before_it_is_allocated(build):
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="more than the budget"):
            build()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20


def test_memory_budget_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv(MEMORY_BUDGET_VARIABLE, "0.00001")  # about 10 KiB
    with pytest.raises(ValueError, match=r"budget of 0.0\d+ MiB.*UAVSURV_MEMORY_BUDGET_GIB"):
        search_v0.parallel_env()
    monkeypatch.setenv(MEMORY_BUDGET_VARIABLE, "plenty")
    with pytest.raises(ValueError, match=r"UAVSURV_MEMORY_BUDGET_GIB must be a positive number"):
        observation_v0.parallel_env()
    monkeypatch.setenv(MEMORY_BUDGET_VARIABLE, "64")
    config = SearchConfig.create(grid_shape=(4000, 4000))  # the config only: nothing allocated
    assert 8 * 2**30 < sum(config.memory_parts().values()) < 64 * 2**30


def test_the_limits_themselves_are_usable():
    _play(search_v0.parallel_env(**{**SEARCH, "max_cycles": MAX_STEPS}))
    _play(search_v0.parallel_env(**{**SEARCH, "max_cycles": 6, "comm_delay": 6, "comm_range": 1}))
    _play(search_v0.parallel_env(**{**SEARCH, "flight_time": MAX_STEPS,
                                    "recharge_steps": MAX_STEPS}))  # fmt: skip
    _play(search_v0.parallel_env(**{**SEARCH, "grid_shape": (MAX_GRID_SIDE, 1), "n_uavs": 1}))
    _play(search_v0.parallel_env(**{**SEARCH, "grid_shape": (2, 2), "n_uavs": SEARCH_MAX_UAVS}))
    _play(observation_v0.parallel_env(**{**OBSERVATION, "max_cycles": MAX_STEPS}))
    _play(observation_v0.parallel_env(**{**OBSERVATION, "n_targets": MAX_TARGETS}))
    _play(observation_v0.parallel_env(**{**OBSERVATION, "n_uavs": OBSERVATION_MAX_UAVS}))


@pytest.mark.parametrize(
    "module, text",
    [
        (search_v0, ["each 1 to 32768", "A, 1 to 1000", "1 to 2**31 - 1", "0 to max_cycles",
                     "0 to 1e9", "memory budget"]),
        (observation_v0, ["A, 1 to 1000", "1 to 65536", "0 to 1e12", "0 or 1e-6 to 1e9",
                          "each 1e-3 to 1e9"]),
    ],
)  # fmt: skip
def test_the_limits_are_documented_in_the_argument_tables(module, text):
    flat = " ".join(module.__doc__.split())
    for piece in text:
        assert piece in flat


# -- zero targets ----------------------------------------------------------------------------------


def test_zero_targets_with_empty_target_cells_play_like_no_fixed_cells():
    empty = search_v0.parallel_env(**SEARCH, n_targets=0, target_cells=[])
    plain = search_v0.parallel_env(**SEARCH, n_targets=0)
    assert empty.config == plain.config
    assert empty.config.target_cells is None
    obs, _ = empty.reset(seed=3)
    ref, _ = plain.reset(seed=3)
    assert all(np.array_equal(obs[a], ref[a]) for a in obs)
    for _ in range(SEARCH["max_cycles"]):
        _, _, terms, truncs, _infos = empty.step({a: 4 for a in empty.agents})
    # no target: the search never terminates, it truncates at max_cycles
    assert not any(terms.values()) and all(truncs.values())
    episode = empty.last_episode
    assert episode["target_cells"] == [] and episode["missed_targets"] == 0
    assert episode["fdr"] == 0.0
    venv = SearchVectorEnv(2, seed=0, **SEARCH, n_targets=0, target_cells=np.zeros((0, 2), int))
    venv.reset()
    venv.step(np.zeros((2, 2), dtype=np.int64))


# -- failure schedules -----------------------------------------------------------------------------


def test_failure_steps_lie_within_the_episode():
    env = search_v0.parallel_env(**SEARCH)
    for step in (2**70, 21, 0, -1):
        with pytest.raises(ValueError, match=r"options\['failures'\]\['uav_0'\] must be "):
            env.reset(seed=0, options={"failures": {"uav_0": step}})
    with pytest.raises(ValueError, match=r"must be <= 20 \(a step of the episode, 1 to "
                                         r"max_cycles\), got <an integer of about 22 digits>"
                                         r"|got 1180591620717411303424"):  # fmt: skip
        env.reset(seed=0, options={"failures": {"uav_0": 2**70}})
    with pytest.raises(ValueError, match=r"options\['failures'\] must map UAV names to steps"):
        env.reset(seed=0, options={"failures": np.array([1, 2])})
    with pytest.raises(ValueError, match=r"options\['failures'\]\['uav_1'\] must be an integer"):
        env.reset(seed=0, options={"failures": {"uav_1": 3.0}})
    # the last step of the episode is a step of it (numpy names and steps are accepted)
    env.reset(seed=0, options={"failures": {np.str_("uav_1"): np.int64(20)}})
    for _ in range(19):
        env.step({a: 0 for a in env.agents})
    assert env.agents == ["uav_0", "uav_1"]
    *_, _infos = env.step({a: 0 for a in env.agents})
    assert env.last_episode["lost_uavs"] == {"uav_1": 20}
    coordinator = gymnasium.make("uavsurv/SearchCoordinator-v0", **SEARCH)
    with pytest.raises(ValueError, match=r"options\['failures'\]\['uav_0'\] must be <= 20"):
        coordinator.reset(seed=0, options={"failures": {"uav_0": 10**6}})


# -- finite floats ---------------------------------------------------------------------------------


def test_process_noise_is_bounded_and_the_state_stays_finite():
    with pytest.raises(ValueError, match=r"process_noise must be <= 1e\+12 .*got 1e\+150"):
        observation_v0.parallel_env(process_noise=1e150)
    with pytest.raises(ValueError, match=r"obs_noise must be <= 1e\+12"):
        observation_v0.parallel_env(obs_noise=1e200)
    with pytest.raises(ValueError, match=r"target_speed must be 0 or >= 1e-06 .*got 1e-300"):
        observation_v0.parallel_env(target_speed=1e-300)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow on the way
        for kernel in ("numpy", "numba"):
            extreme = dict(process_noise=MAX_NOISE, obs_noise=MAX_NOISE, target_speed=1e-6,
                           region_size=(1e-3, 1e9), kernel=kernel)  # fmt: skip
            _play(observation_v0.parallel_env(**{**OBSERVATION, **extreme}), steps=30)


def _float_params(params):
    return [p.name for p in params if p.type == "float"]


@pytest.mark.parametrize(
    "make, base, name",
    [pytest.param(search_v0.parallel_env, SEARCH, n, id=f"search-{n}")
     for n in _float_params(SEARCH_PARAMS)]
    + [pytest.param(observation_v0.parallel_env, OBSERVATION, n, id=f"observation-{n}")
       for n in _float_params(OBSERVATION_PARAMS)],
)  # fmt: skip
def test_nan_and_inf_are_refused_for_every_float(make, base, name):
    for value in (math.nan, np.float32("nan"), -math.inf, math.inf):
        if name == "comm_range" and value == math.inf:
            make(**base, comm_range=value)  # unlimited range
            continue
        with pytest.raises(ValueError, match=f"{name} must "):
            make(**base, **{name: value})


# -- numpy numbers are numbers, bools are not -----------------------------------------------------


NUMBER_CASES = [
    pytest.param(search_v0.parallel_env, SEARCH, p, id=f"search-{p.name}")
    for p in SEARCH_PARAMS if p.type in ("int", "int | None", "float")
] + [
    pytest.param(observation_v0.parallel_env, OBSERVATION, p, id=f"observation-{p.name}")
    for p in OBSERVATION_PARAMS if p.type in ("int", "int | None", "float")
]  # fmt: skip


@pytest.mark.parametrize("make, base, param", NUMBER_CASES)
def test_numpy_numbers_are_accepted_and_bools_refused(make, base, param):
    value = base.get(param.name, param.default)
    value = {"max_cycles": 20, "flight_time": 30}.get(param.name, value) if value is None else value
    plain = make(**{**base, param.name: value}).config
    if param.type == "float":  # float32 where it holds the value exactly
        kinds = (np.float64,) + ((np.float32,) if float(np.float32(value)) == value else ())
    else:
        kinds = (np.int64, np.int16, np.uint32)
    for numeric in [kind(value) for kind in kinds] + [np.array(kinds[0](value))]:
        assert make(**{**base, param.name: numeric}).config == plain
    for flag in (True, np.False_, np.array(True)):
        with pytest.raises(ValueError, match=f"{param.name} must be an? (integer|real number)"):
            make(**{**base, param.name: flag})


# -- any number: works, or a ValueError/TypeError naming the argument --------------------------


def _number_params(params):
    return [p.name for p in params if p.type in ("int", "int | None", "float")]


NUMBERS = st.one_of(
    st.integers(-3, 40),
    st.integers(-(2**70), 2**70),
    st.sampled_from([2**31 - 1, 2**31, 2**63 - 1, 2**63, 2**64, 10**400]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-2.0, 2.0),
    st.booleans(),
)


def _numpy(value):
    """The value as a numpy scalar of its kind, where it has one."""
    if isinstance(value, bool):
        return np.bool_(value)
    if isinstance(value, int):
        return np.int64(value) if -(2**63) <= value < 2**63 else value
    return np.float64(value)


@pytest.mark.parametrize(
    "make, base, name",
    [pytest.param(search_v0.parallel_env, SEARCH, n, id=f"search-{n}")
     for n in [*_number_params(SEARCH_PARAMS), "grid_shape"]]
    + [pytest.param(observation_v0.parallel_env, OBSERVATION, n, id=f"observation-{n}")
       for n in [*_number_params(OBSERVATION_PARAMS), "region_size"]],
)  # fmt: skip
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=NUMBERS, as_numpy=st.booleans())
def test_any_number_works_or_is_refused_by_name(make, base, name, value, as_numpy):
    if as_numpy:
        value = _numpy(value)
    if name in ("grid_shape", "region_size"):  # one side drawn, the other a plain value
        value = (value, base.get(name, (3, 4))[1] if name == "grid_shape" else 100.0)
    kwargs = {**base, name: value}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            env = make(**kwargs)
        except (ValueError, TypeError) as error:
            assert name in str(error) or (name in ("p", "q") and "probability" in str(error))
            return
        _play(env)
