"""The scripted baselines, by family: the thesis's algorithms for both environments.

=====================================  ========================================================
module                                 policies
=====================================  ========================================================
:mod:`~baselines.policies.random_policy`  ``random`` (both envs; alias ``quadtree-random``)
:mod:`~baselines.policies.sweep`       ``sweep``, ``US``, ``CS`` (sections 3.2.5, 5.4.1)
:mod:`~baselines.policies.planners`    ``CCT``, ``CDI``, ``DDI``, ``DCI`` (Alg. 1-5)
:mod:`~baselines.policies.entropy`     ``DCS`` (receding-horizon entropy reduction)
:mod:`~baselines.policies.auction`     ``auction`` (market-based, section 7.2.3; ours)
:mod:`~baselines.policies.quadtree`    ``quadtree-greedy`` (Alg. 6), ``quadtree-greedy-marginal``,
                                       ``static-root`` (observation env)
=====================================  ========================================================

Beside them: :mod:`~baselines.policies.common` (what the search policies share: the base class,
lost UAVs, the battery guard), :mod:`~baselines.policies.entropy_tables`
(DCS's expected entropy reduction and its memo), :mod:`~baselines.policies.dcs_kernels` and
:mod:`~baselines.policies.quadtree_kernels` (the compiled decisions of DCS and Algorithm 6).
The policy interface they implement is :mod:`baselines.interface` (re-exported by
:mod:`baselines.base`, which builds policies by name).

The rest of this page documents the search baselines (``uavsurv/search-v0``, chapter 5).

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
:mod:`baselines.planning`. ``reference=False`` (CCT, CDI, DDI, DCI, DCS): ``True`` decides with
the plain numpy implementation instead of the compiled (numba) and memoised one; the decisions
are the same bit for bit (``tests/baselines/test_fast_planners.py``), only slower. Every
policy exposes ``policy.solver`` (None for the policies that do not plan), so that results can
state it.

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
    :mod:`baselines.policies.random_policy`: uniform over the moves the action mask allows,
    stay included unless ``allow_stay=False``; it serves both environments.

auction (ours; thesis section 7.2.3, "market based strategies (e.g., negotiations and auctions)")
    :class:`~baselines.policies.auction.AuctionPolicy`, distributed, keyword argument
    ``theta_minus=0.5``, required env settings as CDI/DDI (``start="ground_station"``,
    ``comm_topology="uav"``, ``merge="bu"``). Every group of linked UAVs sells cells by a
    sequential single-item auction: a UAV's candidate cells are those of DDI (``theta_minus <=
    P < theta_plus`` in its own map; all undeclared cells when none is left), its bid for a
    cell is ``(1 + d) / P`` (BFS travel steps ``d``, probability ``P`` in its own map: in log
    terms the travel cost minus the value); the lowest bid wins (ties: lower UAV index, then
    lower cell index), every UAV wins at most one cell, its goal, which it flies to. Auctions
    are held whenever a member needs a goal. The exact rules are in the class documentation.

Missions beyond the thesis (env features off by default; with all of them off every policy
moves exactly as documented above)
    * **Blocked cells** (``region_mask``, ``no_fly_cells``): paths are shortest paths on the
      enterable cells (:class:`baselines.grid_paths.GridPaths`, BFS); the planners' TSP/MTSP
      costs become these walking distances (whatever ``metric``: the Euclidean distance would
      cut through blocked cells) and their cells are the enterable ones reachable from the
      ground station. The sweeps visit the sweep's cells in order, skipping those they cannot
      reach; DCS only scores sequences through enterable cells (its first move is one the
      action mask allows) and attracts by walking distance.
    * **Occluded cells**: DCS computes the expected entropy reduction of an occluded cell with
      ``(occluded_p, occluded_q)``; CDI, DDI and DCI take ``m_sigma`` and ``m_mu`` of that
      sensor in occluded cells.
    * **UAV loss**: no policy acts for a UAV that is not in ``env.agents`` (in the step a UAV
      is lost the env still returns its observation). CCT's next iteration is an MTSP over the
      UAVs left (the lost UAV's unvisited cells keep fewer than ``M`` negative observations and
      stay candidates). CDI and DCI: the ground station gives each cell of the lost UAV's
      cluster ``r_i^0`` to the remaining UAV with the nearest cluster (BFS; ties: lower index),
      which adds it to its cluster and, if it was still one of the lost UAV's candidates, to its
      candidate set from its next planning point on. DDI: candidates span the grid already;
      each UAV adds the lost cluster to its re-initialisation set. DCS drops the lost UAV's
      intention; the sweeps each cover the whole grid anyway; auction releases its goal.
    * **Flight time**: the battery guard of :mod:`baselines.policies.common` (margin
      :data:`~baselines.policies.common.BATTERY_MARGIN` = 1 step) flies a UAV home to recharge
      and gives it back when full; planners resume the waypoint they were heading for (CCT
      waits for a recharging UAV before its next iteration), cells that one full battery cannot
      reach and return from are left out of every plan.
    * **Delayed links** (``comm_delay``): nothing changes; the planners never assume that a
      teammate's observations are in their map at once. (DCS's intentions and the auction's
      bids are exchanged over this step's links, as messages of the policy itself.)
"""

from __future__ import annotations

from . import auction, entropy, planners, quadtree, random_policy, sweep
from .auction import AuctionPolicy
from .entropy import DCSPolicy
from .planners import CCTPolicy, CDIPolicy, DCIPolicy, DDIPolicy
from .quadtree import QuadtreeGreedy, QuadtreeGreedyMarginal, StaticRoot
from .random_policy import RandomPolicy
from .sweep import CSPolicy, LawnmowerSweep, SweepPolicy, USPolicy

__all__ = [
    "AuctionPolicy", "CCTPolicy", "CDIPolicy", "CSPolicy", "DCIPolicy", "DCSPolicy", "DDIPolicy",
    "LawnmowerSweep", "QuadtreeGreedy", "QuadtreeGreedyMarginal", "RandomPolicy", "StaticRoot",
    "SweepPolicy", "USPolicy", "auction", "entropy", "planners", "quadtree", "random_policy",
    "sweep",
]  # fmt: skip
