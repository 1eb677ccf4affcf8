"""Behaviour of the scripted search baselines (baselines.policies) on search-v0: the registry,
parameters and env settings, every algorithm finishing, determinism, both info formats (the
planners' rules: test_search_planners.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import available_policies, make_policy
from tests.baselines.helpers import episode_info, parallel_env, run_episode
from uavsurv_envs import search_v0
from uavsurv_envs.analysis import (
    mean_observations_target,
    min_observations_target,
)

ALGORITHMS = ["random", "sweep", "US", "CS", "CCT", "CDI", "DDI", "DCI", "DCS"]
PLANNERS = ["CCT", "CDI", "DDI", "DCI"]


# --- registry, parameters, env settings ---------------------------------------------------------


def test_all_names_registered():
    assert set(ALGORITHMS) <= set(available_policies())


def _documented_requirements() -> dict[str, dict[str, object]]:
    """The "required env settings" column of the table on baselines.policies' page."""
    import ast
    import re

    import baselines.policies as page

    lines = page.__doc__.splitlines()
    rules = [i for i, line in enumerate(lines) if line.startswith("=========  ===")]
    columns = [m.start() for m in re.finditer(r"=+", lines[rules[0]])]
    table: dict[str, str] = {}
    name = None
    for line in lines[rules[1] + 1 : rules[2]]:
        if line[: columns[1]].strip():
            name = line[: columns[1]].strip()
            table[name] = ""
        table[name] += " " + line[columns[3] :]
    out: dict[str, dict[str, object]] = {}
    for name, text in table.items():
        pairs = re.findall(r"``(\w+)=(\"[^\"]*\")``", text)
        same_as = re.fullmatch(r"\s*as (\w+)\s*", text)  # "as CDI"
        out[name] = (
            dict(out[same_as.group(1)])
            if same_as
            else {key: ast.literal_eval(value) for key, value in pairs}
        )
    return out


def test_required_env_settings_are_the_documented_ones_and_enforced():
    documented = _documented_requirements()
    assert set(documented) == set(ALGORITHMS) | {"random"}
    for name, settings in documented.items():
        policy = make_policy(name)
        assert dict(policy.required_env_kwargs) == settings, name
        assert policy.name == name
        assert policy.centralized == (name == "CCT")
        for key, value in settings.items():  # a conflicting setting is refused, naming it
            other = "both" if value != "both" else "uav"
            with pytest.raises(ValueError, match=key):
                policy.env_kwargs({key: other})
        assert policy.env_kwargs({"n_uavs": 2}) == {"n_uavs": 2, **settings}


def test_solver_is_exposed():
    for name in PLANNERS:
        assert make_policy(name).solver == "builtin"
        assert make_policy(name, solver="ortools").solver == "ortools"
    for name in ["random", "sweep", "US", "CS", "DCS"]:
        assert make_policy(name).solver is None  # no planner


@pytest.mark.parametrize(
    ("name", "kwargs", "match"),
    [
        ("nope", {}, "unknown policy 'nope'"),
        ("dds", {}, "unknown policy"),
        ("CCT", {"M": 0}, "M must be >= 1"),
        ("CCT", {"M": 1.5}, "M must be an integer"),
        ("CCT", {"theta_minus": 0.5}, "invalid arguments for policy 'CCT'"),
        ("DDI", {"theta_minus": 0.0}, "theta_minus must be > 0"),
        ("CDI", {"theta_minus": 1.5}, "theta_minus must be <= 1"),
        ("DCI", {"count_prior": "uniform"}, "count_prior must be one of"),
        ("DDI", {"solver": "gurobi"}, "solver must be one of"),
        ("US", {"solver": "builtin"}, "invalid arguments"),  # the sweep does not plan
        ("DCS", {"solver": "builtin"}, "invalid arguments"),
        ("DDI", {"metric": "chebyshev"}, "metric must be one of"),
        ("CCT", {"time_limit": 0}, "time_limit must be > 0"),
        ("DCS", {"horizon": 0}, "horizon must be >= 1"),
        ("DCS", {"horizon": 6}, "horizon must be <= 5"),
        ("DCS", {"discount": 0.0}, "discount must be > 0"),
        ("US", {"M": 2}, "invalid arguments for policy 'US'"),
        ("random", {"allow_stay": 1}, "allow_stay must be True or False"),
    ],
)
def test_invalid_names_and_parameters(name, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_policy(name, **kwargs)


def test_conflicting_env_settings_are_rejected():
    with pytest.raises(ValueError, match="US needs the environment setting merge='none'"):
        make_policy("US").env_kwargs({"merge": "bu"})
    with pytest.raises(ValueError, match="comm_topology='ground_station'"):
        make_policy("DCI").env_kwargs({"comm_topology": "uav"})
    with pytest.raises(ValueError, match="start='ground_station'"):
        make_policy("CCT").env_kwargs({"start": "random"})
    env = parallel_env(merge="bu", start="ground_station")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="merge='none'"):
        make_policy("US").reset(env, seed=0)
    with pytest.raises(ValueError, match="comm_topology='ground_station'"):
        make_policy("CCT").reset(env, seed=0)


