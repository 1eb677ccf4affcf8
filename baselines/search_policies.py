"""Scripted search baselines for ``uavsurv/search-v0``: the thesis's chapter-5 algorithms.

Every policy follows :class:`baselines.base.Policy`: ``make_policy(name, **kwargs)``, then
``reset(env, seed)`` after ``env.reset`` and ``act(observations, infos)`` every step. All
randomness comes from the policy's own generator made in ``reset``; given the seed (and the
env's seed) an episode is reproducible (``solver="ortools"`` stops on wall-clock time and may
not be). Policies read only infos and the env's documented accessors (``env.belief``,
``env.observation_counts``, ``env.config``, ``env.ground_station``, ``env.grid_shape``,
``env.possible_agents``).

=========  ===========  =======================================  ==================================
name       decisions    keyword arguments (defaults)             required env settings
=========  ===========  =======================================  ==================================
random     distributed  ``allow_stay=True`` (baselines.random_policy) none
sweep      distributed  --                                       none (any merge; chapter 4)
US         distributed  --                                       ``merge="none"``
CS         distributed  --                                       ``merge="bu"``,
                                                                 ``comm_topology="uav"``
CCT        centralized  ``M=1``, planner args                    ``start="ground_station"``,
                                                                 ``comm_topology="ground_station"``,
                                                                 ``merge="bu"``
CDI        distributed  ``theta_minus=0.5``,                     ``start="ground_station"``,
                        ``count_prior="initial"``,               ``comm_topology="uav"``,
                        ``skip_resolved=True``, planner args     ``merge="bu"``
DDI        distributed  as CDI                                   as CDI
DCI        distributed  as CDI                                   ``start="ground_station"``,
                                                                 ``comm_topology="ground_station"``,
                                                                 ``relay="connected"``,
                                                                 ``merge="bu"``
DCS        distributed  ``horizon=3``, ``discount=0.9``          ``merge="bu"``,
                                                                 ``comm_topology="uav"``
=========  ===========  =======================================  ==================================

Planner args (CCT, CDI, DDI, DCI): ``solver="builtin"|"ortools"``, ``metric="euclidean"``
(thesis section 5.2.1) ``|"manhattan"``, ``time_limit=1.0`` (seconds, OR-Tools only); see
:mod:`baselines.planning`. Every policy accepts ``solver`` and exposes it as ``policy.solver``
(None for the policies that do not plan), so that results can state it.

Why these settings. US and CS are the thesis's uncoordinated and coordinated (belief update)
sweeps (section 5.4.1); ``sweep`` is the same mobility with whatever merge the caller sets, for
the merging comparison of chapter 4. CCT keeps a single map at the ground station (section
5.3.1): the UAVs talk to the ground station only. CDI and DDI merge maps among UAVs (distributed
information merging, sections 5.3.2-5.3.3). DCI merges only through the ground station (section
5.3.4), whose global map the UAVs in its range share within the step (``relay="connected"``;
with one hop per step a UAV would see a teammate's observation one step late, and DCI would not
equal DDI at unlimited range, as section 5.4.3 says it does). All four planners start from the
ground station (section 5.4.1: "The start location of all UAVs and the ground station are set
to cell c = (1, 1)") because their first plan is an MTSP with the ground station as depot.
``start`` is left free for US, CS and DCS (chapter 4 starts sweeps at random cells); set
``start="ground_station"`` to reproduce Fig. 5.6.

Shared mechanics
    Paths are executed by :class:`baselines.follower.WaypointFollower`: one move per step along
    the shortest 4-neighbour route, column first then row; every cell entered is observed once
    (by the env); a waypoint entered in transit counts as visited then. TSP/MTSP are solved only
    when a path has been completed, not every step.

Observation counts (CDI, DDI, DCI; Alg. 3 lines 6-12, Eq. 5.4, Eq. 5.8)
    Applied at every *waypoint* visit (not at cells merely passed between waypoints). Let ``P`` be
    the UAV's own occupancy probability of the cell just before the visit, i.e. before the
    observation taken on entering it:

    * ``P == 0.5`` (no prior visit, Alg. 3 line 6): the entering observation is the first; if it
      is positive (line 7) the UAV stays until it has taken ``m_sigma`` observations *in total*
      on this visit (``m_sigma - 1`` stays), if negative it moves on. ``m_sigma`` (Eq. 5.4 with
      ``P_c^0 = 0.5``) is the number of observations that reach ``theta_plus`` from the unvisited
      state if all are positive, so the entering observation is one of them; counting it as an
      extra would be one observation more than the fastest possible declaration.
    * otherwise (line 11): ``m_mu`` observations in total on this visit (Eq. 5.8). With
      ``count_prior="initial"`` (default, the thesis's set-up: every cell's initial probability
      is ``P_c^0 = 0.5``, section 5.4.1) ``m_mu`` is a constant of the sensor and ``theta_plus``;
      with ``count_prior="cell"`` it is recomputed with the cell's current ``P`` as ``P_c^0``.
    * A visit ends early once the UAV's own map declares the cell (``P >= theta_plus``): further
      observations of a declared cell can only undo the declaration (matters for B > 1).
    * ``skip_resolved=True`` (default): the candidate test (``theta_minus <= P < theta_plus``)
      is applied on the way as well. When the UAV sets off for its next waypoint it drops the
      waypoints that its map no longer counts as candidates (typically resolved by a teammate's
      merged observations), and a waypoint that stopped being a candidate while the UAV was on
      its way gets only the entering observation. Section 5.3: "For further observations, the
      search actions of the UAVs are updated to focus only on the candidate cells". Paths after
      a re-initialisation (Alg. 3 line 17, which revisits non-candidates on purpose) are flown
      without skipping. ``skip_resolved=False`` is the literal Alg. 3: every waypoint of ``r_i``
      is visited with the count above, even a cell already known to be empty.

    ``P == 0.5`` is tested exactly (to ``1e-12``): with Bayes updates it holds only for cells
    never updated in the UAV's map (own observation or merged information). Counts are per UAV
    from its own sensor (``env.config.sensors``). With p = 0.9, q = 0.2, theta_plus = 0.99:
    ``m_sigma = 4``, ``m_mu = 5``.

Candidate sets (``S``, section 5.3)
    * CCT (Alg. 1, 2): ``S`` starts as all cells; after every iteration a cell is removed when
      the ground station's count of negative observations of it (since the last initialisation)
      is ``>= M`` (Alg. 2). Cells the ground station has declared (``P >= theta_plus``) are also
      removed, so found targets of a B > 1 search are not revisited. ``S`` never regrows except
      at re-initialisation (line 15), which restarts lines 2-5: ``S`` = all undeclared cells, the
      negative counts restart from zero, and the MTSP paths are traversed ``M`` times.
    * CDI (Alg. 3, 4): ``S_i`` starts as the UAV's initial route ``r_i^0`` and only shrinks:
      at the end of each path, cells with ``P < theta_minus`` (or declared) in the UAV's map are
      removed; if ``S_i`` is empty it is reset to ``r_i^0`` (line 17, minus declared cells).
    * DDI, DCI (Alg. 5): at the end of each path, ``S_i = {c in C : theta_minus <= P_c <
      theta_plus}`` in the UAV's own map (cells may re-enter when merged information raises
      them); if empty, ``S_i = r_i^0`` as in Alg. 3 line 17 (DDI "differs from CDI only in the
      selection of candidate cells").
    * Termination is the env's: the search ends when any holder's map has B cells with
      ``P >= theta_plus`` (Alg. 3 line 13 prints ``Theta^-`` there, read as ``Theta^+`` as in
      Alg. 1 line 18 and Eq. 3.9).

CCT iterations (Alg. 1)
    The ground station solves ``MTSP(S \\ {GS}, A)`` with the ground station as start and end
    depot (``TSP`` for the first UAV only when fewer than A cells remain, lines 9-10), UAV ``k``
    taking route ``k``. Each UAV flies its route (from the ground station, back to it) ``M``
    times in a row in the first iteration and after a re-initialisation, once otherwise. A UAV
    that is back waits at the ground station (hovering, which observes the ground-station cell)
    until every UAV is back; then the next iteration is planned. Only the ground station's map
    and counts are used.

CDI / DDI / DCI initial plan (Alg. 3 line 3)
    The ground station solves ``MTSP(C, A)`` once, from the ground station with open ends
    (the UAVs do not return, Fig. 5.2b/c); the ground-station cell itself opens the first route
    and is observed by hovering in the first step. Afterwards each UAV solves an open TSP over
    ``S_i`` from its current cell whenever it has completed its path (lines 14-20), from its own
    map only.

DCS (refs [132, 92], Polycarpou-/Yang-style receding-horizon cooperative search)
    Every step each UAV enumerates all ``5**horizon`` action sequences of length ``horizon``
    that stay on the grid and scores each by its expected reduction of the Shannon entropy of
    the UAV's own map, given what teammates intend:

    * For a cell with probability ``P`` observed ``k`` times by a sensor ``(p, q)``, the
      expected entropy reduction is ``g_k(P) = H(P) - E[H(P | k observations)]`` (exact, summed
      over the binomial outcomes; the mutual information between the observations and the cell).
    * A cell that the path enters ``n`` times, and that teammates in range intend to visit ``m``
      times, contributes ``g_{n+m}(P) - g_m(P)`` (the information left after the teammates'
      visits), discounted by ``discount**j`` where ``j`` is the step of its first visit on the
      path (0 for the first move).
    * Beyond the horizon, ``discount**horizon * max_c discount**d(end, c) * (g_{1+m_c} - g_{m_c})
      (P_c)`` over the cells ``c`` not on the path, ``d`` the Manhattan distance from the path's
      end: an attraction to the most informative cells out of reach of the look-ahead, so a UAV
      in an explored region heads for unexplored ones.

    The UAV takes the first action of the best sequence (ties uniformly at random) and
    broadcasts the cells of that sequence as its intention. Intentions reach the teammates
    listed in ``infos[agent]["neighbours"]``. Within a step UAVs decide in index order: UAV ``i``
    sees this step's intentions of neighbours ``j < i`` and the previous step's remaining
    intentions of neighbours ``j > i`` (a priority protocol that breaks the symmetry of UAVs
    starting in the same cell).

Random
    :mod:`baselines.random_policy`: uniform over the moves the action mask allows, stay included
    unless ``allow_stay=False``; it serves both environments.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from baselines.base import Policy, register_policy
from baselines.follower import Cell, WaypointFollower, action_towards
from baselines.planning import METRICS, SOLVERS, solve_mtsp, solve_tsp
from baselines.sweep import LawnmowerSweep
from uavsurv_envs.analysis import mean_observations_target, min_observations_target
from uavsurv_envs.search.actions import D_COL, D_ROW
from uavsurv_envs.search.occupancy import bayes_posterior
from uavsurv_envs.validation import check_bool, check_choice, check_float, check_int

__all__ = [
    "CCTPolicy",
    "CDIPolicy",
    "CSPolicy",
    "DCIPolicy",
    "DCSPolicy",
    "DDIPolicy",
    "SweepPolicy",
    "USPolicy",
    "entropy_reduction_table",
    "expected_entropy_reduction",
    "observations_on_visit",
]

GROUND_STATION = "ground_station"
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


def _entropy(prob: np.ndarray) -> np.ndarray:
    """Binary Shannon entropy in nats of probabilities in [0, 1], 0 at 0 and 1."""
    other = 1.0 - prob
    return -(prob * np.log(np.maximum(prob, 1e-300)) + other * np.log(np.maximum(other, 1e-300)))


@functools.lru_cache(maxsize=64)
def _outcome_terms(k_max: int, p: float, q: float) -> tuple[np.ndarray, ...]:
    """Per ``(k, j)`` pair, ``j <= k <= k_max``: binomial coefficient, ``P(seq | target)``,
    ``P(seq | empty)`` of one sequence with ``j`` positives in ``k``, and the pair's ``k``."""
    ks, js = zip(*[(k, j) for k in range(k_max + 1) for j in range(k + 1)], strict=True)
    k_arr, j_arr = np.array(ks), np.array(js)
    comb = np.array([math.comb(k, j) for k, j in zip(ks, js, strict=True)], dtype=np.float64)
    like_t = np.power(p, j_arr) * np.power(1.0 - p, k_arr - j_arr)
    like_e = np.power(q, j_arr) * np.power(1.0 - q, k_arr - j_arr)
    return comb, like_t, like_e, k_arr


