"""The thesis's chapter-5 planners: CCT (Alg. 1, 2), CDI (Alg. 3, 4), DDI (Alg. 5) and DCI
(section 5.3.4), over TSP/MTSP paths (:mod:`baselines.planning`) and the waypoint follower
(:mod:`baselines.follower`); the observation counts, candidate sets and iterations are
documented in :mod:`baselines.policies`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs.analysis import mean_observations_target, min_observations_target
from uavsurv_envs.search.actions import Cell
from uavsurv_envs.validation import check_bool, check_choice, check_float, check_int

from ..follower import WaypointFollower
from ..interface import Actions, Infos, Observations, register_policy
from ..planning import METRICS, SOLVERS, solve_mtsp, solve_tsp
from .common import CANDIDATE_TOL, GROUND_STATION, SearchPolicy, cells_of

__all__ = ["CCTPolicy", "CDIPolicy", "DCIPolicy", "DDIPolicy", "observations_on_visit"]

COUNT_PRIORS = ("initial", "cell")
_UNVISITED_TOL = 1e-12


def observations_on_visit(unvisited: bool, detection: int | None, m_sigma: int, m_mu: int) -> int:
    """Total number of observations to take in a waypoint on this visit (Alg. 3 lines 6-12).

    Args:
        unvisited: whether the cell had ``P == 0.5`` in the UAV's map before the visit.
        detection: outcome of the first observation of the visit (taken on entering the cell).
        m_sigma: minimum number of observations to declare a target cell (Eq. 5.4).
        m_mu: average number of observations to declare a target cell (Eq. 5.8).

    Returns:
        The number of observations including the first one (>= 1): ``m_sigma`` after a positive
        first observation of an unvisited cell, 1 after a negative one, ``m_mu`` in a visited
        cell.
    """
    if unvisited:
        return max(1, int(m_sigma)) if detection else 1
    return max(1, int(m_mu))


_PROBABILITY: dict[float, float] = {}
"""``env.belief``'s probability of each log-odds value seen so far (it is elementwise, a
function of the cell's log-odds), shared by the planners of a process."""
_PROBABILITY_SIZE = 1 << 16


class _CellProbabilities:
    """``env.belief(agent)[cell]`` for single cells without converting the whole map: the
    cell's log-odds (``env.logodds``, a copy) looked up in :data:`_PROBABILITY`, which learns
    the values of a new map from ``env.belief`` itself (so the probabilities are the env's)."""

    def __init__(self, env: Any, agent: str) -> None:
        self._env, self._agent = env, agent
        self._logodds = env.logodds(agent)

    def __getitem__(self, cell: Cell) -> float:
        value = float(self._logodds[cell])
        prob = _PROBABILITY.get(value)
        if prob is None:
            if len(_PROBABILITY) > _PROBABILITY_SIZE:
                _PROBABILITY.clear()
            belief = self._env.belief(self._agent)
            pairs = zip(self._logodds.ravel().tolist(), belief.ravel().tolist(), strict=True)
            _PROBABILITY.update(pairs)
            prob = _PROBABILITY[value]
        return prob


class _PlannerPolicy(SearchPolicy):
    """Policies that plan TSP/MTSP paths (:mod:`baselines.planning`)."""

    def __init__(
        self,
        solver: str = "builtin",
        metric: str = "euclidean",
        time_limit: float = 1.0,
        reference: bool = False,
    ) -> None:
        super().__init__()
        self.solver: str | None = check_choice("solver", solver, SOLVERS)
        self.metric = check_choice("metric", metric, METRICS)
        self.time_limit = check_float("time_limit", time_limit, 0.0, low_open=True)
        # The plain numpy TSP/MTSP solver without its memo (baselines.planning): same plans.
        self.reference = check_bool("reference", reference)

    def _reset(self) -> None:
        gs = getattr(self._env, "ground_station", None)
        if gs is None:
            raise ValueError(f"{self.name} needs a ground station, but the env has none")
        self._gs: Cell = (int(gs[0]), int(gs[1]))
        self._theta_plus = float(self._config.theta_plus)
        self._followers = [WaypointFollower(paths=self._paths) for _ in self._agents]
        # The cells to plan for: enterable, reachable from the ground station (and within
        # a full battery's round trip); every cell without the missions' features.
        self._region = self._mission_cells(self._gs)
        self._plan()

    def _plan(self) -> None:
        """Initial plan (called at the end of ``_reset``)."""

    def _solver_kwargs(self) -> dict[str, Any]:
        # Around blocked cells the cost is the walking distance (BFS), whatever ``metric``.
        metric = self.metric if self._paths.obstacle_free else self._paths.matrix
        return {
            "solver": self.solver,
            "metric": metric,
            "time_limit": self.time_limit,
            "reference": self.reference,
        }

    def _tsp(self, cells: Sequence[Cell], start: Cell, end: Cell | None) -> list[Cell]:
        if len(cells) <= 1:
            return list(cells)
        return solve_tsp(cells, start=start, end=end, **self._solver_kwargs())

    def _mtsp(
        self, cells: Sequence[Cell], return_to_depot: bool, n_vehicles: int | None = None
    ) -> list[list[Cell]]:
        routes = solve_mtsp(
            cells,
            len(self._agents) if n_vehicles is None else n_vehicles,
            depot=self._gs,
            return_to_depot=return_to_depot,
            **self._solver_kwargs(),
        )
        return [list(route) for route in routes]

    def _on_guard(self, agent: str) -> None:
        self._followers[self._index[agent]].resume()


