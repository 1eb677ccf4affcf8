"""The merging rules of section 4.3 on hand-made maps (one episode, a few holders, few cells)."""

import numpy as np
import pytest

from uavsurv_envs.search import merging, sensor_log
from uavsurv_envs.search.occupancy import logodds_from_prob, prob_from_logodds


def maps(probs, stamps):
    """Holders x cells -> (1, H, C) log-odds and stamps."""
    return logodds_from_prob(np.array([probs], dtype=float)), np.array([stamps], dtype=np.int64)


def full(h):
    return np.ones((1, h, h), dtype=bool)


def probs(lo):
    return prob_from_logodds(lo)[0]


def test_belief_update_outdated_holders_take_the_newest_value():
    # one cell; holder stamps 3, 5, 5: only holder 0 is outdated (section 4.3.1) and takes the
    # value of the first of the newest; holders 1 and 2 keep theirs (Eq. 4.3)
    lo, st = maps([[0.2], [0.7], [0.9]], [[3], [5], [5]])
    new_lo, new_st = merging.merge_belief_update(lo, st, full(3), now=np.array([6]))
    assert probs(new_lo)[:, 0] == pytest.approx([0.7, 0.7, 0.9])
    assert new_st[0, :, 0].tolist() == [5, 5, 5]


def test_belief_update_respects_neighbour_sets():
    lo, st = maps([[0.2], [0.7], [0.9]], [[3], [5], [6]])
    adj = np.eye(3, dtype=bool)[None].copy()
    adj[0, 0, 1] = adj[0, 1, 0] = True  # 0-1 linked, 2 alone
    new_lo, new_st = merging.merge_belief_update(lo, st, adj)
    assert probs(new_lo)[:, 0] == pytest.approx([0.7, 0.7, 0.9])
    assert new_st[0, :, 0].tolist() == [5, 5, 6]


P, Q = 0.9, 0.2
L_POS, L_NEG = np.log(P / Q), np.log((1 - P) / (1 - Q))


def test_simultaneous_observations_are_fused_once():
    # Step 5: holders 1 and 2 both observe the cell (stamps 5 = now). Holder 1 had P = 0.5 and
    # sees a positive: P = 0.9 / (0.9 + 0.2) = 9/11; holder 2 had P = 0.6 and sees a negative:
    # 0.1 * 0.6 / (0.1 * 0.6 + 0.8 * 0.4) = 3/19. Fused: holder 1's value and holder 2's
    # observation, odds 4.5 * 0.125 = 0.5625, P = 0.36; everyone takes it (holder 0 is outdated).
    lo, st = maps([[0.2], [9 / 11], [3 / 19]], [[3], [5], [5]])
    fresh = np.array([[[0.0], [L_POS], [L_NEG]]])
    kw = {"now": np.array([5]), "fresh_llr": fresh}
    new_lo, new_st = merging.merge_belief_update(lo, st, full(3), **kw)
    assert probs(new_lo)[:, 0] == pytest.approx([0.36, 0.36, 0.36])
    assert new_st[0, :, 0].tolist() == [5, 5, 5]
    # AVG: the fused 0.36 is one member of P beside holder 0's 0.2, mean 0.28: "all" holders
    # take it; with "outdated" only holder 0, the two observers take the fused value
    new_lo, new_st = merging.merge_average(lo, st, full(3), **kw)
    assert probs(new_lo)[:, 0] == pytest.approx([0.28, 0.28, 0.28])
    assert new_st[0, :, 0].tolist() == [5, 5, 5]
    new_lo, _ = merging.merge_average(lo, st, full(3), receivers="outdated", **kw)
    assert probs(new_lo)[:, 0] == pytest.approx([0.28, 0.36, 0.36])
    # Two observers alone (same stamp, no one else) still fuse: nothing is dropped.
    lo2, st2 = maps([[9 / 11], [3 / 19]], [[5], [5]])
    new_lo, _ = merging.merge_belief_update(
        lo2, st2, full(2), now=np.array([5]), fresh_llr=fresh[:, 1:]
    )
    assert probs(new_lo)[:, 0] == pytest.approx([0.36, 0.36])


def chain(h):
    adj = np.eye(h, dtype=bool)[None].copy()
    for i in range(h - 1):
        adj[0, i, i + 1] = adj[0, i + 1, i] = True
    return adj


def test_equal_stamps_are_never_merged_again():
    # Issue #9's chain: UAVs 0-1-2 linked in a chain, one cell, all stamps 5, P = (0.6, 0.8, 0.7).
    # Merging on differing *values* fused the same information again every step (WIOG reached
    # 0.9912 >= theta+ after 11 steps); with the thesis's stamp rule nothing changes.
    lo, st = maps([[0.6], [0.8], [0.7]], [[5], [5], [5]])
    for now in range(6, 30):
        for receivers in merging.RECEIVER_RULES:
            lo2, st2 = merging.merge_wiog(
                lo, st, chain(3), 0.7, receivers=receivers, now=np.array([now])
            )
            assert np.array_equal(lo2, lo) and np.array_equal(st2, st)
        lo, st = merging.merge_wiog(lo, st, chain(3), 0.7, now=np.array([now]))
    assert probs(lo)[:, 0] == pytest.approx([0.6, 0.8, 0.7])