def entropy_reduction_table(prob: Any, k_max: int, p: float, q: float) -> np.ndarray:
    """Expected entropy reduction ``g_k(P)`` for ``k = 0 .. k_max`` observations (DCS).

    ``g_k(P) = H(P) - sum_j P(j positives in k) H(P | j positives in k)``, Bayes' rule (Eq. 4.1)
    applied ``k`` times: the mutual information between ``k`` observations of a cell by a sensor
    ``(p, q)`` and its occupancy, in nats.

    Args:
        prob: occupancy probabilities, shape ``(n,)`` (or any shape, flattened).
        k_max: largest number of observations, >= 0.
        p: detection probability.
        q: false-alarm probability.

    Returns:
        ``(k_max + 1, n)`` float64 array, row ``k`` is ``g_k``; row 0 is 0.
    """
    prob = np.asarray(prob, dtype=np.float64).ravel()
    comb, like_t, like_e, k_arr = _outcome_terms(int(k_max), p, q)
    post, evidence = bayes_posterior(prob[None, :], like_t[:, None], like_e[:, None])  # (pairs, n)
    terms = comb[:, None] * evidence * _entropy(post)
    starts = np.searchsorted(k_arr, np.arange(int(k_max) + 1))
    expected = np.add.reduceat(terms, starts, axis=0)  # (k_max + 1, n)
    return np.maximum(_entropy(prob)[None, :] - expected, 0.0)


