"""The merging rules of section 4.3 on hand-made maps (one episode, a few holders, few cells)."""

import numpy as np
import pytest

from uavsurv_envs._core import merging, records
from uavsurv_envs._core.occupancy import logodds_from_prob, prob_from_logodds


def maps(probs, stamps):
    """Holders x cells -> (1, H, C) log-odds and stamps."""
    return logodds_from_prob(np.array([probs], dtype=float)), np.array([stamps], dtype=np.int64)


def full(h):
    return np.ones((1, h, h), dtype=bool)


def probs(lo):
    return prob_from_logodds(lo)[0]


def test_belief_update_takes_newest_and_breaks_ties_by_index():
    # one cell; holder stamps 3, 5, 5 -> everyone takes holder 1's value (first of the newest)
    lo, st = maps([[0.2], [0.7], [0.9]], [[3], [5], [5]])
    new_lo, new_st = merging.merge_belief_update(lo, st, full(3))
    assert probs(new_lo)[:, 0] == pytest.approx([0.7, 0.7, 0.7])
    assert new_st[0, :, 0].tolist() == [5, 5, 5]


def test_belief_update_respects_neighbour_sets():
    lo, st = maps([[0.2], [0.7], [0.9]], [[3], [5], [6]])
    adj = np.eye(3, dtype=bool)[None].copy()
    adj[0, 0, 1] = adj[0, 1, 0] = True  # 0-1 linked, 2 alone
    new_lo, new_st = merging.merge_belief_update(lo, st, adj)
    assert probs(new_lo)[:, 0] == pytest.approx([0.7, 0.7, 0.9])
    assert new_st[0, :, 0].tolist() == [5, 5, 6]


def test_average_ignore_unvisited_and_distinct_values():
    # holder 0 never visited the cell; 1 and 2 hold 0.8 (a shared copy, same stamp); 3 holds 0.6
    lo, st = maps([[0.5], [0.8], [0.8], [0.6]], [[0], [2], [2], [3]])
    new_lo, new_st = merging.merge_average(lo, st, full(4), "ignore")
    # distinct informed values {0.8, 0.6} -> 0.7 for everyone
    assert probs(new_lo)[:, 0] == pytest.approx([0.7] * 4)
    assert new_st[0, :, 0].tolist() == [3] * 4


def test_average_literal_eq_4_4():
    # n = 2 and own P = 0.5 -> take the other value; otherwise the mean of the distinct values
    lo, st = maps([[0.5], [0.8]], [[0], [2]])
    new_lo, _ = merging.merge_average(lo, st, full(2), "literal")
    assert probs(new_lo)[:, 0] == pytest.approx([0.8, 0.65])
    lo, st = maps([[0.5], [0.8], [0.6]], [[0], [2], [1]])
    new_lo, _ = merging.merge_average(lo, st, full(3), "literal")
    assert probs(new_lo)[:, 0] == pytest.approx([(0.5 + 0.8 + 0.6) / 3] * 3)


def test_untouched_cells_keep_exact_values():
    # cell 0: all equal (untouched); cell 1: differs
    lo, st = maps([[0.3, 0.5], [0.3, 0.9]], [[4, 0], [4, 2]])
    for new_lo, _ in (
        merging.merge_average(lo, st, full(2)),
        merging.merge_wiog(lo, st, full(2), 0.7),
        merging.merge_belief_update(lo, st, full(2)),
    ):
        assert np.array_equal(new_lo[0, :, 0], lo[0, :, 0])


def test_plain_iog_gets_stuck_as_in_table_4_1():
    # p = 0.9, q = 0.1. t1: UAV 1 has a false alarm (P = 0.9), UAV 2 has no observation.
    p, q = 0.9, 0.1
    lo, st = maps([[0.9], [0.5]], [[1], [0]])
    lo, st = merging.merge_wiog(lo, st, full(2), weight=0.0)
    assert probs(lo)[:, 0] == pytest.approx([0.9, 0.9])
    # t2: UAV 2 observes a true negative: 0.1*0.9 / (0.1*0.9 + 0.9*0.1) = 0.5
    p2 = (1 - p) * 0.9 / ((1 - p) * 0.9 + (1 - q) * 0.1)
    assert p2 == pytest.approx(0.5)
    lo[0, 1, 0] = logodds_from_prob(p2)
    st[0, 1, 0] = 2
    lo, st = merging.merge_wiog(lo, st, full(2), weight=0.0)
    # odds 9 * 1 = 9 -> 0.9 again: stuck, as the thesis shows
    assert probs(lo)[:, 0] == pytest.approx([0.9, 0.9])


