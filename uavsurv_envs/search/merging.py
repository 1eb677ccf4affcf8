"""Map-merging rules of section 4.3, synchronous and vectorised over episodes, holders and cells.

Every rule takes the maps *before* this step's merge, ``logodds`` and ``stamps`` of shape
``(N, H, C)`` (episodes, holders, flattened cells), the ``(N, H, H)`` adjacency with True
diagonal (:mod:`uavsurv_envs.search.comms`; ``adjacency[b, h]`` is the neighbour set
``N_h`` of holder ``h``, itself included) and what was observed in this step (``now``, ``(N,)``
the current step, and ``fresh_llr``, ``(N, H, C)`` the log-likelihood ratio of each holder's own
observation of a cell in this step, read only where ``stamps == now``), and returns the merged
maps. No holder sees another's merged value in the same step (one hop per step).

The rules, for one holder ``h`` and one cell, following section 4.3:

* **Trigger.** "Map merging is only performed in those cells that have different time stamps
  with respect to the neighboring UAVs": a holder merges a cell when some neighbour's time
  stamp differs from its own. Equal stamps with different values (a value shared and averaged
  since) are left alone, so information that is already shared is never fused again. The one
  case the thesis does not discuss is handled below (simultaneous observations).
* **Time stamp.** The merged cell takes the newest stamp among the contributors, ``max(t)``.
* **The newest value** ``ν`` of a neighbourhood. Normally the value whose stamp is ``max(t)``.
  *Simultaneous observations* (ours): before the merge only a holder's own observation of this
  step gives a stamp equal to ``now``, so when two or more neighbours (``h`` included) hold
  stamp ``now`` they observed the cell in the same step, each knowing only its own observation
  of it. Then ``ν`` is the value of the lowest-index of them plus the log-likelihood ratios of the
  others' observations of this step (Eq. 4.1 applied once per observation): no observation is
  dropped and none is fused twice, and the holders that observed together trigger a merge even
  though their stamps are equal. If several neighbours share an *older* newest stamp with
  different values (possible only where a simultaneous observation reached holders partially:
  packet loss, the ground-station topology), the lowest index is taken: a time stamp cannot
  tell which of them knows more.
* **Simultaneous observations, the other reading** (``simultaneous="lowest_index"``): the
  thesis's rules with no special case. Eq. 4.3 is a set when several stamps equal ``max(t)``;
  it is resolved by the lowest index (``ν`` is the lowest-index newest holder's value, the
  others' observations of this step are not fused into it), and holders with equal stamps do
  not merge with each other (section 4.3: merging "is only performed in those cells that have
  different time stamps"). Under BU an outdated holder takes that value and every
  simultaneous observer keeps its own; under AVG / WIOG the observers' values are distinct
  values of ``P``. The thesis does not discuss the case; its statement that with unlimited
  communication BU "is sufficient to perform as good as sharing all observations" (section
  4.4) holds only with ``"fuse"``, the default.
* **BU** (Eq. 4.3): a holder whose stamp is outdated (``τ_h < max(t)``, section 4.3.1) takes
  ``ν``; a holder with the newest stamp keeps its value (simultaneous observers take ``ν``).
* **AVG** (Eq. 4.4) and **WIOG** (Eq. 4.5-4.9): the set ``P`` of Eq. 4.2 holds the *distinct*
  neighbour values (section 4.3.2: "n is equal to the number of UAVs with different values"),
  a group of simultaneous observers counting as the one value ``ν``. Eq. 4.4 as printed
  (``unvisited="literal"``, the default): a holder whose own P is 0.5 and that sees n = 2
  distinct values takes the other one; otherwise every holder takes the mean of all n
  distinct values, unvisited 0.5 values included. WIOG's mean (Eq. 4.9) has no special case.
  ``unvisited="ignore"`` (an option, not the printed equation): never-updated values (stamp 0,
  P = 0.5) are left out of the mean whenever an informed value exists, for every holder.
  Who takes the result is a reading (``receivers``): ``"all"`` (default) -- every holder for
  which the cell triggers merges ("the UAV U_i then overwrites P_i,c by this mean value");
  ``"outdated"`` -- only holders with an older stamp merge, as section 4.3.1 defines
  "outdated", and holders with the newest stamp keep their value (simultaneous observers take
  ``ν``).

Untouched cells keep their exact value. With unlimited range the maps of ``"bu"`` (and of
``"avg"``/``"wiog"`` with ``receivers="all"``, ``unvisited="ignore"``) stay identical, with
``simultaneous="fuse"``.

Fast path: when the graph among the communicating holders is complete in every episode
(unlimited range, the common case), pass ``full=participants`` (an ``(H,)`` bool mask of the
holders that communicate): every participant then has the same neighbour set, so the
neighbourhood's quantities are computed once per cell, in ``O(H C)`` instead of ``O(H^2 C)``;
non-participants are untouched. Both paths give identical results.

Two implementations agree bit for bit: over whole maps, :mod:`~uavsurv_envs.search.merge_dense`
(the reference, :meth:`MergeRule.dense`), and over the neighbour lists of the receivers for which
something triggers, :mod:`~uavsurv_envs.search.merge_groups` (:meth:`MergeRule.groups`); the
compiled twins are :mod:`~uavsurv_envs.search.merge_kernels`. This module holds the rules as
strategies and their registry.

Floating-point order: sums over neighbours run in a fixed order (ascending holder index for the
log-likelihood ratios, ascending value for the averages), with ``accumulate``, so that any
selection of columns merges bit for bit like the whole map.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.search import merge_groups
from uavsurv_envs.search.merge_dense import (  # noqa: F401 (re-exported: this module's names)
    RECEIVER_RULES,
    SIMULTANEOUS_RULES,
    UNVISITED_RULES,
    merge_average,
    merge_belief_update,
    merge_wiog,
    newest_stamps,
)
from uavsurv_envs.search.merge_groups import Groups

# -- the rules as strategies ----------------------------------------------------------------------


class MergeRule:
    """A merging rule of section 4.3 with its two implementations: :meth:`dense` over whole
    ``(N, H, C)`` maps (the reference) and :meth:`groups` over the neighbour lists of the
    receivers for which something triggers (:class:`Groups`; the general fast path). They agree
    bit for bit.

    Args:
        simultaneous: ``"fuse"`` (default) or ``"lowest_index"``: the reading of simultaneous
            observations (module docstring, :data:`SIMULTANEOUS_RULES`).

    Attributes:
        name: the env's ``merge`` value.
        merges_values: False for SDM, whose maps are computed from the sensor logs.
        fuse_simultaneous: ``simultaneous == "fuse"``.
        identical_under_full_graph: with a complete communication graph every step, every
            participant ends each merge with the same map (which permits the core's
            "observed cells only" fast path).
    """

    name = ""
    merges_values = True
    identical_under_full_graph = True
    fuse_simultaneous = True

    def __init__(self, simultaneous: str = "fuse") -> None:
        if simultaneous not in SIMULTANEOUS_RULES:
            raise ValueError(f"simultaneous must be one of {SIMULTANEOUS_RULES}, got "
                             f"{simultaneous!r}")  # fmt: skip
        self.simultaneous = simultaneous
        self.fuse_simultaneous = simultaneous == "fuse"
        # Unfused simultaneous observers keep different values under any rule.
        self.identical_under_full_graph = self.fuse_simultaneous

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        """The rule from the env's merge settings (each rule takes the ones it reads)."""
        return cls(simultaneous)

    def _now(self, now: np.ndarray | None) -> np.ndarray | None:
        """The step as the rules see it: ``None`` (nobody observed simultaneously) when
        simultaneous observations are not fused."""
        return now if self.fuse_simultaneous else None

    def _groups(self, groups: Groups) -> Groups:
        """``groups`` as the rules see them: with ``"lowest_index"`` no stamp equals the step
        (stamps are >= 0), so no group holds simultaneous observers."""
        if self.fuse_simultaneous:
            return groups
        return groups._replace(now=np.full_like(groups.now, -1))

    def dense(
        self,
        logodds: np.ndarray,
        stamps: np.ndarray,
        adjacency: np.ndarray,
        full: np.ndarray | None,
        now: np.ndarray,
        fresh_llr: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Merged ``(logodds, stamps)`` of ``(N, H, C)`` maps (module docstring)."""
        raise NotImplementedError

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        """Merged ``(logodds, stamps)`` of the receivers of ``groups``, ``(G,)`` each."""
        raise NotImplementedError


class BeliefUpdate(MergeRule):
    """BU (Eq. 4.3): an outdated holder takes the newest value.

    Args:
        simultaneous: as :class:`MergeRule`.
    """

    name = "bu"

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_belief_update(logodds, stamps, adjacency, full, now=self._now(now),
                                   fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        return merge_groups.groups_belief_update(self._groups(groups))


class Average(MergeRule):
    """AVG (Eq. 4.4): the mean of the distinct neighbour probabilities.

    Args:
        unvisited: ``"literal"`` (default, Eq. 4.4 as printed) or ``"ignore"``
            (:func:`merge_average`).
        receivers: ``"all"`` or ``"outdated"`` (module docstring).
        simultaneous: as :class:`MergeRule`.
    """

    name = "avg"

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls(unvisited, receivers, simultaneous)

    def __init__(
        self, unvisited: str = "literal", receivers: str = "all", simultaneous: str = "fuse"
    ) -> None:
        super().__init__(simultaneous)
        self.unvisited, self.receivers = unvisited, receivers
        self.identical_under_full_graph = (
            unvisited == "ignore" and receivers == "all" and self.fuse_simultaneous
        )

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_average(logodds, stamps, adjacency, self.unvisited, full,
                             receivers=self.receivers, now=self._now(now),
                             fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        return merge_groups.groups_average(self._groups(groups), self.unvisited, self.receivers)


class WeightedIOG(MergeRule):
    """WIOG (Eq. 4.5-4.9): ``w P_avg + (1 - w) P_iog`` over the distinct neighbour values.

    Args:
        weight: ``w`` of Eq. 4.8 (0 is plain IOG).
        unvisited, receivers, simultaneous: as :class:`Average`.
    """

    name = "wiog"

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls(weight, unvisited, receivers, simultaneous)

    def __init__(
        self,
        weight: float,
        unvisited: str = "literal",
        receivers: str = "all",
        simultaneous: str = "fuse",
    ) -> None:
        super().__init__(simultaneous)
        self.weight, self.unvisited, self.receivers = weight, unvisited, receivers
        self.identical_under_full_graph = (
            unvisited == "ignore" and receivers == "all" and self.fuse_simultaneous
        )

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_wiog(logodds, stamps, adjacency, self.weight, self.unvisited, full,
                          receivers=self.receivers, now=self._now(now),
                          fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        g = self._groups(groups)
        return merge_groups.groups_wiog(g, self.weight, self.unvisited, self.receivers)


class SensedDataMerging(MergeRule):
    """SDM (section 4.3.4): the holders exchange sensor logs
    (:mod:`~uavsurv_envs.search.sensor_log`) and compute P from every reading they know of, so
    no map values are merged."""

    name = "sdm"
    merges_values = False

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls()  # the logs hold every reading: no value to choose between observers


MERGE_RULES: dict[str, type[MergeRule] | None] = {
    "none": None,
    "bu": BeliefUpdate,
    "avg": Average,
    "wiog": WeightedIOG,
    "sdm": SensedDataMerging,
}
"""The one registry of the env's ``merge`` values: each name and its rule class (``None``: no
communication). The config's choices (``config.MERGES``), :func:`rule_for`, the compiled step's
codes (``kernels.RULE_CODES``: a rule's position here) and the parameter's documentation are
read from it."""

MERGE_CODES: dict[str, int] = {name: code for code, name in enumerate(MERGE_RULES)}
"""The compiled step's integer code of each ``merge`` value (its position in
:data:`MERGE_RULES`)."""


def rule_for(
    merge: str, weight: float, unvisited: str, receivers: str, simultaneous: str = "fuse"
) -> MergeRule | None:
    """The rule of the env's ``merge`` setting (``None`` for ``"none"``: no communication)."""
    if merge not in MERGE_RULES:
        raise ValueError(f"merge must be one of {tuple(MERGE_RULES)}, got {merge!r}")
    cls = MERGE_RULES[merge]
    if cls is None:
        return None
    return cls.from_settings(weight, unvisited, receivers, simultaneous)
