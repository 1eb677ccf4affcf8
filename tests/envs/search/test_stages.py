"""Each stage of a search step on a hand-made world, numpy stage and compiled twin side by side
(uavsurv_envs/search/stages.py <-> stage_kernels.py, merging.py <-> merge_kernels.py,
communication.py, reward.py): the values are computed by hand in the comments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsurv_envs.search import SearchConfig, SearchCore, merging, reward, sensor_log, stages, views
from uavsurv_envs.search.actions import EAST, STAY
from uavsurv_envs.search.occupancy import LOGODDS_CAP

pytest.importorskip("numba")
from uavsurv_envs.search import merge_kernels, stage_kernels

LOG9 = math.log(9.0)  # log(p / q) = -log((1 - p) / (1 - q)) for p = 0.9, q = 0.1


def world(**kw):
    """A batch-of-one core, reset with seed 0, on the numpy reference."""
    core = SearchCore(SearchConfig.create(kernel="numpy", **kw))
    core.reset([0], [np.random.default_rng(0)])
    return core


ONE_UAV = dict(grid_shape=(1, 2), n_uavs=1, n_targets=1, target_cells=[(0, 1)], start=[(0, 0)],
               sensors=[(0.9, 0.1)], merge="none", max_cycles=10)  # fmt: skip
"""A 1 x 2 grid, one UAV at (0, 0) with p = 0.9, q = 0.1, the target at (0, 1)."""


def steps_1_to_3(core, action, u):
    """Steps 1-3 of the numpy stages with the action ``action`` and the uniform ``u``."""
    tables, state = core.tables, core.search_state
    state.t += 1
    stages.move(tables, state, np.array([[action]]))
    detect, l_pos, l_neg = stages.sense(tables, state, np.array([[u]]))
    stages.own_update(tables, state, detect, l_pos, l_neg, merges_values=True)
    return state


def no_dirty(n_envs=1):
    """Change lists that are already full (``dirty_n > capacity``): nothing is listed."""
    return np.zeros((n_envs, 1), dtype=np.int64), np.full(n_envs, 2, dtype=np.int64)


# -- steps 1-3: move, read (Eq. 3.4), own update (Eq. 4.1) ----------------------------------


def test_move_sense_and_bayes_update_on_one_cell():
    # ONE_UAV: the UAV moves east into the target's cell; u = 0.5 < p is a detection (Eq. 3.4),
    # so its log-odds there become 0 + log(p / q) = log 9 = 2.1972 (Eq. 4.1, P = 0.9), stamped
    # with the step t = 1, and its sensor log holds (cell 1, detected) at step 1.
    state = steps_1_to_3(world(**ONE_UAV), EAST, 0.5)
    assert state.pos.tolist() == [[1]]
    assert state.detection.tolist() == [[1]] and state.obs_llr[0, 0] == pytest.approx(LOG9)
    assert state.logodds[0, 0].tolist() == [0.0, pytest.approx(LOG9)]
    assert state.stamps[0, 0].tolist() == [0, 1]
    assert (state.log.cell[0, 0, 0], state.log.det[0, 0, 0]) == (1, True)

    twin = world(**ONE_UAV)
    s = twin.search_state
    s.t += 1
    dirty, dirty_n = no_dirty()
    stage_kernels.move_sense_update(
        0, 1, np.array([[EAST]]), np.array([[0.5]]), s.targets, s.pos, s.logodds, s.stamps,
        s.log.cell, s.log.det, s.detection, s.obs_llr, twin.move_table, twin.p, twin.q,
        twin.l_pos, twin.l_neg, LOGODDS_CAP, True, dirty, dirty_n,
    )  # fmt: skip
    for name in ("pos", "detection", "obs_llr", "logodds", "stamps"):
        assert np.array_equal(getattr(s, name), getattr(state, name)), name


def test_a_miss_over_an_empty_cell_lowers_the_belief():
    # ONE_UAV: the UAV stays on the empty cell (0, 0): u = 0.3 >= q = 0.1 is no detection, so
    # the log-odds become log((1 - p) / (1 - q)) = log(0.1 / 0.9) = -log 9 (P = 0.1)
    state = steps_1_to_3(world(**ONE_UAV), STAY, 0.3)
    assert state.detection.tolist() == [[0]]
    assert state.logodds[0, 0, 0] == pytest.approx(-LOG9)


# -- step 4: the links at a given range (section 3.2.6) ---------------------------------------


@pytest.mark.parametrize(
    "comm_range, relay, links, adjacency",
    [
        # UAVs at columns 0, 1, 3 of a 1 x 4 grid: distances 1 (0-1), 2 (1-2), 3 (0-2)
        (1, "none", [(0, 1)], [(0, 1)]),
        (2, "none", [(0, 1), (1, 2)], [(0, 1), (1, 2)]),
        (2, "connected", [(0, 1), (1, 2)], [(0, 1), (1, 2), (0, 2)]),  # 0 hears 2 through 1
        (3, "none", [(0, 1), (1, 2), (0, 2)], [(0, 1), (1, 2), (0, 2)]),
    ],
)
def test_links_at_a_range(comm_range, relay, links, adjacency):
    kw = dict(grid_shape=(1, 4), n_uavs=3, n_targets=0, start=[(0, 0), (0, 1), (0, 3)],
              merge="bu", comm_range=comm_range, relay=relay, ground_station=None,
              max_cycles=10)  # fmt: skip
    core = world(**kw)

    def pairs(rows):
        want = np.zeros((3, 3), dtype=bool)
        for i, j in rows:
            want[i, j] = want[j, i] = True
        return want

    got = core.comm.links(core.tables, core.search_state, draw_losses=False)[0]
    assert np.array_equal(got, pairs(links))
    adj = core.comm.adjacency(got[None])[0]
    assert np.array_equal(adj, pairs(adjacency) | np.eye(3, dtype=bool))

    out_links = np.zeros((1, 3, 3), dtype=bool)
    out_adj = np.zeros((1, 3, 3), dtype=bool)
    stage_kernels.link_graph(
        0, core.pos, out_links, out_adj, np.zeros((1, 1, 1)), np.empty(3, dtype=np.int64),
        core.comm.topology, -1, 4, float(comm_range), 0.0, False, relay == "connected", True,
    )  # fmt: skip
    assert np.array_equal(out_links[0], pairs(links))
    assert np.array_equal(out_adj[0], adj)


# -- step 4: the merge of two maps (section 4.3) ----------------------------------------------


def merge_two(rule_code, own, other, now=6, unvisited_literal=False, receivers_all=True):
    """The compiled merge of one group: the receiver ``own = (logodds, stamp)`` and one
    neighbour ``other``, neither observed the cell ``now``."""
    buf_lo = np.array([own[0], other[0]])
    buf_st = np.array([own[1], other[1]], dtype=np.int64)
    return merge_kernels.merge_group(
        rule_code, 2, own[0], own[1], now, LOGODDS_CAP, unvisited_literal, receivers_all, 0.0,
        -np.inf, np.log(np.arange(1, 4, dtype=np.float64)), buf_lo, buf_st, np.zeros(2),
        np.empty(2),
    )  # fmt: skip


def test_belief_update_of_two_maps_takes_the_newest():
    # BU (Eq. 4.3): holder 0 (l = 0.5, stamp 3) is outdated against holder 1 (l = 1.5, stamp 5):
    # it takes 1.5 and the stamp 5; holder 1 keeps its own
    lo = np.array([[[0.5], [1.5]]])
    st = np.array([[[3], [5]]], dtype=np.int64)
    new_lo, new_st = merging.merge_belief_update(lo, st, np.ones((1, 2, 2), dtype=bool))
    assert new_lo[0, :, 0].tolist() == [1.5, 1.5] and new_st[0, :, 0].tolist() == [5, 5]
    assert merge_two(merge_kernels.RULE_BU, (0.5, 3), (1.5, 5)) == (1.5, 5)


def test_average_of_two_maps():
    # AVG (Eq. 4.4): P = 0.75 (l = log 3) and P = 0.5 (l = 0, visited: stamp 2) average to
    # P = 0.625, l = log(0.625 / 0.375) = log(5 / 3) = 0.5108; both take it and stamp 5
    lo = np.array([[[math.log(3.0)], [0.0]]])
    st = np.array([[[5], [2]]], dtype=np.int64)
    new_lo, new_st = merging.merge_average(lo, st, np.ones((1, 2, 2), dtype=bool), "ignore")
    assert new_lo[0, :, 0] == pytest.approx([math.log(5 / 3)] * 2)
    assert new_st[0, :, 0].tolist() == [5, 5]
    v, s = merge_two(merge_kernels.RULE_AVG, (math.log(3.0), 5), (0.0, 2))
    assert (v, s) == (new_lo[0, 0, 0], 5)  # bit for bit the numpy rule


# -- SDM and the sensor-log prefixes (section 4.3.4) -------------------------------------------


def test_learning_a_neighbours_log_and_sdm_from_counts():
    # two linked UAVs (p = 0.9, q = 0.1) at step 3, neither knowing the other's log. UAV 0
    # missed cell 1 at steps 1-3; UAV 1 detected cell 0 (step 1), missed it (step 2), detected
    # it (step 3). Each learns the other's three readings and its own: in cell 0 both count
    # n_pos = 2, n_neg = 1, so SDM's map there is 2 log 9 - log 9 = log 9 (repeated Eq. 4.1);
    # in cell 1 n_neg = 3: -3 log 9. Under SDM the stamps are the newest readings' step, 3.
    h, a, c = 2, 2, 2
    known = np.zeros((1, h, a), dtype=np.int64)
    log_cell = np.array([[[1, 1, 1], [0, 0, 0]]], dtype=np.int32)
    log_det = np.array([[[False, False, False], [True, False, True]]])
    cnt_pos = np.zeros((1, h, 1, c), dtype=np.int32)
    cnt_neg = np.zeros((1, h, 1, c), dtype=np.int32)
    stamps = np.zeros((1, h, c), dtype=np.int64)
    adjacency = np.ones((1, h, h), dtype=bool)
    mark = np.zeros((h, c), dtype=np.uint8)
    trig_h = np.empty(h * c, dtype=np.int64)
    trig_c = np.empty(h * c, dtype=np.int64)
    n = stage_kernels.learn_prefixes(
        0, 3, known, np.empty((h, a), dtype=np.int64), log_cell, log_det,
        np.zeros(a, dtype=np.int64), cnt_pos, cnt_neg, stamps, adjacency, True, False, mark,
        trig_h, trig_c,
    )  # fmt: skip
    assert known[0].tolist() == [[3, 3], [3, 3]]
    assert cnt_pos[0, :, 0].tolist() == [[2, 0], [2, 0]]
    assert cnt_neg[0, :, 0].tolist() == [[1, 3], [1, 3]]
    assert stamps[0].tolist() == [[3, 3], [3, 3]]
    assert n == 4 and sorted(zip(trig_h[:n], trig_c[:n], strict=True)) == [
        (0, 0),
        (0, 1),
        (1, 0),
        (1, 1),
    ]
    # the numpy twin: newest prefixes, then the windows learnt
    known_np = np.zeros((1, h, a), dtype=np.int64)
    own = known_np.copy()
    own[0, [0, 1], [0, 1]] = 3
    log = type("Log", (), {"cell": log_cell, "det": log_det})()
    pos_np, neg_np, st_np = np.zeros_like(cnt_pos), np.zeros_like(cnt_neg), np.zeros_like(stamps)
    new = sensor_log.newest_prefixes(own, adjacency)
    sensor_log.learn(log, known_np, new, np.zeros(a, dtype=np.int64), pos_np, neg_np, st_np)
    assert np.array_equal(pos_np, cnt_pos) and np.array_equal(neg_np, cnt_neg)
    assert np.array_equal(st_np, stamps)
    logodds = np.zeros((1, h, c))
    dirty, dirty_n = no_dirty()
    stage_kernels.sdm_cells(
        0, n, trig_h, trig_c, mark, cnt_pos, cnt_neg, np.array([LOG9]), np.array([-LOG9]),
        logodds, LOGODDS_CAP, a, dirty, dirty_n,
    )  # fmt: skip
    assert logodds[0, :, 0] == pytest.approx([LOG9, LOG9])
    assert logodds[0, :, 1] == pytest.approx([-3 * LOG9, -3 * LOG9])
    assert not mark.any()


# -- step 5: declarations and the reward (Eq. 3.8, 3.9) ---------------------------------------


@pytest.mark.parametrize("n_targets, finished", [(2, True), (3, False)])
def test_declare_and_reward(n_targets, finished):
    # one UAV, 1 x 3 grid, the target in cell 0; its map: l = 5 (P = 0.993) in cells 0 and 2,
    # -1 in cell 1; theta_plus = 0.99 (l = 4.595): cells 0 and 2 are declared, one target and
    # one empty cell: reward = 1 * reward_correct - 1 * penalty_false - penalty_time
    # = 10 - 4 - 0.5 = 5.5. The search ends when a holder has declared n_targets cells.
    kw = dict(grid_shape=(1, 3), n_uavs=1, n_targets=n_targets, merge="none", theta_plus=0.99,
              reward_correct=10.0, penalty_false=4.0, penalty_time=0.5, max_cycles=10)  # fmt: skip
    core = world(**kw)
    tables, state = core.tables, core.search_state
    state.targets[0] = [True, False, False]
    state.logodds[0, 0] = [5.0, -1.0, 5.0]
    state.t[:] = 4
    twin_team = state.team_declared.copy()
    rewards, terminated, truncated = reward.declare(tables, state)
    assert rewards.tolist() == [5.5]
    assert terminated.tolist() == [finished] and truncated.tolist() == [False]
    assert state.team_declared[0].tolist() == [True, False, True]

    got = stage_kernels.declare(
        0, 4, state.logodds, tables.theta_logodds, twin_team, state.targets,
        np.zeros(3, dtype=bool), tables.n_active, n_targets, False, 10, 10.0, 4.0, 0.5,
    )  # fmt: skip
    assert got == (5.5, finished, False)
    assert np.array_equal(twin_team, state.team_declared)
    # declared again at the next step: nothing new, only the time penalty
    assert reward.declare(tables, state)[0].tolist() == [-0.5]


# -- the receivers of a merge: the pair scan of the triggered merge ---------------------------


def test_triggered_cells_of_a_linked_pair():
    # two linked UAVs on 1 x 3 cells at step 5: cell 0 observed by both now (stamps 5, 5: a
    # simultaneous observation triggers), cell 1 with stamps 2 and 3 (differ: triggers), cell 2
    # with stamps 4 and 4 (equal, older than now: nothing to merge). Each triggering cell lists
    # both holders once: (0, 0), (1, 0), (0, 1), (1, 1).
    stamps = np.array([[[5, 2, 4], [5, 3, 4]]], dtype=np.int64)
    adjacency = np.ones((1, 2, 2), dtype=bool)
    mark = np.zeros((2, 3), dtype=np.uint8)
    trig_h, trig_c = np.empty(6, dtype=np.int64), np.empty(6, dtype=np.int64)
    n = stage_kernels.triggered_cells(
        0, 5, stamps, adjacency, np.array([[0, 0]]), np.zeros((1, 2, 4), dtype=np.int32),
        np.zeros((1, 2), dtype=np.int64), np.zeros(1, dtype=bool), np.zeros((1, 2, 2), dtype=bool),
        mark, trig_h, trig_c,
    )  # fmt: skip
    assert list(zip(trig_h[:n], trig_c[:n], strict=True)) == [(0, 0), (1, 0), (0, 1), (1, 1)]
    assert mark.tolist() == [[1, 1, 0], [1, 1, 0]]


# -- what a UAV sees ----------------------------------------------------------------------------


def test_observation_channels():
    # 1 x 3 grid, UAVs at cells 0 and 2, linked (r = 2), no ground station, max_cycles = 10, at
    # step 4. UAV 0's map: l = log 3 in cell 0 (P = 0.75), stamps 4, 2, 0: staleness
    # (4 - 4) / 10 = 0, (4 - 2) / 10 = 0.2, 1 (never updated). Its position channel is 1 at cell
    # 0, its teammates channel 1 at cell 2 (UAV 1's cell).
    kw = dict(grid_shape=(1, 3), n_uavs=2, n_targets=0, start=[(0, 0), (0, 2)], merge="bu",
              comm_range=2, ground_station=None, max_cycles=10)  # fmt: skip
    core = world(**kw)
    state = core.search_state
    state.t[:] = 4
    state.logodds[0, 0] = [math.log(3.0), 0.0, 0.0]
    state.stamps[0, 0] = [4, 2, 0]
    obs = views.observations(core.tables, state)[0, 0, :, 0]  # UAV 0, (5, W)
    assert obs[views.BELIEF].tolist() == pytest.approx([0.75, 0.5, 0.5])
    assert obs[views.POSITION].tolist() == [1, 0, 0]
    assert obs[views.TEAMMATES].tolist() == [0, 0, 1]
    assert obs[views.STALENESS].tolist() == pytest.approx([0.0, 0.2, 1.0])
    assert obs[views.GROUND_STATION_CELL].tolist() == [0, 0, 0]
    # the compiled twin fills the same values
    fast = np.zeros((1, 2, 5, 3), dtype=np.float32)
    fast[:, :, views.BELIEF] = views.observations(core.tables, state)[:, :, views.BELIEF, 0]
    stage_kernels.observations(fast, state.pos, state.links, state.t, state.stamps, -1,
                               core.inv_max_cycles, np.zeros((0, 0, 0)), False)  # fmt: skip
    assert np.array_equal(fast, views.observations(core.tables, state)[:, :, :, 0])