def test_wiog_weighted_rule_moves_away_from_iog():
    # values 0.9 and 0.5 (both informed): avg 0.7, iog 0.9 -> 0.7*0.7 + 0.3*0.9 = 0.76
    lo, st = maps([[0.9], [0.5]], [[1], [2]])
    new_lo, new_st = merging.merge_wiog(lo, st, full(2), weight=0.7)
    assert probs(new_lo)[:, 0] == pytest.approx([0.76, 0.76])
    assert new_st[0, :, 0].tolist() == [2, 2]
    # w = 1 is the plain average of the distinct values
    new_lo, _ = merging.merge_wiog(lo, st, full(2), weight=1.0)
    assert probs(new_lo)[:, 0] == pytest.approx([0.7, 0.7])


def test_average_keeps_precision_near_one():
    lo = np.array([[[30.0], [31.0]]])  # P = 1 - 9e-14 and 1 - 3e-14
    st = np.array([[[1], [2]]])
    new_lo, _ = merging.merge_average(lo, st, full(2))
    expected = np.log(
        (1 - (np.exp(-30) / (1 + np.exp(-30)) + np.exp(-31) / (1 + np.exp(-31))) / 2)
        / ((np.exp(-30) / (1 + np.exp(-30)) + np.exp(-31) / (1 + np.exp(-31))) / 2)
    )
    assert new_lo[0, 0, 0] == pytest.approx(expected, rel=1e-9)
    assert np.isfinite(new_lo).all()


def test_records_are_never_counted_twice_across_hops():
    # 3 holders in a chain 0-1-2, each also an originating UAV (A = 3), 1 cell, 1 sensor class
    h, a, c = 3, 3, 1
    log = records.ObservationLog(1, a, capacity=2)
    known = np.zeros((1, h, a), dtype=np.int64)
    pos = np.zeros((1, h, 1, c), dtype=np.int32)
    neg = np.zeros((1, h, 1, c), dtype=np.int32)
    stamps = np.zeros((1, h, c), dtype=np.int64)
    cls = np.zeros(a, dtype=np.int64)
    chain = np.eye(h, dtype=bool)[None].copy()
    chain[0, 0, 1] = chain[0, 1, 0] = chain[0, 1, 2] = chain[0, 2, 1] = True

    def step(t, detections):
        nonlocal known
        log.record(np.array([t]), np.zeros((1, a), dtype=np.int64), np.array([detections]))
        new = known.copy()
        new[0, 0, 0] = t  # only UAV 0 observes; the others' logs stay unknown (they hover)
        new = records.newest_prefixes(new, chain)
        records.learn(log, known, new, cls, pos, neg, stamps)
        known = new

    step(1, [True, False, False])
    step(2, [True, False, False])
    # after two hops holder 2 knows UAV 0's first observation only; holder 1 both
    assert pos[0, :, 0, 0].tolist() == [2, 2, 1]
    assert stamps[0, :, 0].tolist() == [2, 2, 1]
    for t in (3, 4, 5):  # UAV 0 keeps observing negatively; repeated meetings add nothing twice
        step(t, [False, False, False])
    assert pos[0, :, 0, 0].tolist() == [2, 2, 2]
    assert neg[0, :, 0, 0].tolist() == [3, 3, 2]
    # the log grew past its initial capacity of 2 steps
    assert log.cell.shape[2] >= 5


@pytest.mark.parametrize("rule", ["bu", "avg", "avg_literal", "wiog"])
def test_complete_graph_fast_path_equals_general_path(rule):
    rng = np.random.default_rng(0)
    n, h, c = 3, 5, 40
    for _ in range(10):
        # repeated values (shared copies) and unvisited cells, as in real maps
        lo = rng.choice([0.0, 0.4, -1.2, 2.2, 3.1], size=(n, h, c))
        st = rng.integers(0, 4, size=(n, h, c))
        st[lo == 0.0] = 0
        part = np.array([True, True, True, False, True])  # holder 3 does not communicate
        adj = np.broadcast_to(np.eye(h, dtype=bool) | np.outer(part, part), (n, h, h)).copy()
        if rule == "bu":
            general = merging.merge_belief_update(lo, st, adj)
            fast = merging.merge_belief_update(lo, st, adj, full=part)
        elif rule == "wiog":
            general = merging.merge_wiog(lo, st, adj, 0.7)
            fast = merging.merge_wiog(lo, st, adj, 0.7, full=part)
        else:
            mode = "literal" if rule == "avg_literal" else "ignore"
            general = merging.merge_average(lo, st, adj, mode)
            fast = merging.merge_average(lo, st, adj, mode, full=part)
        assert np.array_equal(general[0], fast[0]) and np.array_equal(general[1], fast[1])
        assert np.array_equal(fast[0][:, 3], lo[:, 3])  # the silent holder is untouched
