"""``auction``: market-based coordination of the search by sequential single-item auctions of
cells among linked UAVs (ours, after the thesis's section 7.2.3: "The UAVs can use market based
strategies (e.g., negotiations and auctions)"). The rules are those of :class:`AuctionPolicy`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs.search.actions import STAY, Cell, action_towards
from uavsurv_envs.validation import check_float

from ..interface import Actions, Infos, Observations, register_policy
from .common import CANDIDATE_TOL, SearchPolicy, neighbour_names

__all__ = ["AuctionPolicy", "link_groups", "sequential_auction"]


def link_groups(
    agents: Sequence[str],
    infos: Mapping[str, Mapping[str, Any]],
    holders: Sequence[str] | None = None,
) -> list[list[str]]:
    """The connected groups of ``agents`` over the links ``infos[a]["neighbours"]`` (other
    holders, e.g. the ground station, are ignored): each group in the order of ``agents``, the
    groups in the order of their first member. ``holders`` (the env's ``config.holders``) names
    the entries of a 0/1 ``neighbours`` row (``info_format="arrays"``); names are read as
    they are."""
    members = set(agents)
    group_of: dict[str, int] = {}
    groups: list[list[str]] = []
    for start in agents:
        if start in group_of:
            continue
        group_of[start] = len(groups)
        found, stack = {start}, [start]
        while stack:
            agent = stack.pop()
            for other in neighbour_names(infos[agent].get("neighbours"), holders or ()):
                if other in members and other not in found:
                    found.add(other)
                    group_of[other] = len(groups)
                    stack.append(other)
        groups.append([a for a in agents if a in found])
    return groups


def sequential_auction(
    bids: Mapping[str, Sequence[np.ndarray]], taken: np.ndarray | None = None
) -> dict[str, int | None]:
    """A sequential single-item auction: every bidder wins at most one item.

    Args:
        bids: per bidder, in bidding (priority) order, its bid tiers: flat ``(C,)`` arrays of
            costs, ``inf`` where it does not bid. A bidder bids from its first tier that still
            has an unallocated item (tier 0: its candidate cells, tier 1: the fallback).
        taken: ``(C,)`` bool items not for sale (held by teammates), or None.

    Returns:
        The flat index of the item each bidder wins, None if it wins nothing. Round after
        round the lowest bid of all bidders still without an item wins; ties go to the bidder
        first in ``bids``, then to the lowest flat index. The item leaves the sale.
    """
    order = list(bids)
    size = next((len(t) for tiers in bids.values() for t in tiers), 0)
    allocated = np.zeros(size, dtype=bool) if taken is None else np.array(taken, dtype=bool)
    won: dict[str, int | None] = dict.fromkeys(order)
    waiting = list(order)
    while waiting:
        best: tuple[float, int, int] | None = None  # (bid, bidder position, item)
        for position, bidder in enumerate(waiting):
            for tier in bids[bidder]:
                offer = np.where(allocated, np.inf, tier)
                item = int(np.argmin(offer))
                if np.isfinite(offer[item]):
                    if best is None or offer[item] < best[0]:
                        best = (float(offer[item]), position, item)
                    break
        if best is None:
            break
        _, position, item = best
        won[waiting.pop(position)] = item
        allocated[item] = True
    return won


@register_policy("auction")
class AuctionPolicy(SearchPolicy):
    """Market-based search: sequential single-item auctions of cells among linked UAVs (7.2.3).

    Each UAV flies to its *goal* cell along a shortest path on the enterable cells
    (:meth:`GridPaths.next_step <baselines.grid_paths.GridPaths.next_step>`) and observes every
    cell it enters; goals are sold by auctions. The rules, every step:

    * **Groups.** The live UAVs not under the battery guard form groups: the connected
      components of the links ``infos[a]["neighbours"]`` among the live UAVs (a UAV flying
      home to recharge still relays; it does not bid). Each group holds its own auction; a UAV
      without links is a group of one.
    * **Candidate cells** of UAV ``i``, from its own map ``env.belief(uav_i)``: the cells it can
      reach (enterable, connected to its cell and, under the battery guard, within a full
      battery's round trip of the ground station) with ``theta_minus <= P < theta_plus``
      (as DDI, Alg. 5). Its *fallback* (used when no candidate is left to it) is every such
      reachable cell with ``P < theta_plus``.
    * **Bid** of UAV ``i`` for cell ``c`` (a cost, lowest wins): ``(1 + d_i(c)) / P_i(c)``,
      ``d_i`` the BFS travel steps from its current cell (the observation on arrival is the
      ``1``), ``P_i`` its own map: the travel cost per unit of probability that the target is
      there, i.e. ``log`` of the bid is the travel cost ``log(1 + d)`` minus the value
      ``log P`` (scale-free, so a UAV among well-searched cells still heads for the likeliest
      ones; a cell with ``P = 0`` gets no bid).
    * **Who bids.** A UAV needs a goal (and bids) if it has none (first step, after the battery
      guard gave it back, after its goal was released), if it is in its goal (the goal's
      observation has been taken), if its goal is no longer in its candidate set (or fallback,
      when it has no candidates) by its own map, or if another member of its group holds the
      same goal with a lower bid for it (or an equal bid and a lower index: groups that meet
      settle duplicates). The others keep their goals, which are not for sale.
    * **Rounds** (:func:`sequential_auction`). While some bidder of the group has no item and
      some item is left: each such bidder offers its lowest bid over its candidate cells not
      yet allocated (its fallback if none is left); the lowest offer wins (ties: the lower UAV
      index, then the lower flat cell index ``row * W + col``) and the winner leaves the sale
      with that item. A UAV at a cell that stays a candidate (a positive reading) offers
      ``1 / P`` for it and so usually buys it again: it stays and observes.
    * **When.** An auction is held in a group at every step at which at least one of its members
      needs a goal. A UAV that wins nothing (every cell taken or resolved) stays where it is.
    * **Isolated UAVs, losses, the battery guard.** An isolated UAV runs the same auction alone
      (the nearest best cell of its own map). Goals of UAVs in other groups are not known and
      may coincide. A lost UAV's goal is released (candidates span the whole grid, so its
      unfinished cells are bid for by the others); a UAV taken over by the battery guard drops
      its goal and bids again when it is handed back at the ground station.
    * No randomness: given the env's episode the policy's moves are determined.

    Args:
        theta_minus: a cell with ``P < theta_minus`` is no candidate (DDI's ``theta_minus``).
    """

    name = "auction"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {
        "start": "ground_station",
        "comm_topology": "uav",
        "merge": "bu",
    }

    def __init__(self, theta_minus: float = 0.5) -> None:
        super().__init__()
        self.theta_minus = check_float("theta_minus", theta_minus, 0.0, 1.0, low_open=True)

    def _reset(self) -> None:
        self._theta_plus = float(self._config.theta_plus)
        if not self.theta_minus < self._theta_plus:
            raise ValueError(
                f"{self.name}: theta_minus must be < the env's theta_plus={self._theta_plus}, "
                f"got theta_minus={self.theta_minus}"
            )
        self._goals: dict[str, Cell | None] = dict.fromkeys(self._agents)
        self.auctions = 0
        """Number of auctions held in the episode."""

    @property
    def goals(self) -> dict[str, Cell | None]:
        """Every UAV's current goal cell (None: none)."""
        return dict(self._goals)

    def _on_lost(
        self, lost: list[str], live: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        for agent in lost:
            self._goals[agent] = None

    def _on_guard(self, agent: str) -> None:
        self._goals[agent] = None

    def item_sets(self, agent: str, cell: Cell, belief: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(candidates, fallback)`` of ``agent`` in ``cell`` with map ``belief``, (L, W)
        bool masks (class docstring)."""
        open_cells = self._mission_cells(cell) & (belief < self._theta_plus) & (belief > 0.0)
        return open_cells & (belief >= self.theta_minus - CANDIDATE_TOL), open_cells

    @staticmethod
    def bid_values(distances: np.ndarray, belief: np.ndarray) -> np.ndarray:
        """Bids ``(1 + d) / P`` (inf where ``d`` is inf or ``P`` is 0), elementwise."""
        with np.errstate(divide="ignore", over="ignore"):  # a tiny P overflows to inf: no bid
            return np.where(belief > 0.0, (1.0 + distances) / belief, np.inf)

    def bids(self, cell: Cell, belief: np.ndarray) -> np.ndarray:
        """``(L, W)`` bids of a UAV in ``cell`` with map ``belief`` for every cell (inf where
        it cannot go)."""
        return self.bid_values(self._paths.distances_from(cell), belief)

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """Goals from this step's auctions; one move towards the goal for every UAV."""
        free = set(agents)
        cells = {a: self._cell(infos, a) for a in agents}
        live = [a for a in self._agents if a in self._alive and a in infos]
        for group in link_groups(live, infos, self._holders):
            members = [a for a in group if a in free]
            if members:
                self._auction(members, cells)
        actions = {}
        for agent in agents:
            goal = self._goals[agent]
            nxt = None if goal is None else self._paths.next_step(cells[agent], goal)
            actions[agent] = STAY if nxt is None else action_towards(cells[agent], nxt)
        return actions

    def _auction(self, members: list[str], cells: Mapping[str, Cell]) -> None:
        """The group's auction if one of ``members`` needs a goal (class docstring)."""
        beliefs = {a: self._env.belief(a) for a in members}
        sets = {a: self.item_sets(a, cells[a], beliefs[a]) for a in members}
        bids = {a: self.bids(cells[a], beliefs[a]) for a in members}
        needy = []
        holder: dict[Cell, tuple[float, int, str]] = {}
        for agent in members:
            goal = self._goals[agent]
            candidates, fallback = sets[agent]
            items = candidates if candidates.any() else fallback
            if goal is None or goal == cells[agent] or not items[goal]:
                needy.append(agent)
                continue
            key = (float(bids[agent][goal]), self._index[agent], agent)
            rival = holder.get(goal)
            if rival is None or key < rival:
                if rival is not None:
                    needy.append(rival[2])
                holder[goal] = key
            else:
                needy.append(agent)
        if not needy:
            return
        self.auctions += 1
        needy.sort(key=self._index.__getitem__)
        taken = np.zeros(self._shape[0] * self._shape[1], dtype=bool)
        for goal in holder:
            taken[goal[0] * self._shape[1] + goal[1]] = True
        tiers = {}
        for agent in needy:
            flat = bids[agent].reshape(-1)
            tiers[agent] = [np.where(mask.reshape(-1), flat, np.inf) for mask in sets[agent]]
        won = sequential_auction(tiers, taken)
        for agent, item in won.items():
            self._goals[agent] = None if item is None else divmod(item, self._shape[1])