def test_theta_minus_must_be_below_theta_plus():
    policy = make_policy("DDI", theta_minus=0.95)
    env = parallel_env(**policy.env_kwargs({"theta_plus": 0.9}))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="theta_minus must be < the env's theta_plus"):
        policy.reset(env, seed=0)


def test_act_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        make_policy("DDI").act({"uav_0": None}, {"uav_0": {"cell": (0, 0)}})


# --- every algorithm finishes --------------------------------------------------------------------

# (grid, A, B): A = 1..5 and B = 1..3 on non-square, square and single-row grids.
SCENARIOS = [
    ((3, 4), 1, 1),
    ((4, 3), 2, 3),
    ((5, 5), 3, 2),
    ((2, 6), 4, 1),
    ((4, 5), 5, 3),
    ((1, 5), 2, 2),
]


@pytest.mark.parametrize("name", ALGORITHMS)
@pytest.mark.parametrize(("grid", "n_uavs", "n_targets"), SCENARIOS)
def test_every_algorithm_finishes(name, grid, n_uavs, n_targets):
    n_cells = grid[0] * grid[1]
    env_kwargs = dict(grid_shape=grid, n_uavs=n_uavs, n_targets=n_targets)
    if name in ("US", "CS", "sweep", "random", "DCS"):
        env_kwargs["start"] = "ground_station"
    for seed in range(2):
        *_, infos = run_episode(name, seed=seed, max_cycles=80 * n_cells, **env_kwargs)[:3]
        ep = episode_info(infos)
        assert ep["terminated"], (name, grid, n_uavs, n_targets, seed)
        assert ep["n_declared"] >= n_targets
        assert ep["search_time"] <= 80 * n_cells


def test_limited_and_no_communication_still_finish():
    for name in ["CS", "CCT", "CDI", "DDI", "DCI", "DCS"]:
        for comm_range in (0.0, 2.0):
            *_, infos = run_episode(
                name, seed=1, grid_shape=(4, 5), n_uavs=3, comm_range=comm_range, max_cycles=4000
            )[:3]
            assert episode_info(infos)["terminated"], (name, comm_range)


def test_sweeps_and_dcs_from_random_starts():
    for name in ["random", "sweep", "US", "CS", "DCS"]:
        *_, infos = run_episode(
            name, seed=3, grid_shape=(5, 4), n_uavs=3, start="random", max_cycles=4000
        )[:3]
        assert episode_info(infos)["terminated"], name


def test_dci_equals_ddi_without_and_with_full_communication():
    # Section 5.4.3: "DDI and DCI generate exactly the same results when either r = 0 or r
    # covers the whole search region".
    for comm_range in (0.0, math.inf):
        for seed in range(3):
            kwargs = dict(seed=seed, grid_shape=(5, 6), n_uavs=3, comm_range=comm_range)
            ddi = episode_info(run_episode("DDI", **kwargs)[2])
            dci = episode_info(run_episode("DCI", **kwargs)[2])
            assert ddi["search_time"] == dci["search_time"]
            assert ddi["declared_cells"] == dci["declared_cells"]