def test_wiog_chain_with_different_stamps_by_hand():
    # Chain 0-1-2, stamps (5, 3, 4), P = (0.6, 0.8, 0.7), w = 0.7.
    # holder 0 sees {0.6, 0.8}: avg 0.7, IOG odds 1.5 * 4 = 6 -> 6/7; 0.7 * 0.7 + 0.3 * 6/7
    # holder 1 sees {0.6, 0.8, 0.7}: avg 0.7, odds 1.5 * 4 * 7/3 = 14 -> 14/15
    # holder 2 sees {0.8, 0.7}: avg 0.75, odds 4 * 7/3 = 28/3 -> 28/31
    lo, st = maps([[0.6], [0.8], [0.7]], [[5], [3], [4]])
    new_lo, new_st = merging.merge_wiog(lo, st, chain(3), 0.7, now=np.array([6]))
    expected = [0.49 + 0.3 * 6 / 7, 0.49 + 0.3 * 14 / 15, 0.525 + 0.3 * 28 / 31]
    assert probs(new_lo)[:, 0] == pytest.approx(expected)
    assert new_st[0, :, 0].tolist() == [5, 5, 4]
    # "outdated": holder 0 (stamp 5 beside 3) and holder 2 (4 beside 3) hold the newest stamp
    # of their neighbourhoods and keep their values; only holder 1 merges, as above
    new_lo, new_st = merging.merge_wiog(
        lo, st, chain(3), 0.7, receivers="outdated", now=np.array([6])
    )
    assert probs(new_lo)[:, 0] == pytest.approx([0.6, expected[1], 0.7])
    assert new_st[0, :, 0].tolist() == [5, 5, 4]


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
    # cell 0: same stamps (untouched, even though the values differ); cell 1: stamps differ
    lo, st = maps([[0.3, 0.5], [0.4, 0.9]], [[4, 0], [4, 2]])
    for new_lo, _ in (
        merging.merge_average(lo, st, full(2)),
        merging.merge_wiog(lo, st, full(2), 0.7),
        merging.merge_belief_update(lo, st, full(2)),
    ):
        assert np.array_equal(new_lo[0, :, 0], lo[0, :, 0])
        assert not np.array_equal(new_lo[0, :, 1], lo[0, :, 1])


def test_plain_iog_gets_stuck_as_in_table_4_1():
    # p = 0.9, q = 0.1. t1: UAV 1 has a false alarm (P = 0.9), UAV 2 has no observation.
    p, q = 0.9, 0.1
    lo, st = maps([[0.9], [0.5]], [[1], [0]])
    lo, st = merging.merge_wiog(lo, st, full(2), weight=0.0, now=np.array([1]))
    assert probs(lo)[:, 0] == pytest.approx([0.9, 0.9])
    # t2: UAV 2 observes a true negative: 0.1*0.9 / (0.1*0.9 + 0.9*0.1) = 0.5
    p2 = (1 - p) * 0.9 / ((1 - p) * 0.9 + (1 - q) * 0.1)
    assert p2 == pytest.approx(0.5)
    lo[0, 1, 0] = logodds_from_prob(p2)
    st[0, 1, 0] = 2
    lo, st = merging.merge_wiog(lo, st, full(2), weight=0.0, now=np.array([2]))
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
    log = sensor_log.SensorLog(1, a, capacity=2)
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
        new = sensor_log.newest_prefixes(new, chain)
        sensor_log.learn(log, known, new, cls, pos, neg, stamps)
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
@pytest.mark.parametrize("receivers", merging.RECEIVER_RULES)
def test_complete_graph_fast_path_equals_general_path(rule, receivers):
    rng = np.random.default_rng(0)
    n, h, c = 3, 5, 40
    for _ in range(10):
        # repeated values (shared copies), unvisited cells and this step's observations (stamp 4)
        lo = rng.choice([0.0, 0.4, -1.2, 2.2, 3.1], size=(n, h, c))
        st = rng.integers(0, 5, size=(n, h, c))
        st[lo == 0.0] = 0
        fresh = rng.choice([L_POS, L_NEG], size=(n, h, c))
        now = np.full(n, 4)
        part = np.array([True, True, True, False, True])  # holder 3 does not communicate
        adj = np.broadcast_to(np.eye(h, dtype=bool) | np.outer(part, part), (n, h, h)).copy()
        kw = {"now": now, "fresh_llr": fresh}
        if rule == "bu":
            general = merging.merge_belief_update(lo, st, adj, **kw)
            fast = merging.merge_belief_update(lo, st, adj, full=part, **kw)
        else:
            kw["receivers"] = receivers
            if rule == "wiog":
                general = merging.merge_wiog(lo, st, adj, 0.7, **kw)
                fast = merging.merge_wiog(lo, st, adj, 0.7, full=part, **kw)
            else:
                mode = "literal" if rule == "avg_literal" else "ignore"
                general = merging.merge_average(lo, st, adj, mode, **kw)
                fast = merging.merge_average(lo, st, adj, mode, full=part, **kw)
        assert np.array_equal(general[0], fast[0]) and np.array_equal(general[1], fast[1])
        assert np.array_equal(fast[0][:, 3], lo[:, 3])  # the silent holder is untouched
        # any selection of columns merges bit for bit like the whole map
        cols = rng.choice(c, size=7, replace=False)
        kw_cols = {**kw, "fresh_llr": fresh[:, :, cols]}
        if rule == "bu":
            part_cols = merging.merge_belief_update(lo[:, :, cols], st[:, :, cols], adj, **kw_cols)
        elif rule == "wiog":
            part_cols = merging.merge_wiog(lo[:, :, cols], st[:, :, cols], adj, 0.7, **kw_cols)
        else:
            part_cols = merging.merge_average(lo[:, :, cols], st[:, :, cols], adj, mode, **kw_cols)
        assert np.array_equal(part_cols[0], general[0][:, :, cols])
