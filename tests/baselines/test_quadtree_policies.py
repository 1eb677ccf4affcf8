"""Baselines of the observation env: Algorithm 6's choices on hand-made cases, behaviour, runner."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from baselines import available_policies, make_policy
from baselines.evaluation.runner import run_observation_episode
from baselines.evaluation.stats import summarize_observation
from baselines.policies.quadtree import QuadtreeGreedy
from uavsurv_envs.multiscale import Measurements, ObservationConfig
from uavsurv_envs.multiscale.quadtree import QuadTree

REGION = (800.0, 800.0)  # depth 3: leaves of 200 m, depth-2 nodes of 400 m


class StubEnv:
    """Exposes only the documented accessors a policy may read, with hand-made measurements."""

    def __init__(self, positions, nodes, alpha=0.5, depth=3):
        self.config = ObservationConfig.create(
            region_size=REGION, depth=depth, n_uavs=len(nodes), n_targets=len(positions),
            alpha=alpha,
        )  # fmt: skip
        self.tree = QuadTree(depth, REGION)
        self.possible_agents = [f"uav_{i}" for i in range(len(nodes))]
        self.positions = np.asarray(positions, dtype=float)
        self.nodes = nodes

    def measurements(self, agent=None):
        return Measurements(self.positions.copy(), np.zeros(len(self.positions), dtype=np.int64), 0)

    def infos(self):
        return {a: {"node": n} for a, n in zip(self.possible_agents, self.nodes, strict=True)}


def greedy_moves(positions, nodes, alpha=0.5, name="quadtree-greedy"):
    env = StubEnv(positions, nodes, alpha)
    policy = make_policy(name)
    policy.reset(env, seed=0)
    infos = env.infos()
    return policy.act(dict.fromkeys(env.possible_agents), infos), policy


def test_names_registered():
    names = available_policies()
    for name in ("quadtree-greedy", "quadtree-greedy-marginal", "static-root", "quadtree-random"):
        assert name in names


def test_values_follow_eq_6_3():
    # Targets in the NW quarter (2 of them) and the SE leaf (3, 3, 3).
    acts, policy = greedy_moves([[50, 50], [250, 150], [750, 750]], [(1, 0, 0)], alpha=0.25)
    tree = policy.tree
    b = policy.target_counts(policy.estimate(np.array([0])))
    assert b[0] == 3 and b[tree.index(2, 0, 0)] == 2 and b[tree.index(2, 1, 1)] == 1
    assert b[tree.index(3, 0, 0)] == 1 and b[tree.index(3, 0, 1)] == 1 and b.sum() == 9
    # v_root = 0.25*3 + 0.75*3/4 = 1.3125 beats v_NW = 0.25*2 + 0.75*2/2 = 1.25: stay; after
    # the assignment the root's value is divided by 1 + A_k = 2.
    assert acts == {"uav_0": 4}
    assert policy.values[0] == pytest.approx(1.3125 / 2)
    assert policy.values[tree.index(2, 0, 0)] == pytest.approx(1.25)


# The first maximum of v over temp = [w1..w4, w, w1-..w8-, w0] (Alg. 6 lines 25-26): children
# NW, NE, SE, SW, the node, the neighbours anti-clockwise from the east, the parent.
TIES = {
    # One target in the NE and one in the SW quarter: equal v for two children -> NE (1).
    "children NE before SW": ([[600, 100], [100, 600]], (1, 0, 0), 0.0, 1),
    # SE and SW tie -> SE (2) comes before SW (3) in w1..w4.
    "children SE before SW": ([[600, 600], [100, 600]], (1, 0, 0), 0.0, 2),
    # alpha = 1: v ignores resolution; a single target seen from the node and from its child
    # gives equal v, and the child wins (deeper first): NE of (2, 0, 0) is the leaf (3, 0, 1).
    "deeper first": ([[250, 50]], (2, 0, 0), 1.0, 1),
    # From a leaf, a target both in the current node's parent and in the E neighbour: the
    # same-level E neighbour beats the parent.
    "neighbour before parent": ([[250, 50]], (3, 0, 0), 1.0, 5),
    # Leaf (3, 1, 1): targets in the N (3, 0, 1) and W (3, 1, 0) neighbours -> N (7) first.
    "neighbours N before W": ([[300, 100], [100, 300]], (3, 1, 1), 0.0, 7),
    # S (3, 2, 1) and SE (3, 2, 2): S is move 11, SE 12 -> S.
    "neighbours S before SE": ([[300, 500], [500, 500]], (3, 1, 1), 0.0, 11),
}


@pytest.mark.parametrize(("positions", "node", "alpha", "move"), TIES.values(), ids=list(TIES))
def test_ties_go_to_the_first_in_temp_order(positions, node, alpha, move):
    acts, _ = greedy_moves(positions, [node], alpha=alpha)
    assert acts == {"uav_0": move}


def test_a_k_spreads_uavs():
    # Two UAVs at the root, one target in the NW leaf: U1 dives to NW (2, 0, 0); for U2 that
    # node is worth half, the root (same target, lower resolution, nobody assigned) more.
    acts, _ = greedy_moves([[50, 50]], [(1, 0, 0), (1, 0, 0)], alpha=1.0)
    assert acts == {"uav_0": 0, "uav_1": 4}


def test_marginal_variant_ignores_covered_targets():
    # Both UAVs at (2, 0, 0), targets in leaf (3, 0, 0) and far south-east. U1: parent (both
    # targets, 2*0.5 + 2*0.5/4 = 1.25) beats child NW (1.0). U2: both covered at s = 1/4, so
    # the root adds 0, the child NW adds 0.5*(1 - 1/4) = 0.375, staying 0.5*(1/2 - 1/4).
    acts, _ = greedy_moves([[50, 50], [700, 700]], [(2, 0, 0), (2, 0, 0)], alpha=0.5,
                           name="quadtree-greedy-marginal")  # fmt: skip
    assert acts == {"uav_0": 13, "uav_1": 0}
    # Three targets in one leaf: once U1 is on it, U2 adds nothing anywhere and, on the
    # all-zero tie, takes the first move of the priority order.
    acts, _ = greedy_moves([[50, 50], [60, 60], [70, 70]], [(2, 0, 0), (2, 0, 0)], alpha=0.5,
                           name="quadtree-greedy-marginal")  # fmt: skip
    assert acts == {"uav_0": 0, "uav_1": 0}


def test_never_seen_target_is_placed_outside_every_fov():
    env = StubEnv([[50, 50]], [(2, 0, 0)])
    env.measurements = lambda agent=None: Measurements(
        np.full((1, 2), np.nan), np.full(1, -1, dtype=np.int64), 0
    )
    policy = QuadtreeGreedy()
    policy.reset(env, seed=1)
    for _ in range(20):
        pos = policy.estimate(np.array([env.tree.index(2, 0, 0)]))
        assert not (pos[0, 0] < 400 and pos[0, 1] < 400)
        assert (pos >= 0).all() and (pos <= 800).all()


@pytest.mark.parametrize("name", ["quadtree-greedy", "quadtree-greedy-marginal"])
def test_greedy_beats_random(name):
    kwargs = {"max_cycles": 150, "alpha": 0.5}
    greedy = [run_observation_episode(make_policy(name), kwargs, s)["g"] for s in range(2)]
    rand = [
        run_observation_episode(make_policy("quadtree-random"), kwargs, s)["g"] for s in range(2)
    ]
    assert min(greedy) > max(rand) + 0.2


def test_static_root_needs_root_start():
    row = run_observation_episode(make_policy("static-root"), {"max_cycles": 20, "alpha": 1.0}, 0)
    assert row["g"] == 1.0 and row["upsilon"] == 1.0 and row["psi"] == 1 / 16
    assert row["cost"] == 4 * 3 * 20 and row["obs_depth_1"] == 8 * 20
    with pytest.raises(ValueError, match="start"):
        run_observation_episode(make_policy("static-root"), {"start": "random_leaves"}, 0)


def test_runner_rows_are_reproducible_and_summary():
    kwargs = {"max_cycles": 40, "start": "random_leaves"}
    rows = [run_observation_episode(make_policy("quadtree-greedy"), kwargs, s, record_rewards=True)
            for s in (3, 4, 5)]  # fmt: skip
    again = run_observation_episode(make_policy("quadtree-greedy"), kwargs, 3, record_rewards=True)
    assert rows[0] == again
    assert len(rows[0]["g_t"]) == 40 and np.mean(rows[0]["g_t"]) == pytest.approx(rows[0]["g"])
    for key in ("seed", "g", "upsilon", "psi", "cost", "obs_depth_1", "obs_depth_5"):
        assert key in rows[0]
    summary = summarize_observation(rows)
    assert summary["runs"] == 3
    assert summary["g"] == pytest.approx(np.mean([r["g"] for r in rows]))
    sd = np.std([r["g"] for r in rows], ddof=1)
    assert summary["g_ci"] == pytest.approx(4.3026527 * sd / math.sqrt(3))
    for key in ("upsilon", "psi", "cost", "upsilon_ci", "psi_ci", "cost_ci", "obs_depth_3"):
        assert key in summary
    assert math.isnan(summarize_observation(rows[:1])["g_ci"])


def test_invalid_policy_args():
    with pytest.raises(ValueError, match="q_bar"):
        make_policy("quadtree-greedy", q_bar=-1.0)
    with pytest.raises(ValueError):
        make_policy("quadtree-greedy", q=1.0)


def test_policy_does_not_touch_private_state():
    # The policy's view of the env: only the documented accessors are needed (StubEnv above).
    env = SimpleNamespace()
    with pytest.raises(AttributeError):
        make_policy("quadtree-greedy").reset(env, seed=0)
