"""The rules of the scripted search planners on search-v0: the required observations of
Alg. 3 (lines 6-12), the structure of CCT, CDI, DDI and DCI (Alg. 1-5), DCS's entropy
reduction and the statistics they are compared by."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import make_policy
from baselines.policies.entropy import entropy_reduction_table, expected_entropy_reduction
from baselines.policies.planners import observations_on_visit
from tests.baselines.helpers import episode_info, parallel_env, run_episode
from uavsurv_envs.analysis import (
    bayes_update,
    mean_observations_target,
    min_observations_target,
)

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


def cct_episode(M, grid_shape, max_cycles, seed):
    """CCT with ``M`` on an empty grid with two UAVs, reset with ``seed``:
    ``(policy, env, observations, infos)``."""
    policy = make_policy("CCT", M=M)
    kwargs = dict(grid_shape=grid_shape, n_uavs=2, n_targets=0, max_cycles=max_cycles)
    env = parallel_env(**policy.env_kwargs(kwargs))
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    return policy, env, observations, infos


def test_cct_waits_at_the_ground_station_and_flies_the_first_paths_m_times():
    M = 2
    policy, env, observations, infos = cct_episode(M, (3, 5), max_cycles=300, seed=4)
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
    policy, env, observations, infos = cct_episode(1, (4, 4), max_cycles=400, seed=0)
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