def expected_entropy_reduction(prob: Any, k: Any, p: float, q: float) -> np.ndarray:
    """``g_k(P)`` elementwise for arrays ``prob`` and ``k`` (see :func:`entropy_reduction_table`).

    Returns:
        float64 array of the broadcast shape of ``prob`` and ``k``, >= 0.
    """
    prob, k = np.broadcast_arrays(np.asarray(prob, dtype=np.float64), np.asarray(k, dtype=int))
    table = entropy_reduction_table(prob.ravel(), int(k.max(initial=0)), p, q)
    return table[k.ravel(), np.arange(prob.size)].reshape(prob.shape)


def _all_cells(shape: tuple[int, int]) -> list[Cell]:
    return [(r, c) for r in range(shape[0]) for c in range(shape[1])]


def _cells_of(mask: np.ndarray) -> list[Cell]:
    rows, cols = np.nonzero(mask)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


class _SearchPolicy(Policy):
    """Common state of the search baselines: env, agents, generator, sensors."""

    uses_planner: ClassVar[bool] = False

    def __init__(self, solver: str = "builtin") -> None:
        check_choice("solver", solver, SOLVERS)
        self.solver: str | None = solver if self.uses_planner else None
        self._env: Any = None
        self._rng: np.random.Generator | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode on ``env`` (already reset); ``seed`` seeds the policy's generator.

        Raises:
            ValueError: if the env lacks a setting the algorithm needs (``required_env_kwargs``)
                or a parameter does not fit the env (e.g. ``theta_minus >= theta_plus``).
        """
        self.check_env(env)
        self._env = env
        self._rng = self.make_rng(seed)
        self._config = env.config
        self._agents: list[str] = list(env.possible_agents)
        self._index = {agent: i for i, agent in enumerate(self._agents)}
        self._shape: tuple[int, int] = (int(env.grid_shape[0]), int(env.grid_shape[1]))
        sensors = getattr(self._config, "sensors", None)
        if sensors is None:
            sensors = [(self._config.p, self._config.q)] * len(self._agents)
        self._sensors = [(float(p), float(q)) for p, q in sensors]
        self._reset()

    def _reset(self) -> None:
        """Per-algorithm initialisation (env, rng and agents are set)."""

    def _live(self, observations: Mapping[str, Any]) -> list[str]:
        if self._env is None:
            raise RuntimeError(f"{self.name}: call reset(env, seed) before act()")
        return [agent for agent in self._agents if agent in observations]

    @staticmethod
    def _cell(infos: Mapping[str, Mapping[str, Any]], agent: str) -> Cell:
        row, col = infos[agent]["cell"]
        return (int(row), int(col))


@register_policy("sweep")
class SweepPolicy(_SearchPolicy):
    """Lawnmower sweep with the thesis's initial randomness (sections 3.2.5 and 5.4.1).

    Each UAV runs its own :class:`baselines.sweep.LawnmowerSweep` from the cell it is in at the
    first step; the sweep is repeated back and forth until the episode ends. ``sweep`` works with
    any merge strategy (chapter 4); ``US`` and ``CS`` fix it.

    Args:
        solver: accepted for a uniform interface; the sweep does not plan (``solver`` is None).
    """

    name = "sweep"

    def _reset(self) -> None:
        self._sweeps: dict[str, LawnmowerSweep] = {}

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """The next sweep move of every live UAV."""
        actions = {}
        for agent in self._live(observations):
            cell = self._cell(infos, agent)
            if agent not in self._sweeps:
                self._sweeps[agent] = LawnmowerSweep(self._shape, cell, self._rng)
            actions[agent] = action_towards(cell, self._sweeps[agent].next_cell())
        return actions


@register_policy("US")
class USPolicy(SweepPolicy):
    """Uncoordinated sweep search (section 5.4.1): the sweep without information sharing."""

    name = "US"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "none"}


@register_policy("CS")
class CSPolicy(SweepPolicy):
    """Coordinated sweep search (section 5.4.1): the sweep with belief-update merging."""

    name = "CS"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "bu", "comm_topology": "uav"}


class _PlannerPolicy(_SearchPolicy):
    """Policies that plan TSP/MTSP paths (:mod:`baselines.planning`)."""

    uses_planner = True

    def __init__(
        self, solver: str = "builtin", metric: str = "euclidean", time_limit: float = 1.0
    ) -> None:
        super().__init__(solver)
        self.metric = check_choice("metric", metric, METRICS)
        self.time_limit = check_float("time_limit", time_limit, 0.0, low_open=True)

    def _reset(self) -> None:
        gs = getattr(self._env, "ground_station", None)
        if gs is None:
            raise ValueError(f"{self.name} needs a ground station, but the env has none")
        self._gs: Cell = (int(gs[0]), int(gs[1]))
        self._theta_plus = float(self._config.theta_plus)
        self._followers = [WaypointFollower() for _ in self._agents]
        self._plan()

    def _plan(self) -> None:
        """Initial plan (called at the end of ``_reset``)."""

    def _solver_kwargs(self) -> dict[str, Any]:
        return {
            "solver": self.solver,
            "metric": self.metric,
            "time_limit": self.time_limit,
            "seed": int(self._rng.integers(2**31)),
        }

    def _tsp(self, cells: Sequence[Cell], start: Cell, end: Cell | None) -> list[Cell]:
        if len(cells) <= 1:
            return list(cells)
        return solve_tsp(cells, start=start, end=end, **self._solver_kwargs())

    def _mtsp(self, cells: Sequence[Cell], return_to_depot: bool) -> list[list[Cell]]:
        routes = solve_mtsp(
            cells,
            len(self._agents),
            depot=self._gs,
            return_to_depot=return_to_depot,
            **self._solver_kwargs(),
        )
        return [list(route) for route in routes]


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
    ) -> None:
        super().__init__(solver, metric, time_limit)
        self.M = check_int("M", M, 1)

    def _plan(self) -> None:
        self._candidates = np.ones(self._shape, dtype=bool)  # S = C (Alg. 1 line 3)
        self._negatives_base = np.zeros(self._shape, dtype=np.int64)  # line 4
        self.iterations = 0
        self.reinitialisations = 0
        self._plan_iteration(self.M)  # line 5

    def _plan_iteration(self, loops: int) -> None:
        """Routes over the candidate set for every UAV, each to be flown ``loops`` times."""
        n = len(self._agents)
        cells = [c for c in _cells_of(self._candidates) if c != self._gs]
        if not cells:
            routes: list[list[Cell]] = [[] for _ in range(n)]
            if self._candidates[self._gs]:
                routes[0] = [self._gs]
        elif len(cells) < n:  # lines 9-10: one UAV, the others stay at the ground station
            routes = [self._tsp(cells, self._gs, self._gs)] + [[] for _ in range(n - 1)]
        else:  # line 12
            routes = self._mtsp(cells, return_to_depot=True)
        self._routes = routes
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
            self._candidates = ~declared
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

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Next move of every UAV along the ground station's team plan."""
        live = self._live(observations)
        cells = {agent: self._cell(infos, agent) for agent in live}
        waiting = [self._advance(self._index[a], cells[a]) for a in live]
        if all(waiting):
            self._next_iteration()
            for agent in live:
                self._advance(self._index[agent], cells[agent])
        return {a: self._followers[self._index[a]].step(cells[a])[0] for a in live}