@register_policy("CCT")
class CCTPolicy(_PlannerPolicy):
    """CCT, centralized decision making and information merging with team plans (Alg. 1, 2).

    Runs on the ground station: its map and its negative-observation counts decide the candidate
    cells; every iteration all UAVs fly MTSP routes from and back to the ground station and wait
    there for the slowest. See the module docstring for the exact procedure.

    Args:
        M: number of negative observations that removes a cell from ``S`` and number of times
            the first paths are traversed (Alg. 1 line 5, Alg. 2; the thesis uses 1, 2, 3).
        solver: ``"builtin"`` or ``"ortools"`` (:mod:`baselines.planning`).
        metric: TSP/MTSP edge cost, ``"euclidean"`` (section 5.2.1) or ``"manhattan"``.
        time_limit: OR-Tools search time per solve, seconds.
        reference: plan with the plain numpy solver of :mod:`baselines.planning` (no memo, no
            compiled loops); the plans, hence the decisions, are the same.
    """

    name = "CCT"
    centralized = True
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {
        "start": "ground_station",
        "comm_topology": "ground_station",
        "merge": "bu",
    }

    def __init__(
        self,
        M: int = 1,
        solver: str = "builtin",
        metric: str = "euclidean",
        time_limit: float = 1.0,
        reference: bool = False,
    ) -> None:
        super().__init__(solver, metric, time_limit, reference)
        self.M = check_int("M", M, 1)

    def _plan(self) -> None:
        self._candidates = self._region.copy()  # S = C (Alg. 1 line 3)
        self._negatives_base = np.zeros(self._shape, dtype=np.int64)  # line 4
        self.iterations = 0
        self.reinitialisations = 0
        self._plan_iteration(self.M)  # line 5

    def _plan_iteration(self, loops: int) -> None:
        """Routes over the candidate set for every live UAV, each to be flown ``loops``
        times (lost UAVs get none: the team's MTSP is over the UAVs left)."""
        live = [i for i, agent in enumerate(self._agents) if agent in self._alive]
        n = len(live)
        cells = [c for c in cells_of(self._candidates) if c != self._gs]
        if not cells:
            routes: list[list[Cell]] = [[] for _ in range(n)]
            if self._candidates[self._gs] and n:
                routes[0] = [self._gs]
        elif len(cells) < n:  # lines 9-10: one UAV, the others stay at the ground station
            routes = [self._tsp(cells, self._gs, self._gs)] + [[] for _ in range(n - 1)]
        elif n:  # line 12
            routes = self._mtsp(cells, return_to_depot=True, n_vehicles=n)
        else:
            routes = []
        self._routes = [[] for _ in self._agents]
        for i, route in zip(live, routes, strict=True):
            self._routes[i] = route
        routes = self._routes
        self._loops_left = [loops if route else 0 for route in routes]
        self.iterations += 1

    @property
    def routes(self) -> list[list[Cell]]:
        """The current iteration's route of every UAV (ground-station legs not included)."""
        return [list(route) for route in self._routes]

    @property
    def candidates(self) -> np.ndarray:
        """(L, W) bool, the candidate set ``S`` of the current iteration."""
        return self._candidates.copy()

    def _next_iteration(self) -> None:
        """Alg. 1 lines 7-16, with the ground station's information only."""
        negatives = self._env.observation_counts(GROUND_STATION, kind="negative")
        belief = self._env.belief(GROUND_STATION)
        declared = belief >= self._theta_plus
        self._candidates &= (negatives - self._negatives_base) < self.M  # Alg. 2
        self._candidates &= ~declared
        if self._candidates.any():
            self._plan_iteration(1)
        else:  # line 15: initialise the search again (lines 2-5)
            self._candidates = ~declared & self._region
            self._negatives_base = negatives
            self.reinitialisations += 1
            self._plan_iteration(self.M)

    def _advance(self, i: int, cell: Cell) -> bool:
        """Give UAV ``i`` its next leg if its current one is done; True if it waits at the GS."""
        follower = self._followers[i]
        if not follower.done:
            return False
        if cell != self._gs:
            follower.set_path([self._gs])  # return leg to the ground station
            return False
        if self._loops_left[i] > 0:
            self._loops_left[i] -= 1
            follower.set_path(self._routes[i])
            return False
        return True

    def _on_lost(
        self, lost: list[str], live: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        """The ground station drops a lost UAV's route: its unvisited cells keep fewer than
        ``M`` negative observations and so stay candidates of the next iteration, which the
        remaining UAVs share (next planning point)."""
        for agent in lost:
            i = self._index[agent]
            self._loops_left[i] = 0
            self._followers[i].clear()

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """Next move of every UAV along the ground station's team plan."""
        cells = {agent: self._cell(infos, agent) for agent in agents}
        waiting = [self._advance(self._index[a], cells[a]) for a in agents]
        if all(waiting) and not self._guard.busy:  # a UAV recharging is not back yet
            self._next_iteration()
            for agent in agents:
                self._advance(self._index[agent], cells[agent])
        return {a: self._followers[self._index[a]].step(cells[a])[0] for a in agents}


class _IndividualPlanPolicy(_PlannerPolicy):
    """CDI, DDI and DCI: an initial MTSP split by the ground station, then per-UAV TSPs."""

    scope: ClassVar[str] = "cluster"  # "cluster" (Alg. 4) or "grid" (Alg. 5)
    centralized_recovery: ClassVar[bool] = True  # a lost UAV's cluster: GS (True) or each UAV

    def __init__(
        self,
        theta_minus: float = 0.5,
        count_prior: str = "initial",
        skip_resolved: bool = True,
        solver: str = "builtin",
        metric: str = "euclidean",
        time_limit: float = 1.0,
        reference: bool = False,
    ) -> None:
        super().__init__(solver, metric, time_limit, reference)
        self.theta_minus = check_float("theta_minus", theta_minus, 0.0, 1.0, low_open=True)
        self.count_prior = check_choice("count_prior", count_prior, COUNT_PRIORS)
        self.skip_resolved = check_bool("skip_resolved", skip_resolved)

    def _plan(self) -> None:
        if not self.theta_minus < self._theta_plus:
            raise ValueError(
                f"{self.name}: theta_minus must be < the env's theta_plus={self._theta_plus}, "
                f"got theta_minus={self.theta_minus}"
            )
        self._m_sigma = [
            int(min_observations_target(p, q, self._theta_plus)) for p, q in self._sensors
        ]
        self._m_mu = [
            int(mean_observations_target(p, q, self._theta_plus)) for p, q in self._sensors
        ]
        # Occluded cells: the counts of the cell's sensor (occluded_p, occluded_q).
        self._occluded: np.ndarray | None = None
        if getattr(self._config, "occluded_cells", ()):
            self._occluded = np.asarray(self._config.occluded_mask, bool).reshape(self._shape)
            occ_p, occ_q = float(self._config.occluded_p), float(self._config.occluded_q)
            self._occ_sensor = (occ_p, occ_q)
            self._occ_counts = (
                int(min_observations_target(occ_p, occ_q, self._theta_plus)),
                int(mean_observations_target(occ_p, occ_q, self._theta_plus)),
            )
        # Alg. 3 line 3: the ground station's MTSP over all cells (the enterable cells it can
        # reach); the GS cell opens route 0.
        self._initial_routes = self._mtsp(cells_of(self._region), return_to_depot=False)
        self._clusters = []
        for i, route in enumerate(self._initial_routes):
            mask = np.zeros(self._shape, dtype=bool)
            if route:
                mask[tuple(np.array(route).T)] = True
            self._clusters.append(mask)
            self._followers[i].set_path(route)
        self._candidates = [mask.copy() for mask in self._clusters]  # line 4
        self._pending: list[tuple[bool, int, int] | None] = [None] * len(self._agents)
        self._reinitialised = [False] * len(self._agents)
        self.reinitialisations = [0] * len(self._agents)
        self.replans = [0] * len(self._agents)

    @property
    def initial_routes(self) -> list[list[Cell]]:
        """The ground station's initial MTSP routes ``R^0`` (Alg. 3 line 3), one per UAV."""
        return [list(route) for route in self._initial_routes]

    @property
    def candidates(self) -> list[np.ndarray]:
        """Every UAV's current candidate set ``S_i`` as an (L, W) bool mask."""
        return [mask.copy() for mask in self._candidates]

    @property
    def clusters(self) -> list[np.ndarray]:
        """Every UAV's cluster (its initial route's cells, plus the cells of lost teammates'
        clusters it received) as an (L, W) bool mask: its re-initialisation set."""
        return [mask.copy() for mask in self._clusters]

    @property
    def required_observations(self) -> list[tuple[int, int]]:
        """``(m_sigma, m_mu)`` of every UAV with ``P_c^0 = 0.5`` (Eq. 5.4, Eq. 5.8)."""
        return list(zip(self._m_sigma, self._m_mu, strict=True))

    def _counts_for(self, i: int, cell: Cell, prob: float) -> tuple[int, int]:
        """``(m_sigma, m_mu)`` of UAV ``i`` for a visit of ``cell`` whose probability is
        ``prob``: its own sensor's, or in an occluded cell the occluded sensor's."""
        occluded = self._occluded is not None and bool(self._occluded[cell])
        m_sigma = self._occ_counts[0] if occluded else self._m_sigma[i]
        if self.count_prior == "initial":
            return m_sigma, self._occ_counts[1] if occluded else self._m_mu[i]
        if prob >= self._theta_plus:
            return m_sigma, 1
        p, q = self._occ_sensor if occluded else self._sensors[i]
        prior = min(max(prob, 1e-300), 1.0 - 1e-16)
        return m_sigma, int(mean_observations_target(p, q, self._theta_plus, prior=prior))

    def _select_candidates(self, i: int, belief: np.ndarray) -> np.ndarray:
        """Alg. 4 (CDI) or Alg. 5 (DDI, DCI): the new ``S_i`` from the UAV's own map."""
        open_cells = (
            (belief >= self.theta_minus - CANDIDATE_TOL)
            & (belief < self._theta_plus)
            & self._region
        )
        if self.scope == "cluster":
            candidates = self._candidates[i] & open_cells
        else:
            candidates = open_cells
        self._reinitialised[i] = not candidates.any()
        if self._reinitialised[i]:  # Alg. 3 lines 16-18
            self.reinitialisations[i] += 1
            candidates = self._clusters[i] & (belief < self._theta_plus)
        return candidates

    def _replan(self, i: int, agent: str, cell: Cell) -> None:
        """Alg. 3 lines 14-20: new candidates and a TSP path from the current cell."""
        belief = self._env.belief(agent)
        self._candidates[i] = self._select_candidates(i, belief)
        cells = cells_of(self._candidates[i])
        self._followers[i].set_path(self._tsp(cells, cell, None))
        self.replans[i] += 1

    def _on_guard(self, agent: str) -> None:
        super()._on_guard(agent)
        self._pending[self._index[agent]] = None  # the visit ends: the UAV flies home

    def _on_lost(
        self, lost: list[str], live: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        """A lost UAV's cluster ``r_i^0`` goes to the remaining UAVs (module docstring)."""
        if not live:
            return
        receivers = [self._index[a] for a in live]
        for agent in lost:
            i = self._index[agent]
            self._followers[i].clear()
            self._pending[i] = None
            cluster, candidates = self._clusters[i], self._candidates[i]
            if self.centralized_recovery:
                self._redistribute(cluster, candidates, receivers, infos)
            else:  # DDI: each UAV alone adds the whole cluster to its re-initialisation set
                for j in receivers:
                    self._clusters[j] |= cluster
            self._clusters[i] = np.zeros_like(cluster)
            self._candidates[i] = np.zeros_like(cluster)

    def _redistribute(
        self,
        cluster: np.ndarray,
        candidates: np.ndarray,
        receivers: list[int],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> None:
        """The ground station gives each cell of a lost UAV's cluster to the remaining UAV
        whose cluster (or, if empty, current cell) is nearest to it (BFS; ties: lower index);
        the cell joins that UAV's cluster and, if it was still one of the lost UAV's
        candidates, its candidate set, used from its next planning point on."""
        anchors = []
        for j in receivers:
            anchor = self._clusters[j].copy()
            if not anchor.any():
                anchor[self._cell(infos, self._agents[j])] = True
            anchors.append(anchor)
        for cell in cells_of(cluster):
            dist = self._paths.distances_from(cell)
            best = min(range(len(receivers)), key=lambda k: (dist[anchors[k]].min(), k))
            j = receivers[best]
            self._clusters[j][cell] = True
            if candidates[cell]:
                self._candidates[j][cell] = True

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """Next move of every UAV from its own path, map and last observation."""
        actions = {}
        for agent in agents:
            i = self._index[agent]
            cell = self._cell(infos, agent)
            follower = self._followers[i]
            belief: Any = None
            if self._pending[i] is not None:
                unvisited, m_sigma, m_mu = self._pending[i]
                detection = infos[agent].get("detection")
                total = observations_on_visit(unvisited, detection, m_sigma, m_mu)
                follower.dwell = total - 1
                self._pending[i] = None
            if follower.dwell > 0:
                belief = self._cell_probabilities(agent)
                if belief[cell] >= self._theta_plus:
                    follower.dwell = 0  # declared: the visit is over
            skip = self.skip_resolved and not self._reinitialised[i]
            if skip and follower.dwell == 0 and follower.at_leg_start:  # else prune drops none
                if belief is None:
                    belief = self._cell_probabilities(agent)
                follower.prune(lambda c, b=belief: not self._is_candidate(b[c]))
            if follower.done:
                self._replan(i, agent, cell)
                skip = self.skip_resolved and not self._reinitialised[i]
            action, visit = follower.step(cell)
            if visit is not None:
                if belief is None:
                    belief = self._cell_probabilities(agent)
                prob = float(belief[visit])
                if skip and not self._is_candidate(prob):
                    continue_visit = None  # resolved meanwhile: the entering observation only
                else:
                    unvisited = abs(prob - 0.5) <= _UNVISITED_TOL
                    continue_visit = (unvisited, *self._counts_for(i, visit, prob))
                self._pending[i] = continue_visit
            actions[agent] = action
        return actions

    def _cell_probabilities(self, agent: str) -> Any:
        """The UAV's map for single-cell reads: ``env.belief`` itself with ``reference``, else
        :class:`_CellProbabilities` (the same values)."""
        if self.reference or not hasattr(self._env, "logodds"):
            return self._env.belief(agent)
        return _CellProbabilities(self._env, agent)

    def _is_candidate(self, prob: float) -> bool:
        return self.theta_minus - CANDIDATE_TOL <= prob < self._theta_plus


@register_policy("CDI")
class CDIPolicy(_IndividualPlanPolicy):
    """CDI, centralized decision making, distributed merging, individual plans (Alg. 3, 4).

    The ground station's initial MTSP assigns each UAV a cluster ``r_i^0``; afterwards the UAV
    plans TSP paths over the candidates of its own cluster only, from its own map.

    Args:
        theta_minus: a cell with ``P < theta_minus`` is considered empty (thesis: 0.5, 0.1111).
        count_prior: ``"initial"`` (m_mu of Eq. 5.8 with ``P_c^0 = 0.5``) or ``"cell"`` (with
            the cell's current probability); see the module docstring.
        skip_resolved: drop waypoints that stopped being candidates on the way (default) or
            follow Alg. 3 literally; see the module docstring.
        solver: ``"builtin"`` or ``"ortools"`` (:mod:`baselines.planning`).
        metric: TSP/MTSP edge cost, ``"euclidean"`` (section 5.2.1) or ``"manhattan"``.
        time_limit: OR-Tools search time per solve, seconds.
        reference: as CCT's (the plain numpy solver; the same decisions).
    """

    name = "CDI"
    scope = "cluster"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {
        "start": "ground_station",
        "comm_topology": "uav",
        "merge": "bu",
    }


@register_policy("DDI")
class DDIPolicy(_IndividualPlanPolicy):
    """DDI, distributed decision making and information merging (Alg. 3 with Alg. 5).

    As CDI, but after the initial paths each UAV selects its candidates from the whole grid
    (section 5.3.3). Arguments as :class:`CDIPolicy`.
    """

    name = "DDI"
    scope = "grid"
    centralized_recovery = False
    required_env_kwargs = CDIPolicy.required_env_kwargs  # the same information merging


@register_policy("DCI")
class DCIPolicy(_IndividualPlanPolicy):
    """DCI, distributed decision making, centralized information merging (section 5.3.4).

    Decisions exactly as DDI; the maps are merged only through the ground station
    (``comm_topology="ground_station"``), which holds the global map: with
    ``relay="connected"`` every UAV in the ground station's range shares it within the step
    ("each observation made by the UAV U_i updates Omega_i as well as Omega"), and a UAV out of
    range uses its own map only. With that, DCI and DDI give identical episodes when the range
    is 0 or covers the grid, as section 5.4.3 states. Arguments as :class:`CDIPolicy`.
    """

    name = "DCI"
    scope = "grid"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {
        **CDIPolicy.required_env_kwargs,
        "comm_topology": "ground_station",
        "relay": "connected",
    }
