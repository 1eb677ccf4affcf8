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
    # The chain of docs/reproduction.md: UAVs 0-1-2 linked in a chain, one cell, all stamps 5,
    # P = (0.6, 0.8, 0.7).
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


def _rule(**kwargs):
    """The merge rule of an env built with ``kwargs`` and every other argument at its
    default."""
    from uavsurv_envs.search import SearchConfig

    cfg = SearchConfig.create(**kwargs)
    return merging.rule_for(cfg.merge, cfg.wiog_weight, cfg.avg_unvisited, cfg.merge_receivers,
                            cfg.merge_simultaneous)  # fmt: skip


def test_the_default_average_is_eq_4_4_as_printed():
    """Eq. 4.4: P_i = P_u if n = 2 and P_i = 0.5, else (1/n)(P_i + sum of the others), n the
    number of distinct values (section 4.3.2); hand-computed, through the env's default rule."""
    from uavsurv_envs.search import SearchConfig

    assert SearchConfig.create().avg_unvisited == "literal"
    rule = _rule(merge="avg")
    assert isinstance(rule, merging.Average) and rule.unvisited == "literal"

    def merged(p, stamps):
        lo, st = maps(p, stamps)
        return probs(rule.dense(lo, st, full(len(p)), None, np.array([9]), np.zeros(lo.shape))[0])

    # the special case: holder 0 has P = 0.5 and sees n = 2 values -> it takes 0.8; holder 1
    # (P = 0.8, not 0.5) averages: (0.8 + 0.5) / 2 = 0.65
    assert merged([[0.5], [0.8]], [[0], [2]])[:, 0] == pytest.approx([0.8, 0.65])
    # shared copies count once: distinct {0.5, 0.8}, n = 2 -> 0.8 for the unvisited holder,
    # 0.65 for both holders of 0.8
    assert merged([[0.5], [0.8], [0.8]], [[0], [2], [2]])[:, 0] == pytest.approx([0.8, 0.65, 0.65])
    # n = 3: the mean of all three, the unvisited 0.5 included: (0.5 + 0.8 + 0.6) / 3
    assert merged([[0.5], [0.8], [0.6]], [[0], [2], [1]])[:, 0] == pytest.approx([1.9 / 3] * 3)
    # n = 2 without a 0.5: the mean (0.3 + 0.8) / 2 = 0.55 for both
    assert merged([[0.3], [0.8]], [[1], [2]])[:, 0] == pytest.approx([0.55, 0.55])
    # the option "ignore" is not the printed equation: the 0.5 is left out for everyone
    lo, st = maps([[0.5], [0.8]], [[0], [2]])
    ignore = _rule(merge="avg", avg_unvisited="ignore")
    new_lo, _ = ignore.dense(lo, st, full(2), None, np.array([9]), np.zeros(lo.shape))
    assert probs(new_lo)[:, 0] == pytest.approx([0.8, 0.8])


def test_the_default_wiog_mean_is_eq_4_9():
    """Eq. 4.8-4.9: the mean of WIOG has no special case. Holders P = (0.5, 0.8): mean 0.65,
    IOG odds 1 * 4 = 4 -> 0.8 (Eq. 4.5-4.7); w = 0.7: 0.7 * 0.65 + 0.3 * 0.8 = 0.695 for both."""
    rule = _rule(merge="wiog")
    lo, st = maps([[0.5], [0.8]], [[0], [2]])
    new_lo, _ = rule.dense(lo, st, full(2), None, np.array([9]), np.zeros(lo.shape))
    assert probs(new_lo)[:, 0] == pytest.approx([0.695, 0.695])
    # "ignore": the 0.5 left out, mean 0.8 and IOG 0.8 -> 0.8
    new_lo, _ = _rule(merge="wiog", avg_unvisited="ignore").dense(
        lo, st, full(2), None, np.array([9]), np.zeros(lo.shape)
    )
    assert probs(new_lo)[:, 0] == pytest.approx([0.8, 0.8])


