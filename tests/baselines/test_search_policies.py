"""Behaviour of the scripted search baselines (baselines.policies) on search-v0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import available_policies, make_policy
from baselines.policies.entropy import entropy_reduction_table, expected_entropy_reduction
from baselines.policies.planners import observations_on_visit
from uavsurv_envs import search_v0
from uavsurv_envs.analysis import (
    bayes_update,
    mean_observations_target,
    min_observations_target,
)

ALGORITHMS = ["random", "sweep", "US", "CS", "CCT", "CDI", "DDI", "DCI", "DCS"]
PLANNERS = ["CCT", "CDI", "DDI", "DCI"]


def parallel_env(**kwargs):
    """The search env with Python-value infos (cells as tuples, neighbours by name, the episode
    statistics in the last infos), which these tests read; the policies' decisions under the
    default array infos are the same (test_policies_decide_alike_under_both_info_formats)."""
    return search_v0.parallel_env(**{"info_format": "python", **kwargs})


def run_episode(name, seed=0, policy_kwargs=None, record=False, **env_kwargs):
    """One episode; returns (policy, env, last infos, trace of (infos, actions) per step)."""
    policy = make_policy(name, **(policy_kwargs or {}))
    env = parallel_env(**policy.env_kwargs(env_kwargs))
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    trace = []
    while env.agents:
        actions = policy.act(observations, infos)
        assert set(actions) == set(env.agents)
        for agent, action in actions.items():
            assert infos[agent]["action_mask"][action] == 1, (agent, action)
        before = {a: env.belief(a) for a in env.agents} if record else None
        observations, _, _, _, infos = env.step(actions)
        if record:
            trace.append((before, actions, infos))
    return policy, env, infos, trace


def episode_info(infos):
    return next(iter(infos.values()))["episode"]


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


# --- the required-observation logic (Alg. 3 lines 6-12) -----------------------------------------


def test_observations_on_visit():
    assert observations_on_visit(True, 1, 4, 5) == 4  # first positive: m_sigma in total
    assert observations_on_visit(True, 0, 4, 5) == 1  # first negative: move on
    assert observations_on_visit(False, 0, 4, 5) == 5  # visited: m_mu
    assert observations_on_visit(False, 1, 4, 5) == 5


def visits_of(trace, agent):
    """Maximal runs of consecutive steps in one cell: (cell, P before entering, detections)."""
    runs = []
    for before, _, infos in trace:
        if agent not in infos:
            break
        cell, detection = infos[agent]["cell"], infos[agent]["detection"]
        if runs and runs[-1][0] == cell:
            runs[-1][2].append(detection)
        else:
            runs.append((cell, float(before[agent][cell]), [detection]))
    return runs


@pytest.mark.parametrize("name", ["CDI", "DDI", "DCI"])
def test_target_cell_gets_exactly_m_sigma_observations(name):
    # p = 1: the first observation of the target is positive, and so are the m_sigma - 1 more
    # that the UAV takes there; the m_sigma-th declares the cell and ends the episode.
    p, q = 1.0, 0.4
    m_sigma = min_observations_target(p, q, 0.99)
    assert m_sigma == 6
    target = (1, 2)
    policy, env, infos, trace = run_episode(
        name, seed=0, record=True, grid_shape=(2, 4), n_uavs=1, p=p, q=q, target_cells=[target]
    )
    assert policy.required_observations == [(m_sigma, mean_observations_target(p, q, 0.99))]
    assert episode_info(infos)["declared_cells"] == [target]
    cell, prior, detections = visits_of(trace, "uav_0")[-1]
    assert cell == target and prior == 0.5 and detections == [1] * m_sigma
    assert env.observation_counts("uav_0")[target] == m_sigma
    # Every other first visit: m_sigma observations after a (false) positive, else one.
    for cell, prior, detections in visits_of(trace, "uav_0")[:-1]:
        assert prior == 0.5
        assert len(detections) == (m_sigma if detections[0] else 1), (cell, detections)


@pytest.mark.parametrize("skip_resolved", [True, False])
@pytest.mark.parametrize("name", ["CDI", "DDI"])
def test_visited_cells_get_m_mu_observations(name, skip_resolved):
    # No target: after the initial paths the UAV revisits candidate cells (P >= theta_minus),
    # taking m_mu observations in each; cells passed between waypoints are observed once.
    m_sigma, m_mu = 4, 5  # p = 0.9, q = 0.2, theta_plus = 0.99 (Eq. 5.4, 5.8)
    assert (min_observations_target(0.9, 0.2, 0.99), mean_observations_target(0.9, 0.2, 0.99)) == (
        m_sigma,
        m_mu,
    )
    policy, _, _, trace = run_episode(
        name,
        seed=2,
        record=True,
        policy_kwargs={"skip_resolved": skip_resolved},
        grid_shape=(3, 4),
        n_uavs=1,
        n_targets=0,
        max_cycles=150,
    )
    runs = visits_of(trace, "uav_0")[:-1]  # the last run may be cut by truncation
    n_revisits = 0
    for cell, prior, detections in runs:
        if prior == 0.5:
            first = m_sigma if detections[0] else 1
            assert (len(detections) - first) % m_mu == 0, (cell, prior, detections)
        else:  # a waypoint visit (m_mu, possibly repeated) or a transit cell (1)
            assert len(detections) == 1 or len(detections) % m_mu == 0, (cell, detections)
            n_revisits += len(detections) > 1
    assert n_revisits >= 3
    assert policy.replans[0] >= 2


@pytest.mark.parametrize("skip_resolved", [True, False])
def test_skip_resolved(skip_resolved):
    # Two UAVs with merged maps: with skip_resolved, a UAV never dwells in a cell that its map
    # already showed as empty (P < theta_minus) before the visit, unless it flies a
    # re-initialisation path (Alg. 3 line 17); literally (skip_resolved=False) it takes m_mu
    # observations there.
    policy = make_policy("DDI", skip_resolved=skip_resolved)
    env = parallel_env(
        **policy.env_kwargs(dict(grid_shape=(4, 5), n_uavs=2, n_targets=0, max_cycles=200))
    )
    observations, infos = env.reset(seed=1)
    policy.reset(env, seed=1)
    runs = {a: [] for a in env.agents}  # [cell, P before, length, re-initialised before]
    while env.agents:
        before = {a: env.belief(a) for a in env.agents}
        actions = policy.act(observations, infos)
        reinit = list(policy.reinitialisations)
        observations, _, _, _, infos = env.step(actions)
        for i, agent in enumerate(env.agents):
            cell = infos[agent]["cell"]
            if runs[agent] and runs[agent][-1][0] == cell and actions[agent] == 0:
                runs[agent][-1][2] += 1
            else:
                runs[agent].append([cell, float(before[agent][cell]), 1, reinit[i] > 0])
    dwells_in_empty = [
        length
        for agent_runs in runs.values()
        for _, prior, length, reinit in agent_runs[:-1]
        if prior < 0.5 and length > 1 and not reinit
    ]
    if skip_resolved:
        assert dwells_in_empty == []
    else:
        assert dwells_in_empty and all(n % 5 == 0 for n in dwells_in_empty)


def test_count_prior_cell_uses_the_cells_probability():
    # With count_prior="cell", m_mu of Eq. 5.8 is computed from the cell's probability before
    # each visit; a run of stays in one cell is a sequence of such visits.
    _, _, _, trace = run_episode(
        "DDI",
        seed=2,
        record=True,
        policy_kwargs={"count_prior": "cell"},
        grid_shape=(3, 4),
        n_uavs=1,
        n_targets=0,
        max_cycles=150,
    )
    checked = 0
    for _, prior, detections in visits_of(trace, "uav_0")[:-1]:
        if prior == 0.5 or len(detections) == 1:
            continue
        remaining, prob = list(detections), prior
        while remaining:
            count = mean_observations_target(0.9, 0.2, 0.99, prior=prob)
            assert len(remaining) >= count
            for detection in remaining[:count]:
                prob = bayes_update(prob, detection, 0.9, 0.2)
            remaining = remaining[count:]
        checked += 1
    assert checked >= 3


# --- algorithm structure -------------------------------------------------------------------------


def test_initial_mtsp_split_covers_the_grid_from_the_ground_station():
    policy, *_ = run_episode("CDI", seed=0, grid_shape=(4, 5), n_uavs=3, max_cycles=1)
    routes = policy.initial_routes
    cells = [c for route in routes for c in route]
    assert sorted(cells) == [(r, c) for r in range(4) for c in range(5)]
    assert routes[0][0] == (0, 0)  # the ground-station cell opens the first route


def test_cdi_keeps_to_its_cluster_and_ddi_does_not():
    for name, inside in (("CDI", True), ("DDI", False)):
        policy, _env, _, _ = run_episode(
            name, seed=5, grid_shape=(5, 6), n_uavs=2, n_targets=0, max_cycles=120
        )
        clusters = [np.zeros((5, 6), bool) for _ in range(2)]
        for mask, route in zip(clusters, policy.initial_routes, strict=True):
            mask[tuple(np.array(route).T)] = True
        within = [not (s & ~c).any() for s, c in zip(policy.candidates, clusters, strict=True)]
        if inside:
            assert all(within)
        else:
            assert all(s.any() for s in policy.candidates)


def test_cct_waits_at_the_ground_station_and_flies_the_first_paths_m_times():
    M = 2
    policy = make_policy("CCT", M=M)
    env = parallel_env(
        **policy.env_kwargs(dict(grid_shape=(3, 5), n_uavs=2, n_targets=0, max_cycles=300))
    )
    observations, infos = env.reset(seed=4)
    policy.reset(env, seed=4)
    iteration = policy.iterations
    starts = 0
    while env.agents:
        actions = policy.act(observations, infos)
        if policy.iterations != iteration:
            iteration = policy.iterations
            starts += 1
            # every UAV is back at the ground station when the next iteration is planned
            assert all(infos[a]["cell"] == (0, 0) for a in env.agents)
            if starts == 1:
                # the first paths were flown M times: every cell has >= M observations
                assert (env.observation_counts("ground_station") >= M).all()
            for route in policy.routes:
                assert all(policy.candidates[cell] for cell in route)
        observations, _, _, _, infos = env.step(actions)
    assert starts >= 3 and policy.reinitialisations >= 1


def test_cct_candidates_drop_cells_with_m_negatives():
    policy = make_policy("CCT", M=1)
    env = parallel_env(
        **policy.env_kwargs(dict(grid_shape=(4, 4), n_uavs=2, n_targets=0, max_cycles=400))
    )
    observations, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    iteration = policy.iterations
    checked = 0
    while env.agents:
        before = env.observation_counts("ground_station", kind="negative")
        reinit = policy.reinitialisations
        actions = policy.act(observations, infos)
        if policy.iterations != iteration and policy.reinitialisations == reinit:
            # no re-initialisation: every remaining candidate has had no negative observation
            # since the last initialisation, in particular none so far if there was none
            if reinit == 0:
                assert not (policy.candidates & (before >= 1)).any()
                checked += 1
        iteration = policy.iterations
        observations, _, _, _, infos = env.step(actions)
    assert checked >= 1


# --- DCS -----------------------------------------------------------------------------------------


def test_entropy_reduction():
    p, q = 0.9, 0.2
    prob = np.array([0.0, 0.111, 0.5, 0.818, 1.0])
    table = entropy_reduction_table(prob, 4, p, q)
    assert table.shape == (5, 5)
    assert np.all(table[0] == 0.0)
    assert np.allclose(table[:, [0, -1]], 0.0)
    assert np.all(np.diff(table, axis=0)[:, 1:-1] > 0)  # more observations, more information
    # one observation of an unvisited cell, by hand: H(0.5) - E[H(posterior)]
    h = lambda x: -(x * math.log(x) + (1 - x) * math.log(1 - x))  # noqa: E731
    by_hand = h(0.5) - (0.55 * h(0.45 / 0.55) + 0.45 * h(0.05 / 0.45))
    assert math.isclose(table[1, 2], by_hand, rel_tol=1e-12)
    assert np.allclose(expected_entropy_reduction(prob, 2, p, q), table[2])
    assert np.allclose(
        expected_entropy_reduction(prob, [0, 1, 2, 3, 4], p, q), table[[0, 1, 2, 3, 4], range(5)]
    )


def test_dcs_teammates_in_range_split_up():
    # Two UAVs leave the ground station together; with each other's intentions they cover
    # (almost) disjoint cells: at most one shared cell in the first 6 steps.
    for seed in range(6):
        *_, trace = run_episode(
            "DCS",
            seed=seed,
            record=True,
            grid_shape=(6, 7),
            n_uavs=2,
            start="ground_station",
            n_targets=0,
            max_cycles=6,
        )
        cells = [{step[2][a]["cell"] for step in trace} for a in ("uav_0", "uav_1")]
        assert len(cells[0] | cells[1]) >= 11, (seed, cells)


# --- statistics ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_ddi_is_faster_than_us():
    runs = 150
    times = {}
    for name in ("US", "DDI"):
        times[name] = np.array(
            [
                episode_info(
                    run_episode(
                        name, seed=s, grid_shape=(10, 10), n_uavs=3, start="ground_station"
                    )[2]
                )["search_time"]
                for s in range(runs)
            ]
        )
    assert times["DDI"].mean() < 0.5 * times["US"].mean(), {k: v.mean() for k, v in times.items()}


@pytest.mark.parametrize("name", ["CDI", "DDI", "DCI", "auction"])
def test_a_cell_mathematically_on_theta_minus_is_a_candidate(name):
    # With q = 1 - p a detection and a miss cancel (Eq. 4.1): P = 0.5 in exact arithmetic,
    # 0.5 - 2e-16 in float64 here (the last bit of log may differ on another CPU). The thesis's
    # rule theta_minus <= P (Alg. 4, 5) keeps such a cell a candidate on every CPU.
    from uavsurv_envs.search.occupancy import log_likelihood_ratios, prob_from_logodds

    lp, ln = log_likelihood_ratios(0.9, 0.1)
    on_threshold = float(prob_from_logodds(np.array([lp + ln]))[0])
    assert abs(on_threshold - 0.5) < 1e-12
    policy = make_policy(name)
    env = parallel_env(
        **policy.env_kwargs(dict(grid_shape=(4, 4), n_uavs=2, p=0.9, q=0.1, max_cycles=50))
    )
    env.reset(seed=0)
    policy.reset(env, seed=0)
    belief = np.full((4, 4), 0.05)
    belief[1, 2] = on_threshold
    belief[2, 1] = 0.5 - 1e-6  # clearly below: no candidate
    if name == "auction":
        candidates = policy.item_sets("uav_0", (0, 0), belief)[0]
    else:
        candidates = policy._select_candidates(0, belief)
        assert policy._is_candidate(on_threshold) and not policy._is_candidate(0.5 - 1e-6)
    assert candidates[1, 2] and not candidates[2, 1]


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