class _IndividualPlanPolicy(_PlannerPolicy):
    """CDI, DDI and DCI: an initial MTSP split by the ground station, then per-UAV TSPs."""

    scope: ClassVar[str] = "cluster"  # "cluster" (Alg. 4) or "grid" (Alg. 5)

    def __init__(
        self,
        theta_minus: float = 0.5,
        count_prior: str = "initial",
        skip_resolved: bool = True,
        solver: str = "builtin",
        metric: str = "euclidean",
        time_limit: float = 1.0,
    ) -> None:
        super().__init__(solver, metric, time_limit)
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
        # Alg. 3 line 3: the ground station's MTSP over all cells; the GS cell opens route 0.
        self._initial_routes = self._mtsp(_all_cells(self._shape), return_to_depot=False)
        self._clusters = []
        for i, route in enumerate(self._initial_routes):
            mask = np.zeros(self._shape, dtype=bool)
            if route:
                mask[tuple(np.array(route).T)] = True
            self._clusters.append(mask)
            self._followers[i].set_path(route)
        self._candidates = [mask.copy() for mask in self._clusters]  # line 4
        self._pending: list[tuple[bool, int] | None] = [None] * len(self._agents)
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
    def required_observations(self) -> list[tuple[int, int]]:
        """``(m_sigma, m_mu)`` of every UAV with ``P_c^0 = 0.5`` (Eq. 5.4, Eq. 5.8)."""
        return list(zip(self._m_sigma, self._m_mu, strict=True))

    def _m_mu_for(self, i: int, prob: float) -> int:
        if self.count_prior == "initial":
            return self._m_mu[i]
        if prob >= self._theta_plus:
            return 1
        p, q = self._sensors[i]
        prior = min(max(prob, 1e-300), 1.0 - 1e-16)
        return int(mean_observations_target(p, q, self._theta_plus, prior=prior))

    def _select_candidates(self, i: int, belief: np.ndarray) -> np.ndarray:
        """Alg. 4 (CDI) or Alg. 5 (DDI, DCI): the new ``S_i`` from the UAV's own map."""
        open_cells = (belief >= self.theta_minus) & (belief < self._theta_plus)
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
        cells = _cells_of(self._candidates[i])
        self._followers[i].set_path(self._tsp(cells, cell, None))
        self.replans[i] += 1

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Next move of every UAV from its own path, map and last observation."""
        actions = {}
        for agent in self._live(observations):
            i = self._index[agent]
            cell = self._cell(infos, agent)
            follower = self._followers[i]
            belief: np.ndarray | None = None
            if self._pending[i] is not None:
                unvisited, m_mu = self._pending[i]
                detection = infos[agent].get("detection")
                total = observations_on_visit(unvisited, detection, self._m_sigma[i], m_mu)
                follower.dwell = total - 1
                self._pending[i] = None
            if follower.dwell > 0:
                belief = self._env.belief(agent)
                if belief[cell] >= self._theta_plus:
                    follower.dwell = 0  # declared: the visit is over
            skip = self.skip_resolved and not self._reinitialised[i]
            if skip and follower.dwell == 0:
                if belief is None:
                    belief = self._env.belief(agent)
                follower.prune(lambda c, b=belief: not self._is_candidate(b[c]))
            if follower.done:
                self._replan(i, agent, cell)
                skip = self.skip_resolved and not self._reinitialised[i]
            action, visit = follower.step(cell)
            if visit is not None:
                if belief is None:
                    belief = self._env.belief(agent)
                prob = float(belief[visit])
                if skip and not self._is_candidate(prob):
                    continue_visit = None  # resolved meanwhile: the entering observation only
                else:
                    unvisited = abs(prob - 0.5) <= _UNVISITED_TOL
                    continue_visit = (unvisited, self._m_mu_for(i, prob))
                self._pending[i] = continue_visit
            actions[agent] = action
        return actions

    def _is_candidate(self, prob: float) -> bool:
        return self.theta_minus <= prob < self._theta_plus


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
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {
        "start": "ground_station",
        "comm_topology": "uav",
        "merge": "bu",
    }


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
        "start": "ground_station",
        "comm_topology": "ground_station",
        "relay": "connected",
        "merge": "bu",
    }


@register_policy("DCS")
class DCSPolicy(_SearchPolicy):
    """Distributed cooperative search, receding-horizon entropy reduction (refs [132, 92]).

    See the module docstring for the exact scoring.

    Args:
        horizon: look-ahead in steps, 1 to 5 (``5**horizon`` sequences per UAV and step).
        discount: per-step discount of the expected information, in (0, 1].
        solver: accepted for a uniform interface; DCS does not plan tours (``solver`` is None).
    """

    name = "DCS"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "bu", "comm_topology": "uav"}

    def __init__(self, horizon: int = 3, discount: float = 0.9, solver: str = "builtin") -> None:
        super().__init__(solver)
        self.horizon = check_int("horizon", horizon, 1, 5)
        self.discount = check_float("discount", discount, 0.0, 1.0, low_open=True)

    def _reset(self) -> None:
        h = self.horizon
        sequences = np.array(list(itertools.product(range(5), repeat=h)), dtype=np.int64)
        deltas = np.stack([D_ROW, D_COL], axis=1)  # (5, 2)
        self._first_action = sequences[:, 0]  # (N,)
        self._offsets = np.cumsum(deltas[sequences], axis=1)  # (N, h, 2)
        same = np.all(self._offsets[:, :, None, :] == self._offsets[:, None, :, :], axis=-1)
        self._visits = same.sum(axis=2)  # (N, h) times the path is in its step-j cell
        first = ~np.any(np.tril(same, k=-1), axis=2)  # (N, h) step j is a first visit
        self._first_weights = first * self.discount ** np.arange(h)  # (N, h)
        n_rows, n_cols = self._shape
        self._all_flat = np.arange(n_rows * n_cols)
        self._rows, self._cols = np.divmod(self._all_flat, n_cols)
        self._tables: dict[tuple[Any, ...], np.ndarray] = {}
        self._paths: dict[Cell, tuple[np.ndarray, ...]] = {}
        self._intentions: dict[str, list[int]] = {agent: [] for agent in self._agents}

    def _paths_from(self, cell: Cell) -> tuple[np.ndarray, ...]:
        """On-grid sequences from ``cell``: flat cells (N', h), visits, weights, first action,
        and the distinct end cells with each path's index into them and their discount rows."""
        if cell not in self._paths:
            pos = self._offsets + np.array(cell)  # (N, h, 2)
            valid = np.all((pos >= 0) & (pos < np.array(self._shape)), axis=(1, 2))
            flat = pos[valid, :, 0] * self._shape[1] + pos[valid, :, 1]  # (N', h)
            ends, end_index = np.unique(flat[:, -1], return_inverse=True)
            dist = np.abs(self._rows[ends, None] - self._rows[None, :]) + np.abs(
                self._cols[ends, None] - self._cols[None, :]
            )
            decay = self.discount ** dist.astype(np.float64)  # (E, L*W)
            self._paths[cell] = (
                flat,
                self._visits[valid],
                self._first_weights[valid],
                self._first_action[valid],
                end_index,
                decay,
            )
        return self._paths[cell]

    def _teammate_visits(
        self, agent: str, neighbours: Sequence[str], fresh: set[str]
    ) -> np.ndarray:
        """(L*W,) number of visits that neighbours intend per cell."""
        counts = np.zeros(self._shape[0] * self._shape[1], dtype=np.int64)
        for other in neighbours:
            if other == agent or other not in self._intentions:
                continue
            cells = self._intentions[other]
            if other not in fresh:
                cells = cells[1:]  # last step's intention; its first cell has been entered
            if cells:
                np.add.at(counts, cells, 1)
        return counts

    def _decide(self, agent: str, cell: Cell, teammates: np.ndarray) -> tuple[int, list[int]]:
        p, q = self._sensors[self._index[agent]]
        flat, visits, weights, first_action, end_index, decay = self._paths_from(cell)
        belief = self._env.belief(agent).ravel()
        k_max = self.horizon + int(teammates.max())
        key = (belief.tobytes(), k_max, p, q)  # teammates with the same map share the table
        table = self._tables.get(key)
        if table is None:
            table = self._tables[key] = entropy_reduction_table(belief, k_max, p, q)
        # Look-ahead: marginal information of each visited cell given the teammates' visits.
        m = teammates[flat]
        gain = table[visits + m, flat] - table[m, flat]  # (N', h)
        score = np.sum(gain * weights, axis=1)  # (N',)
        # Beyond the horizon: the best discounted cell off the path, from the path's end.
        cells = self._all_flat
        value = table[teammates + 1, cells] - table[teammates, cells]  # (L*W,)
        attraction = decay * value[None, :]  # (E, L*W)
        k = min(self.horizon + 1, attraction.shape[1])
        top = np.argpartition(-attraction, k - 1, axis=1)[:, :k]  # (E, k)
        top_values = np.take_along_axis(attraction, top, axis=1)[end_index]  # (N', k)
        on_path = np.any(top[end_index][:, :, None] == flat[:, None, :], axis=2)
        beyond = np.max(np.where(on_path, -np.inf, top_values), axis=1)
        score += self.discount**self.horizon * np.where(np.isfinite(beyond), beyond, 0.0)
        best = np.flatnonzero(score >= score.max() - 1e-12)
        choice = int(best[self._rng.integers(best.size)])
        return int(first_action[choice]), [int(c) for c in flat[choice]]

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Every UAV's first move of its best look-ahead sequence, in index order."""
        actions = {}
        fresh: set[str] = set()
        self._tables.clear()
        for agent in self._live(observations):
            cell = self._cell(infos, agent)
            neighbours = tuple(infos[agent].get("neighbours") or ())
            teammates = self._teammate_visits(agent, neighbours, fresh)
            action, intention = self._decide(agent, cell, teammates)
            self._intentions[agent] = intention
            fresh.add(agent)
            actions[agent] = action
        return actions