def test_simultaneous_observations_lowest_index_reading():
    """``merge_simultaneous="lowest_index"``: Eq. 4.3's set of newest values resolved by the
    lowest index, nothing fused, equal stamps never merged. The example of
    test_simultaneous_observations_are_fused_once: holders 1 and 2 observed at step 5."""
    assert _rule().simultaneous == "fuse"  # the default
    lo, st = maps([[0.2], [9 / 11], [3 / 19]], [[3], [5], [5]])
    fresh = np.array([[[0.0], [L_POS], [L_NEG]]])
    now = np.array([5])
    # BU: holder 0 is outdated and takes the lowest-index newest value, 9/11; the observers
    # hold the newest stamp and keep their own values
    bu = merging.BeliefUpdate("lowest_index")
    new_lo, new_st = bu.dense(lo, st, full(3), None, now, fresh)
    assert probs(new_lo)[:, 0] == pytest.approx([9 / 11, 9 / 11, 3 / 19])
    assert new_st[0, :, 0].tolist() == [5, 5, 5]
    # AVG: the two observations are two distinct values of P: (0.2 + 9/11 + 3/19) / 3 for every
    # holder ("all"); only holder 0 with "outdated"
    mean = (0.2 + 9 / 11 + 3 / 19) / 3
    avg = merging.Average(receivers="all", simultaneous="lowest_index")
    assert probs(avg.dense(lo, st, full(3), None, now, fresh)[0])[:, 0] == pytest.approx([mean] * 3)
    avg = merging.Average(receivers="outdated", simultaneous="lowest_index")
    assert probs(avg.dense(lo, st, full(3), None, now, fresh)[0])[:, 0] == pytest.approx(
        [mean, 9 / 11, 3 / 19]
    )
    # two observers alone: equal stamps, no merge at all
    lo2, st2 = maps([[9 / 11], [3 / 19]], [[5], [5]])
    new_lo, _ = bu.dense(lo2, st2, full(2), None, now, fresh[:, 1:])
    assert probs(new_lo)[:, 0] == pytest.approx([9 / 11, 3 / 19])
    # the neighbour-list path agrees with the dense one
    for rule in (bu, merging.Average(simultaneous="lowest_index"),
                 merging.WeightedIOG(0.7, simultaneous="lowest_index")):  # fmt: skip
        groups = merging.Groups(
            starts=np.array([0, 3, 6]), group=np.repeat(np.arange(3), 3),
            sender=np.tile(np.arange(3), 3), logodds=np.tile(lo[0, :, 0], 3),
            stamps=np.tile(st[0, :, 0], 3), fresh_llr=np.tile(fresh[0, :, 0], 3),
            own_logodds=lo[0, :, 0], own_stamps=st[0, :, 0], now=np.full(3, 5),
        )  # fmt: skip
        g_lo, g_st = rule.groups(groups)
        d_lo, d_st = rule.dense(lo, st, full(3), None, now, fresh)
        assert np.array_equal(g_lo, d_lo[0, :, 0]) and np.array_equal(g_st, d_st[0, :, 0])
    with pytest.raises(ValueError, match="simultaneous"):
        merging.BeliefUpdate("first")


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


def test_one_merge_rule_registry():
    """The config's choices, rule_for and the compiled step's codes come from MERGE_RULES."""
    from uavsurv_envs.search import config, kernels
    from uavsurv_envs.search.merging import MERGE_CODES, MERGE_RULES, rule_for

    assert config.MERGES == tuple(MERGE_RULES) == ("none", "bu", "avg", "wiog", "sdm")
    assert kernels.RULE_CODES == MERGE_CODES == {"none": 0, "bu": 1, "avg": 2, "wiog": 3, "sdm": 4}
    assert (kernels.RULE_NONE, kernels.RULE_BU, kernels.RULE_AVG, kernels.RULE_WIOG,
            kernels.RULE_SDM) == (0, 1, 2, 3, 4)  # fmt: skip
    for name, cls in MERGE_RULES.items():
        rule = rule_for(name, 0.3, "ignore", "outdated", "lowest_index")
        assert (rule is None) if cls is None else (type(rule) is cls and rule.name == name)
    wiog = rule_for("wiog", 0.3, "ignore", "outdated", "lowest_index")
    assert (wiog.weight, wiog.unvisited, wiog.receivers, wiog.simultaneous) == (
        0.3, "ignore", "outdated", "lowest_index")  # fmt: skip
    assert rule_for("sdm", 0.3, "ignore", "outdated", "lowest_index").fuse_simultaneous
    with pytest.raises(ValueError, match=r"merge must be one of \('none', 'bu'"):
        rule_for("iog", 0.3, "ignore", "outdated")
