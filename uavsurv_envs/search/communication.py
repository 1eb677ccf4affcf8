"""Step 4 of a search step: who hears whom (section 3.2.6) and the merge of section 4.3.

:class:`Communication` belongs to one :class:`~uavsurv_envs.search.core.SearchCore`; its methods
take the batch's :class:`~uavsurv_envs.search.state.SearchTables` and update the
:class:`~uavsurv_envs.search.state.SearchState`'s arrays in place: the links and neighbour
sets of the step, the sensor logs every holder has heard of (they travel with every strategy
but ``"none"``, so ``observation_counts`` works for all), and the maps through the configured
:class:`~uavsurv_envs.search.merging.MergeRule`.

Three exact paths, chosen per step, that give identical maps (tests compare them):

* **observed cells only**: a range covering the grid and no packet loss make the graph
  complete every step; for rules under which every participant ends each merge with the same
  map, the maps then differ before a merge only in the cells observed in this step, and the
  merge runs on those ``A`` columns (``O(H A)``);
* **triggered receivers** (any other step): the receivers for which a cell triggers are found
  by comparing linked pairs, and merged over their neighbour lists
  (:class:`~uavsurv_envs.search.merging.Groups`; memory grows with the links);
* **dense** (``column_merge = False``, or a complete graph in a step): the rule's reference
  implementation over whole maps.

**Delayed links** (``comm_delay = d > 0``, ours, thesis section 7.2.2): what a holder sends in
step ``t`` -- its map and stamps after its own observation of ``t``, before the merge, and its
sensor-log prefixes -- travels over the links of step ``t`` and arrives in step ``t + d``. A
holder then merges its current map with the arriving maps by the same rule and the same
stamp trigger (a cell merges where an arriving stamp differs from its own; the newest stamp
wins), and learns the arriving sensor-log prefixes (no reading is counted twice). Ties among
equal newest stamps go to the receiver's own value, then to the senders in ascending index.
Nothing arrives in the first ``d`` steps of an episode; a message from a UAV lost since it was
sent still arrives; a lost receiver takes nothing. The ``neighbours`` of the infos and the
teammates channel are this step's links (what is sent now). Two observations of one cell in the
same step that meet only later have equal stamps and are not fused again (the stamp rule; SDM
counts both). With ``kernel="numba"`` the delayed links' prefixes and merge run compiled
(:func:`~uavsurv_envs.search.kernels.arriving_prefixes`,
:func:`~uavsurv_envs.search.kernels.merge_arriving`), bit for bit the numpy code here, which
stays the reference (``kernel="numpy"``; ``tests/envs/search/test_compiled.py``). The numpy
form costs ``O(links x C)`` elements of fancy indexing and grouping a step, ``A^2 C`` on a
dense graph: at A = 200 on 10 x 10 cells with unlimited range, about a second a step against
some 50 ms compiled, which is about the undelayed step's time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavsurv_envs.search import comms, merging, sensor_log
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.occupancy import LOGODDS_CAP
from uavsurv_envs.search.state import SearchState, SearchTables, everyone_alive

_CHUNK_ELEMENTS = 1 << 21
"""Pair comparisons are cut into pieces of about this many elements."""


def _kernels():
    """:mod:`uavsurv_envs.search.kernels`, imported (with numba) only when used."""
    from uavsurv_envs.search import kernels

    return kernels


def merging_code(rule: merging.MergeRule) -> int:
    """The compiled kernels' code of a merge rule (the registry's ``merging.MERGE_CODES``)."""
    return merging.MERGE_CODES[rule.name]


class _Layout:
    """The groups of a triggered merge: receivers ``(episode, holder, cell)`` (flat indices
    ``(b * H + h) * C + c``) and, per receiver, its entries over ``links[b, h]`` in ascending
    index, after the receiver's own entry if ``own_first``.

    Attributes: ``b_g, h_g, c_g`` (per receiver), ``starts`` (first entry of each group),
    ``group`` (receiver of each entry), ``sender``, ``b_e``, ``c_e`` (per entry), ``own`` (the
    receiver's own entry; only with ``own_first``).
    """

    def __init__(
        self, receivers: np.ndarray, links: np.ndarray, h: int, c: int, own_first: bool
    ) -> None:
        self.b_g, rest = np.divmod(receivers, h * c)
        self.h_g, self.c_g = np.divmod(rest, c)
        degree = links.sum(axis=2).reshape(-1)  # (N H,)
        row_start = np.concatenate([[0], np.cumsum(degree)])
        linked = np.nonzero(links)[2]
        key = self.b_g * h + self.h_g
        lengths = degree[key] + int(own_first)
        self.starts = np.cumsum(lengths) - lengths
        self.group = np.repeat(np.arange(receivers.size), lengths)
        offsets = np.arange(self.group.size) - self.starts[self.group]
        index = row_start[key][self.group] + offsets
        if own_first:
            self.own = offsets == 0
            self.sender = np.where(self.own, self.h_g[self.group], linked[index - 1])
        else:
            self.sender = linked[index]
        self.b_e, self.c_e = self.b_g[self.group], self.c_g[self.group]


class _Sent(NamedTuple):
    """What arrives over the delayed links in a step: ``arriving`` ``(N, H, H)`` (receiver,
    sender) pairs, and the maps ``logodds``, ``stamps`` ``(N, H, C)`` their senders sent."""

    arriving: np.ndarray
    logodds: np.ndarray
    stamps: np.ndarray


class Communication:
    """Links, neighbour sets and merging of ``n_envs`` episodes of one config.

    Attributes:
        rule: the merge rule (``None`` for ``merge="none"``: no communication at all).
        topology: ``(H, H)`` holder pairs that may ever talk.
        participants: ``(H,)`` holders that communicate at all.
        always_full: the graph among the participants is complete in every step.
        observed_cells_only: the "observed cells only" fast path is exact and used.
        column_merge: merge only the triggered receivers (``False``: the dense reference).
    """

    def __init__(self, config: SearchConfig, n_envs: int) -> None:
        cfg = config
        self.config = cfg
        self.n_envs = n = n_envs
        a, h = cfg.n_uavs, cfg.n_holders
        self.rule = merging.rule_for(cfg.merge, cfg.wiog_weight, cfg.avg_unvisited,
                                     cfg.merge_receivers, cfg.merge_simultaneous)  # fmt: skip
        self.enabled = self.rule is not None
        self.topology = comms.topology_mask(a, cfg.ground_station is not None, cfg.comm_topology)
        self._eye = np.broadcast_to(np.eye(h, dtype=bool), (n, h, h))
        self.participants = np.zeros(h, dtype=bool)
        if self.enabled:
            self.participants[:a] = cfg.comm_topology in ("uav", "both") or a == 1
            if cfg.ground_station_links:
                self.participants[a] = True
                if cfg.comm_topology == "ground_station" and a > 1:
                    self.participants[:a] = False  # UAVs never talk to each other directly
        self.full_adjacency = np.eye(h, dtype=bool) | np.outer(self.participants, self.participants)
        self.always_full = False
        # A range covering the grid links every pair wherever they are (the ground station is a
        # cell of the grid too): such lossless links are the same every step.
        covers = comms.range_covers_grid(cfg.comm_range, cfg.zero_range, cfg.grid_shape)
        if self.enabled and covers and cfg.packet_loss == 0.0:
            adjacency = self.adjacency(self.topology[None])
            self.always_full = bool((adjacency == self.full_adjacency).all())
        self.observed_cells_only = self.always_full and self._rule.identical_under_full_graph
        self.column_merge = True
        self.delay = cfg.comm_delay
        if self.delay > 0:
            self.always_full = self.observed_cells_only = False
        self.compiled_delay = self.delay > 0 and self.enabled and cfg.kernel == "numba"
        """The delayed links run their compiled kernels (``kernel="numba"``), bit for bit the
        numpy reference (:meth:`_merge_arriving`)."""
        if self.compiled_delay:
            with np.errstate(divide="ignore"):
                weight = getattr(self.rule, "weight", 0.5)
                log_w, log_1w = float(np.log(weight)), float(np.log1p(-weight))
            # log(n) of the averages (merge_dense.log_counts): n <= H distinct members a group
            self._delay_kconst = (
                merging_code(self._rule), LOGODDS_CAP,
                getattr(self.rule, "unvisited", "ignore") == "literal",
                getattr(self.rule, "receivers", "all") == "all", log_w, log_1w,
                np.log(np.arange(1, h + 2, dtype=np.float64)),
            )  # fmt: skip
        self._part_idx = np.flatnonzero(self.participants)
        self._pair_i, self._pair_j = np.triu_indices(h, 1)
        if self.always_full:
            self._const_links = np.broadcast_to(self.topology, (n, h, h)).copy()
            self._const_adj = np.broadcast_to(self.full_adjacency, (n, h, h)).copy()

    @property
    def _rule(self) -> merging.MergeRule:
        """The merge rule, read where the caller runs only with one (not ``merge="none"``)."""
        assert self.rule is not None
        return self.rule

    @property
    def constant_links(self) -> np.ndarray | None:
        """``(N, H, H)`` the links of every step when the graph is complete in each
        (:attr:`always_full`), else None."""
        return self._const_links if self.always_full else None

    def shares(self, array: np.ndarray) -> bool:
        """``array`` is one of the constant link arrays this stage hands to the state on a
        complete graph (:meth:`run`): a writer must copy it first."""
        return self.always_full and (array is self._const_links or array is self._const_adj)

    # -- the graph --------------------------------------------------------------------------------

    def links(self, tables: SearchTables, state: SearchState, draw_losses: bool) -> np.ndarray:
        """``(N, H, H)`` direct links of this step (no diagonal): in range (section 3.2.6),
        allowed by the topology, and not dropped (``packet_loss``, one draw per link from each
        episode's generator, when ``draw_losses``). Compiled twin (with :meth:`adjacency`):
        ``stage_kernels.link_graph``."""
        cfg = self.config
        n, h = tables.n_envs, cfg.n_holders
        if not self.enabled:
            return np.zeros((n, h, h), dtype=bool)
        hpos = state.pos
        if cfg.ground_station is not None:
            gs = np.full((n, 1), tables.gs_cell, dtype=np.int64)
            hpos = np.concatenate([state.pos, gs], axis=1)
        rows, cols = np.divmod(hpos, tables.cols)
        links = comms.in_range(rows, cols, cfg.comm_range, cfg.zero_range == "same_cell")
        links &= self.topology
        if not everyone_alive(tables, state):  # a lost UAV talks to nobody
            alive = state.alive_holders()
            links &= alive[:, :, None] & alive[:, None, :]
        if draw_losses and cfg.packet_loss > 0.0:
            links = comms.drop_links(links, cfg.packet_loss, state.rngs)
        return links

    def adjacency(self, links: np.ndarray) -> np.ndarray:
        """Neighbour sets ``N_i`` (diagonal True; the closure with ``relay="connected"``)."""
        adj = links | np.eye(links.shape[-1], dtype=bool)
        if self.config.relay == "connected":
            adj = comms.connected_closure(adj)
        return adj

    def reset(self, tables: SearchTables, state: SearchState, slots: np.ndarray) -> None:
        """The links of freshly reset episodes (no losses are drawn at reset)."""
        links = self.links(tables, state, draw_losses=False)
        state.links[slots] = links[slots]
        state.adjacency[slots] = self.adjacency(links)[slots]

    # -- the step ---------------------------------------------------------------------------------

    def run(self, tables: SearchTables, state: SearchState, detect: np.ndarray) -> None:
        """Exchange and merge after this step's observations ``detect`` ``(N, A)``, in place."""
        if self.delay > 0:
            self._run_delayed(tables, state)
            return
        if self.always_full and everyone_alive(tables, state):
            state.adjacency, state.links = self._const_adj, self._const_links
            self._learn_all(tables, state, detect)
            if self.observed_cells_only:
                self._merge_observed_cells(tables, state)
                return
            full: np.ndarray | None = self.participants
        else:
            known = self._own_prefixes(tables, state)
            state.links = self.links(tables, state, draw_losses=True)
            state.adjacency = adj = self.adjacency(state.links)
            full = self.participants if (adj == self.full_adjacency).all() else None
            if self.enabled:
                known = sensor_log.newest_prefixes(known, adj)
            self._learn(tables, state, known)
        if self.rule is None:
            return
        if not self.rule.merges_values:  # SDM: stamps were raised by sensor_log.learn
            self._sdm_maps(tables, state)
        elif full is None and self.column_merge:
            self._merge_triggered(tables, state)
        else:
            state.logodds, state.stamps = self.rule.dense(
                state.logodds, state.stamps, state.adjacency, full, state.t,
                self._own_fresh(tables, state),
            )  # fmt: skip

    @staticmethod
    def _own_prefixes(tables: SearchTables, state: SearchState) -> np.ndarray:
        """``(N, H, A)`` the sensor-log prefixes each holder knows, with each UAV's own log up
        to this step."""
        known = state.known.copy()
        known[tables.bi, tables.ai, tables.ai] = state.t[:, None]
        return known

    def _learn(self, tables: SearchTables, state: SearchState, known: np.ndarray) -> None:
        """Each holder learns the readings of the prefixes ``known`` it did not know
        (:func:`~uavsurv_envs.search.sensor_log.learn`; under SDM raising the stamps)."""
        stamps = state.stamps if self.rule is not None and not self.rule.merges_values else None
        sensor_log.learn(state.log, state.known, known, tables.origin_class, state.cnt_pos,
                         state.cnt_neg, stamps=stamps)  # fmt: skip
        state.known = known

    def _sdm_maps(self, tables: SearchTables, state: SearchState) -> None:
        """SDM: every map from its counts (:meth:`sdm_logodds`)."""
        state.logodds = self.sdm_logodds(
            tables, np.moveaxis(state.cnt_pos, 2, -1), np.moveaxis(state.cnt_neg, 2, -1)
        )

    # -- delayed links ---------------------------------------------------------------------------

    def _run_delayed(self, tables: SearchTables, state: SearchState) -> None:
        """Send this step's messages and merge those sent ``delay`` steps ago (module
        docstring)."""
        h = tables.n_holders
        known = self._own_prefixes(tables, state)
        state.links = self.links(tables, state, draw_losses=True)
        ring = state.in_flight  # the messages on the links (SearchState.in_flight)
        assert ring is not None  # made with comm_delay > 0
        k = ring.next
        ring.next = (k + 1) % self.delay
        lo_d, st_d = ring.logodds[k].copy(), ring.stamps[k].copy()
        known_d, links_d = ring.known[k].copy(), ring.links[k].copy()
        valid = (ring.t[k] == state.t - self.delay) & (state.t > self.delay)
        ring.logodds[k], ring.stamps[k] = state.logodds, state.stamps
        ring.known[k], ring.links[k], ring.t[k] = known, state.links, state.t
        # receiver i takes what j sent over their link d steps ago, if i is still flying
        arriving = links_d & valid[:, None, None] & state.alive_holders()[:, :, None]
        state.adjacency = arriving | np.eye(h, dtype=bool)
        if self.compiled_delay:
            _kernels().arriving_prefixes(arriving, known, known_d)
        elif self.enabled:
            b, recv, send = np.nonzero(arriving)
            if b.size:
                np.maximum.at(known, (b, recv), known_d[b, send])
        self._learn(tables, state, known)
        if self.rule is None:
            return
        sent = _Sent(arriving, lo_d, st_d)
        if not self.rule.merges_values:
            self._sdm_maps(tables, state)
        elif self.column_merge and self.compiled_delay:
            self._merge_arriving_compiled(tables, state, sent)
        elif self.column_merge:
            self._merge_arriving(tables, state, sent)
        else:
            self._merge_arriving_dense(tables, state, sent)

    def _own_fresh(self, tables: SearchTables, state: SearchState) -> np.ndarray:
        """``(N, H, C)`` log-likelihood ratios of this step's own observations."""
        fresh = np.zeros(state.logodds.shape)
        fresh[tables.bi, tables.ai, state.pos] = state.obs_llr
        return fresh

    def _merge_arriving_dense(self, tables: SearchTables, state: SearchState, sent: _Sent) -> None:
        """The reference: each receiver and the arriving maps as ``2H`` holders of the rule's
        dense implementation (receiver ``i`` is linked to the virtual holder ``H + j`` of what
        ``j`` sent; the virtual holders merge with nobody)."""
        arriving, lo_d, st_d = sent
        n, h = tables.n_envs, tables.n_holders
        eye = np.eye(h, dtype=bool)
        adj = np.zeros((n, 2 * h, 2 * h), dtype=bool)
        adj[:, :h, :h] = eye
        adj[:, :h, h:] = arriving
        adj[:, h:, h:] = eye
        lo = np.concatenate([state.logodds, lo_d], axis=1)
        st = np.concatenate([state.stamps, st_d], axis=1)
        fresh = np.concatenate([self._own_fresh(tables, state), np.zeros(lo_d.shape)], axis=1)
        new_lo, new_st = self._rule.dense(lo, st, adj, None, state.t, fresh)
        state.logodds, state.stamps = new_lo[:, :h].copy(), new_st[:, :h].copy()

    def _merge_arriving_compiled(
        self, tables: SearchTables, state: SearchState, sent: _Sent
    ) -> None:
        """:meth:`_merge_arriving` compiled (:func:`~uavsurv_envs.search.kernels.merge_arriving`,
        bit for bit), in place."""
        arriving, lo_d, st_d = sent
        for name in ("logodds", "stamps"):
            arr = getattr(state, name)
            if not (arr.flags.c_contiguous and arr.flags.writeable):
                setattr(state, name, np.array(arr, order="C"))
        _kernels().merge_arriving(
            arriving, state.logodds, state.stamps, lo_d, st_d, state.pos, state.obs_llr, state.t,
            *self._delay_kconst,
        )  # fmt: skip

    def _merge_arriving(self, tables: SearchTables, state: SearchState, sent: _Sent) -> None:
        """The merge of the arriving maps, restricted to the (episode, receiver, cell) triples
        where an arriving stamp differs from the receiver's (as :meth:`_merge_triggered`): the
        reference of the compiled :meth:`_merge_arriving_compiled`. Its cost is ``O(links C)``
        elements of fancy indexing per step (each arriving pair's rows are compared) plus the
        groups' ``O(triggered cells x senders)`` entries: with a dense graph, ``A^2 C``."""
        arriving, lo_d, st_d = sent
        pb, pi, pj = np.nonzero(arriving)
        if pb.size == 0:
            return
        h, c = tables.n_holders, tables.n_cells
        lo, st = state.logodds, state.stamps
        chunk = max(1, _CHUNK_ELEMENTS // c)
        found = []
        for k in range(0, pb.size, chunk):
            b, i, j = pb[k : k + chunk], pi[k : k + chunk], pj[k : k + chunk]
            p_idx, cells = np.nonzero(st_d[b, j] != st[b, i])
            found.append((b[p_idx] * h + i[p_idx]) * c + cells)
        receivers = np.unique(np.concatenate(found))
        if receivers.size == 0:
            return
        # Each group: the receiver's own entry first, then what arrived, in ascending sender.
        lay = _Layout(receivers, arriving, h, c, own_first=True)
        sender, b_e, c_e = lay.sender, lay.b_e, lay.c_e
        values = np.where(lay.own, lo[b_e, sender, c_e], lo_d[b_e, sender, c_e])
        stamps = np.where(lay.own, st[b_e, sender, c_e], st_d[b_e, sender, c_e])
        self._merge_groups(tables, state, lay, values, stamps, lay.own)

    def _merge_groups(
        self, tables: SearchTables, state: SearchState, lay: _Layout, values: np.ndarray,
        stamps: np.ndarray, observers: np.ndarray,
    ) -> None:  # fmt: skip
        """Merge each receiver's group by the rule (:class:`~merging.Groups`), in place; the
        entries ``observers`` carry their UAV's own reading of this step where it is in the
        cell."""
        lo, st = state.logodds, state.stamps
        sender, b_e, c_e = lay.sender, lay.b_e, lay.c_e
        fresh = np.zeros(sender.size)
        uav = observers & (sender < tables.n_uavs)
        bu, su = b_e[uav], sender[uav]
        fresh[uav] = np.where(state.pos[bu, su] == c_e[uav], state.obs_llr[bu, su], 0.0)
        b_g, h_g, c_g = lay.b_g, lay.h_g, lay.c_g
        groups = merging.Groups(
            starts=lay.starts,
            group=lay.group,
            sender=sender,
            logodds=values,
            stamps=stamps,
            fresh_llr=fresh,
            own_logodds=lo[b_g, h_g, c_g],
            own_stamps=st[b_g, h_g, c_g],
            now=state.t[b_g],
        )
        new_lo, new_st = self._rule.groups(groups)
        lo[b_g, h_g, c_g] = new_lo
        st[b_g, h_g, c_g] = new_st

    def sdm_logodds(
        self,
        tables: SearchTables,
        pos: np.ndarray,
        neg: np.ndarray,
        cells: np.ndarray | None = None,
    ) -> np.ndarray:
        """Sensed data merging: repeated Eq. 4.1 is a sum of log-likelihood ratios,
        ``sum_k n_pos[k] l_pos[k] + n_neg[k] l_neg[k]`` over sensor classes (last axis),
        accumulated in a fixed order so that equal counts give bit-identical maps whichever
        path computed them. In occluded cells every reading has the occluded sensor's ratios;
        ``cells`` (broadcastable to ``pos.shape[:-1]``) says which cell each count is of
        (default: the last of those axes is the cell)."""
        lo = np.zeros(pos.shape[:-1])
        occluded = None
        if tables.config.occluded_cells:
            where = np.arange(tables.n_cells) if cells is None else cells
            occluded = np.broadcast_to(tables.occluded[where], lo.shape)
        for k in range(pos.shape[-1]):
            l_pos, l_neg = tables.class_l_pos[k], tables.class_l_neg[k]
            if occluded is not None:
                l_pos = np.where(occluded, tables.occ_l_pos, l_pos)
                l_neg = np.where(occluded, tables.occ_l_neg, l_neg)
            lo += pos[..., k] * l_pos
            lo += neg[..., k] * l_neg
        return np.minimum(np.maximum(lo, -LOGODDS_CAP), LOGODDS_CAP)

    def _fresh_columns(
        self, tables: SearchTables, state: SearchState, b: np.ndarray, cells: np.ndarray
    ) -> np.ndarray:
        """``(M, H, K)`` log-likelihood ratios of this step's own observations in the columns
        ``(b[m], cells[m, k])`` (0 for holders that did not observe that cell)."""
        a = tables.n_uavs
        out = np.zeros((b.shape[0], tables.n_holders, cells.shape[1]))
        observed = state.pos[b][:, :, None] == cells[:, None, :]  # (M, A, K)
        out[:, :a] = np.where(observed, state.obs_llr[b][:, :, None], 0.0)
        return out

    def _learn_all(self, tables: SearchTables, state: SearchState, detect: np.ndarray) -> None:
        """Complete graph: every participant hears every UAV's reading of this step (the log
        windows are all one event long)."""
        t = state.t[:, None, None]
        b = tables.bi[:, :, None]  # (N, 1, 1)
        h = self._part_idx[None, :, None]  # (1, P, 1)
        k = tables.origin_class[None, None, :]  # (1, 1, A)
        c = state.pos[:, None, :]  # (N, 1, A)
        d = np.broadcast_to(detect[:, None, :], (tables.n_envs, h.shape[1], tables.n_uavs))
        np.add.at(state.cnt_pos, (b, h, k, c), d)
        np.add.at(state.cnt_neg, (b, h, k, c), ~d)
        state.known[:, self._part_idx, :] = t
        if self.rule is not None and not self.rule.merges_values:
            state.stamps[b, h, c] = t

    def _merge_observed_cells(self, tables: SearchTables, state: SearchState) -> None:
        """The merge restricted to the columns of the cells observed this step (exact under the
        complete-graph invariant, see :attr:`observed_cells_only`); duplicate columns merge
        alike."""
        b = tables.bi[:, :, None]  # (N, 1, 1)
        h = np.arange(tables.n_holders)[None, :, None]  # (1, H, 1)
        c = state.pos[:, None, :]  # (N, 1, A)
        lo, st = state.logodds[b, h, c], state.stamps[b, h, c]  # (N, H, A)
        if not self._rule.merges_values:  # occupancy from the integer counts of these cells
            lo = self.sdm_logodds(tables, state.cnt_pos[b, h, :, c], state.cnt_neg[b, h, :, c], c)
        else:
            fresh = self._fresh_columns(tables, state, np.arange(tables.n_envs), state.pos)
            lo, st = self._rule.dense(lo, st, state.adjacency, self.participants, state.t, fresh)
        state.logodds[b, h, c] = lo
        state.stamps[b, h, c] = st

    def _merge_triggered(self, tables: SearchTables, state: SearchState) -> None:
        """The merge restricted to the (episode, holder, cell) triples that trigger, in place:
        holders with a linked neighbour whose time stamp differs from theirs, or that observed
        the cell in this step together with a linked neighbour.

        Every rule of section 4.3 acts on each cell independently, and a holder for which
        nothing triggers keeps its value (:mod:`~uavsurv_envs.search.merging`). Merging only
        these receivers is therefore exact; its cost follows the number of cells on which
        linked UAVs disagree times their numbers of neighbours, instead of ``N H^2 C``.
        """
        adj = state.adjacency
        pair_linked = adj[:, self._pair_i, self._pair_j] | adj[:, self._pair_j, self._pair_i]
        pb, pk = np.nonzero(pair_linked)  # linked holder pairs (episode, pair)
        if pb.size == 0:
            return
        h, c = tables.n_holders, tables.n_cells
        hi, hj = self._pair_i[pk], self._pair_j[pk]
        lo, st = state.logodds, state.stamps
        chunk = max(1, _CHUNK_ELEMENTS // c)
        found = []
        for k in range(0, pb.size, chunk):
            b, i, j = pb[k : k + chunk], hi[k : k + chunk], hj[k : k + chunk]
            si, sj = st[b, i], st[b, j]  # (P', C)
            now = state.t[b][:, None]
            p_idx, cells = np.nonzero((si != sj) | ((si == now) & (sj == now)))
            base = b[p_idx] * h
            found += [(base + i[p_idx]) * c + cells, (base + j[p_idx]) * c + cells]
        receivers = np.unique(np.concatenate(found))
        if receivers.size == 0:
            return
        # Neighbour lists (the receiver included), in ascending holder index.
        lay = _Layout(receivers, adj, h, c, own_first=False)
        sender, b_e, c_e = lay.sender, lay.b_e, lay.c_e
        observers = np.ones(sender.size, dtype=bool)
        self._merge_groups(
            tables, state, lay, lo[b_e, sender, c_e], st[b_e, sender, c_e], observers
        )