def test_heterogeneous_sensors_get_their_own_counts():
    policy, *_ = run_episode(
        "DDI", seed=0, grid_shape=(3, 3), n_uavs=2, sensors=[(0.9, 0.2), (1.0, 0.4)], max_cycles=2
    )
    assert policy.required_observations == [
        (min_observations_target(0.9, 0.2, 0.99), mean_observations_target(0.9, 0.2, 0.99)),
        (min_observations_target(1.0, 0.4, 0.99), mean_observations_target(1.0, 0.4, 0.99)),
    ]


def test_max_cycles_truncates():
    *_, infos = run_episode("DDI", seed=0, grid_shape=(4, 4), n_uavs=2, n_targets=0, max_cycles=37)[
        :3
    ]
    ep = episode_info(infos)
    assert ep["truncated"] and ep["search_time"] == 37


# --- determinism ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALGORITHMS)
def test_deterministic_given_the_seed(name):
    def actions(seed):
        *_, trace = run_episode(
            name, seed=seed, record=True, grid_shape=(4, 5), n_uavs=3, n_targets=0, max_cycles=60
        )
        return [sorted(step[1].items()) for step in trace]

    assert actions(3) == actions(3)
    if name not in ("CCT", "CDI", "DDI", "DCI"):  # planners use no randomness of their own
        assert actions(3) != actions(4)


def test_an_env_without_the_policys_settings_says_how_to_build_the_right_one():
    """``make_policy("DDI")`` then an env with the defaults: the error names every setting DDI
    needs (``policy.required_env_kwargs``), a constructor call that works, and the helper."""
    policy = make_policy("DDI")
    env = parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError) as info:
        policy.reset(env, seed=0)
    message = str(info.value)
    assert message.startswith("DDI needs the environment setting start='ground_station', "
                              "but the environment has start='random'.")  # fmt: skip
    assert "policy.required_env_kwargs" in message
    assert "search_v0.parallel_env(**policy.env_kwargs(your_kwargs))" in message
    call = message.split("policy.required_env_kwargs): ")[1].split(" with your other")[0]
    fixed = eval(call, {"search_v0": search_v0})  # the copy-pasted call
    fixed.reset(seed=0)
    policy.reset(fixed, seed=0)
    assert dict(policy.required_env_kwargs) == {k: getattr(fixed.config, k)
                                                for k in policy.required_env_kwargs}  # fmt: skip


# --- info formats ------------------------------------------------------------------------------


def _actions_of(name, info_format, **env_kwargs):
    policy = make_policy(name)
    env = search_v0.parallel_env(**policy.env_kwargs(env_kwargs), info_format=info_format)
    observations, infos = env.reset(seed=3)
    policy.reset(env, seed=3)
    actions = []
    while env.agents:
        step = policy.act(observations, infos)
        actions.append(step)
        observations, _, _, _, infos = env.step(step)
    return actions, env.last_episode


@pytest.mark.parametrize("name", [*ALGORITHMS, "auction"])
@pytest.mark.parametrize("comm_range", [math.inf, 2.0])
def test_policies_decide_alike_under_both_info_formats(name, comm_range):
    """Every search policy makes the same moves, step for step, from the default array infos
    (neighbours a 0/1 row per holder, cells as arrays) and from the "python" ones (neighbours
    by name, cells as tuples); links come and go at r = 2."""
    kwargs = {"grid_shape": (5, 6), "n_uavs": 3, "comm_range": comm_range, "max_cycles": 120}
    arrays, episode = _actions_of(name, "arrays", **kwargs)
    python, episode_python = _actions_of(name, "python", **kwargs)
    assert arrays == python and episode == episode_python


def test_neighbour_names_reads_both_info_formats():
    from baselines.policies.common import neighbour_names

    holders = ["uav_0", "uav_1", "uav_2", "ground_station"]
    row = np.array([1, 0, 1, 1], dtype=np.int8)
    assert neighbour_names(row, holders) == ("uav_0", "uav_2", "ground_station")
    assert neighbour_names(("uav_1",), holders) == ("uav_1",)
    assert neighbour_names(None, holders) == () == neighbour_names(np.zeros(4, np.int8), holders)
    with pytest.raises(ValueError, match="a 0/1 neighbours row of 4 holders needs their 4 names"):
        neighbour_names(row, holders[:2])
