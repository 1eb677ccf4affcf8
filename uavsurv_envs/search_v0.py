"""Cooperative search of stationary targets (``uavsurv/search-v0``).

A team of A UAVs searches a grid of L x W cells for B stationary targets with a noisy binary
sensor (thesis chapters 3 and 4). Every UAV keeps its own Bayesian search map with time stamps,
exchanges it with the teammates in communication range and merges the maps with one of the
thesis's strategies (belief update, average, weighted integration of occupancy grids, sensed
data merging), optionally through a ground station (chapter 5).

=====================  =========================================================
Import                 ``from uavsurv_envs import search_v0``
Registered id          ``pettingzoo.make("parallel", "uavsurv/search-v0")`` (and ``"aec"``)
Actions                ``Discrete(5)``: 0 stay, 1 north (row-1), 2 south, 3 west (col-1), 4 east
Parallel API           yes (AEC derived with ``parallel_to_aec``)
Agents                 ``uav_0 ... uav_{A-1}`` (a lost UAV leaves; see UAV loss)
Observation            ``Box(0, 1, (5 [+3], L, W), float32)`` (extra channels with features)
State                  ``Box(0, 1, (A + 2H + 1 [+A+2], L, W), float32)``
Reward                 shared team reward
=====================  =========================================================

Dynamics (one step, thesis Fig. 4.1)
    Each UAV moves by its action (a move off the grid leaves it in place; ``infos[a]
    ["action_mask"]`` says which moves are available), takes one observation of the cell it is
    in (``P(O=1|target) = p``, ``P(O=1|empty) = q``, Eq. 3.4), updates its map by Bayes' rule
    (Eq. 4.1, kept in log-odds, so the probabilities stay in [0, 1] and never NaN over any number
    of observations) and stamps the cell with the step. Then the maps are exchanged over one
    synchronous hop (everyone merges what its neighbours held before this step's merge) and
    merged. No observation is made at reset.

Ending
    A cell is declared a target cell when ``P >= theta_plus`` (Eq. 3.9). With
    ``termination="any_holder"`` (default, the thesis's Eq. 3.8 "achieved by any of the UAVs or
    the ground station") the search ends, all agents terminated, as soon as one holder's map has
    ``n_targets`` declared cells; with ``termination="team"`` when the cells declared by anyone
    so far number ``n_targets``. ``max_cycles`` truncates. With ``n_targets=0`` episodes only
    truncate (used for the observation statistics of Fig. 5.7).

Arguments (keyword-only; each defined once in :data:`uavsurv_envs.search.config.PARAMS`)
{arguments}

Merging (section 4.3). A holder merges a cell only where some neighbour's time stamp differs
from its own ("map merging is only performed in those cells that have different time stamps"),
so information that is already shared is never fused again; the merged time stamp is the
newest; untouched cells keep their exact value. *Simultaneous observations* (a case the thesis
does not discuss): linked UAVs that observed the same cell in the same step have equal stamps
and each knows only its own observation; their observations are fused by Bayes' rule into one
newest value (the lowest-index observer's value plus the others' log-likelihood ratios, Eq. 4.1
once per observation), which the rules below use as the newest information: no observation is
dropped and none is fused twice. Details and proofs of these properties:
:mod:`uavsurv_envs.search.merging`.

* ``bu``: an outdated holder (older stamp, section 4.3.1) takes the newest value; holders with
  the newest stamp keep theirs. With unlimited range the maps stay identical.
* ``avg``: the mean probability of the *distinct* neighbour values (section 4.3.2 counts "UAVs
  with different values"). ``avg_unvisited="literal"`` (default): exactly Eq. 4.4 as printed (a
  holder whose own P is 0.5 and that sees two distinct values takes the other; otherwise the
  mean of all distinct values, unvisited 0.5 values included); ``"ignore"`` (an option):
  never-updated values (P = 0.5) take no part when an informed value exists, for every holder
  alike.
* ``wiog``: ``w * P_avg + (1 - w) * P_iog`` over the same distinct values (Eq. 4.8); P_avg is
  Eq. 4.9's plain mean (with ``avg_unvisited="ignore"`` unvisited values are left out of it);
  plain IOG (w = 0) gets stuck as in Table 4.1.
* ``merge_simultaneous`` (``bu``, ``avg``, ``wiog``): ``"fuse"`` (default, ours; the thesis
  does not discuss the case) fuses simultaneous observations as above; ``"lowest_index"`` is
  the rules with no special case: Eq. 4.3's set of newest values resolved by the lowest index,
  the other observers' readings of that step not fused into it, equal stamps never merged (so
  under BU each observer keeps its own value and the outdated holders take the lowest-index
  observer's).
* ``merge_receivers`` (``avg`` and ``wiog``): ``"all"`` (default): every holder for which the
  cell triggers takes the merged value (section 4.3.2: U_i "overwrites" its value by the mean);
  ``"outdated"``: only holders with an older stamp do, holders with the newest stamp keep
  theirs (section 4.3.1's "outdated"; the maps of the newest and the others then differ).
* ``sdm``: holders exchange observation records (per originating UAV, per cell, counts of
  positive and negative observations, with the time up to which they are complete) and compute
  P from all observations they know of; no observation is counted twice, across any number of
  meetings and hops. Heterogeneous sensors are handled exactly.

Observation records travel with every strategy but ``none``, so ``env.observation_counts``
reports what each holder has heard of.

Observations
    ``Box(0, 1, (5, L, W), float32)`` per UAV, channels (:data:`uavsurv_envs.search.views.
    CHANNELS`): 0 its own occupancy map P (Eq. 4.1, after this step's merge), 1 its position
    (one-hot), 2 the teammates directly linked to it this step (1 at their cells), 3 staleness
    ``(t - time stamp) / max_cycles`` of each cell (1 if never updated), 4 the ground-station
    cell (one-hot; all zero without a ground station). ``state()``: one position channel per
    UAV, the occupancy map and the staleness of every holder, the ground-station cell, and
    (``state_targets=True``) the true targets.

Infos
    The default (``info_format="arrays"``) holds fixed-shape numpy values at every step, so that
    array libraries take the env as it comes (TorchRL's ``PettingZooWrapper(env=search_v0.
    parallel_env(), use_mask=True)`` stacks every info value into a tensor, as VMAS's infos):
    ``infos[agent]``: ``action_mask`` int8 (5,), ``cell`` int64 (2,) (row, col), ``detection``
    int8 (0/1 outcome of this step, -1 at reset and for a UAV lost in this step),
    ``neighbours`` int8 (H,), 1 for each holder (UAVs, then the ground station; the env's
    ``config.holders``) directly linked this step, ``step`` int64 (with ``flight_time`` also
    ``battery`` float64). The episode's statistics are in ``env.last_episode`` once it ends.
    ``info_format="python"`` gives the same infos as Python values -- ``cell`` a tuple,
    ``detection`` and ``step`` ints, ``neighbours`` a tuple of the linked holders' names -- and
    on the last step every agent's info also holds ``episode`` (the default up to 0.3.0; a
    tuple of names cannot be stacked into a tensor, hence the change).
    ``env.last_episode`` (and the "python" infos' ``episode``): ``search_time`` T,
    ``terminated``, ``truncated``, ``declared_by``, ``declared_cells``, ``n_declared``,
    ``false_declarations``, ``missed_targets``, ``error`` (some declared cell is empty, section
    5.4.1), ``fdr`` (false declarations / B, the thesis's definition), ``target_cells``,
    ``obs_std`` (standard deviation over cells of the number of observations, Fig. 5.7),
    ``obs_mean``.

Missions beyond the thesis (chapter 7's future work; every one off by default)
    *UAV loss* (``uav_failure_prob``, and ``reset(options={"failures": {"uav_1": 40}})``: uav_1
    is lost at step 40). Losses happen at the start of a step, before the moves: a lost UAV
    does not move, observe, communicate or declare in that step or later. It leaves
    ``env.agents`` the PettingZoo way: its ``terminations`` entry is True in the step it is lost
    (that step's dicts still hold it), it never reappears, and actions for it afterwards raise
    a ``ValueError``. What it had not shared is lost with it; what its teammates and the ground
    station hold stays. When every UAV is lost the episode terminates. ``episode`` then also
    has ``lost_uavs`` (``{name: step}``) and ``all_lost``. The vector env, its SB3 view and the
    coordinator keep a lost UAV's row: zero observation, a stay-only action mask,
    ``infos["alive"]``.

    *Flight time* (``flight_time`` steps on a full battery, ``recharge_steps``). A step costs one
    unit of battery, except a step in which a UAV starts at the ground station and stays
    (action 0): it is parked and recharges ``flight_time / recharge_steps`` (up to full). A UAV
    whose battery is empty after its move, away from the ground station, is lost in that step
    (before its reading); one that lands empty at the station is not. The remaining battery is
    ``infos[agent]["battery"]`` (steps of flight), the observation channel ``battery`` (its
    fraction, in every cell) and one ``state()`` channel per UAV.

    *Regions, no-fly and occluded cells* (``region_mask``, ``no_fly_cells``, ``occluded_cells``
    with ``occluded_p``, ``occluded_q``). Cells outside the region and no-fly cells cannot be
    entered (the move leaves the UAV in place; the action mask forbids it) and hold no targets;
    start cells, target cells and the ground station must be enterable; random targets and
    starts are drawn among the enterable cells. In an occluded cell (e.g. under a canopy) every
    reading has the occluded sensor's ``(p, q)``, and so has its Bayes update (Eq. 4.1) and its
    sensed-data count. Observation channels ``blocked`` and ``occluded`` (and a ``state()``
    channel of the blocked cells); ``uavsurv_envs.analysis.cell_counts`` gives the thesis's
    observation counts per cell with each cell's sensor.

    *Delayed links* (``comm_delay = d``): what a holder sends in step t arrives in step t + d and
    is merged by the same rule and time-stamp trigger (newest wins; sensor records counted
    once). Details: :mod:`uavsurv_envs.search.communication`.

    Extra observation channels appear, after the five, only when their feature is on, in the
    order ``battery``, ``blocked``, ``occluded`` (:func:`uavsurv_envs.search.views.channels`).

Scenarios
    ``scenario="NAME"`` takes a preset of :mod:`uavsurv_envs.scenarios` (every set-up of
    chapters 4-6 and missions built on the features above); the other arguments override it.

Accessors for scripted planners
    ``env.belief(name)``, ``env.logodds(name)``, ``env.timestamps(name)``,
    ``env.observation_counts(name, kind="all"|"positive"|"negative")`` with ``name`` a UAV or
    ``"ground_station"``; ``env.config`` (the frozen :class:`SearchConfig`), ``env.t``.

Many episodes at once
    :class:`uavsurv_envs.vector.SearchVectorEnv` (arrays, auto-reset, for learning) and
    :class:`uavsurv_envs.search.SearchEpisodeBatch` (ParallelEnvs sharing one batched core,
    stepped together; for policies written against the ParallelEnv, as the evaluation does;
    ``step_actions`` steps them with an ``(N, A)`` array and builds no dicts, for callers that
    need no observations).

Version history
    v0: initial release (uavsurv 0.1.0). uavsurv 0.2.0: merging follows the thesis's time-stamp
    rule (merge only where stamps differ; BU keeps the newest holder's value; simultaneous
    observations fused once; ``merge_receivers``), ``comm_range=0`` links nobody on a 1 x 1 grid.
    Results with limited range, AVG and WIOG, and of policies that draw random numbers (their
    own stream since 0.2.0) differ from 0.1.0's. uavsurv 0.3.0: the missions beyond the thesis
    (UAV loss, flight time, regions, no-fly and occluded cells, delayed links) and
    ``scenario``, all off by default: every default result is unchanged (tests/golden). Next
    release: ``avg_unvisited`` defaults to ``"literal"`` (Eq. 4.4 as printed; ``"ignore"``, the
    previous default, stays an option), so default AVG and WIOG results differ from 0.3.0's;
    the option ``merge_simultaneous`` (default ``"fuse"``, unchanged behaviour); the infos
    default to ``info_format="arrays"`` (fixed-shape arrays that TorchRL's wrapper stacks;
    ``neighbours`` a 0/1 row per holder, the episode statistics in ``env.last_episode``);
    ``info_format="python"`` gives 0.3.0's infos. No episode changes. The world is a
    ``SearchState`` advanced by pure stages (``uavsurv_envs.search.state``, ``stages``);
    ``SearchCore`` keeps every attribute it had. The constructors have typed signatures that
    IDEs and type checkers read.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from uavsurv_envs._core.params import doc_table
from uavsurv_envs._core.signature import same_signature
from uavsurv_envs.search.config import PARAMS, SearchConfig
from uavsurv_envs.search.env import CooperativeSearchEnv

__doc__ = __doc__.replace("{arguments}", doc_table(PARAMS))

__all__ = ["CooperativeSearchEnv", "SearchConfig", "env", "parallel_env", "raw_env"]


@same_signature(CooperativeSearchEnv)
def parallel_env(**kwargs: Any) -> CooperativeSearchEnv:
    """The ParallelEnv (the native interface)."""
    return CooperativeSearchEnv(**kwargs)


@same_signature(CooperativeSearchEnv)
def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC env without wrappers, derived from the ParallelEnv."""
    return parallel_to_aec(CooperativeSearchEnv(**kwargs))


@same_signature(CooperativeSearchEnv)
def env(**kwargs: Any) -> AECEnv:
    """The AEC env with PettingZoo's order-enforcing wrapper. (``AssertOutOfBoundsWrapper`` is
    left out: the env itself raises a ``ValueError`` naming the agent and the bad action.)"""
    aec = raw_env(**kwargs)
    aec = wrappers.OrderEnforcingWrapper(aec)
    return aec
