"""How much g any policy could add to the marginal-gain planner (goal 3 of docs/training.md).

Plays ``quadtree-greedy-marginal`` on the observation env of goal 3 and, at every step, also
computes the best team reward any placement of the A UAVs could have had at that step: the
maximum of Eq. 6.4's ``g_t`` (``α`` times the share of targets in some FOV plus ``1 − α`` times
the mean over targets of the best resolution observing them) over every tuple of nodes of the
tree, for the true target positions of that step (``state()``). No policy's ``g_t`` can exceed
it, so its mean bounds the g of any policy from above, travel ignored. The reward's formula is
checked first: at the planner's own nodes it must give the env's reward, step for step.

    python -m benchmarks.goal3_headroom --episodes 20
"""

from __future__ import annotations

import itertools

import numpy as np

from benchmarks import common


def step_values(tree, alpha: float, xy: np.ndarray, nodes: np.ndarray) -> float:
    """Eq. 6.4's g_t of UAVs at flat ``nodes`` for targets at ``xy`` ``(B, 2)`` (metres)."""
    tn = tree.nodes_of_points(xy[:, 0], xy[:, 1])  # (B, ε)
    res = np.zeros(len(xy))
    for k in nodes:
        seen = tn[:, tree.node_depth[k] - 1] == k
        res = np.maximum(res, np.where(seen, tree.node_resolution[k], 0.0))
    return float(alpha * (res > 0).mean() + (1.0 - alpha) * res.mean())


def best_value(tree, alpha: float, xy: np.ndarray, n_uavs: int) -> float:
    """The maximum of :func:`step_values` over every placement of ``n_uavs`` UAVs."""
    tn = tree.nodes_of_points(xy[:, 0], xy[:, 1])
    member = np.zeros((tree.n_nodes, len(xy)), dtype=bool)
    for j in range(len(xy)):
        member[tn[j], j] = True
    res = tree.node_resolution[:, None] * member  # (K, B) resolution each node gives each target
    useful = np.flatnonzero(member.any(axis=1))  # a node that sees no target adds nothing
    best = 0.0
    for combo in itertools.combinations_with_replacement(useful.tolist(), n_uavs):
        r = res[list(combo)].max(axis=0)
        best = max(best, alpha * (r > 0).mean() + (1.0 - alpha) * r.mean())
    return float(best)


def main(argv: list[str] | None = None) -> int:
    from baselines.base import make_policy
    from uavsurv_envs import observation_v0

    parser = common.parser(__doc__, seed=True)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args(argv)
    env = observation_v0.parallel_env(depth=4, n_uavs=2, n_targets=6, alpha=0.5)
    cfg, tree = env.config, env.tree
    truth = 1 + 4 * cfg.n_uavs
    region = np.asarray(cfg.region_size)
    got, bound, worst = [], [], 0.0
    for seed in range(args.seed, args.seed + args.episodes):
        obs, infos = env.reset(seed=seed)
        planner = make_policy("quadtree-greedy-marginal")
        planner.reset(env, seed=seed)
        g, b = [], []
        while env.agents:
            obs, rewards, _, _, infos = env.step(planner.act(obs, infos))
            xy = env.state()[truth : truth + 4 * cfg.n_targets].reshape(-1, 4)[:, :2] * region
            nodes = np.array([tree.index(*infos[a]["node"]) for a in env.possible_agents])
            reward = float(next(iter(rewards.values())))
            worst = max(worst, abs(step_values(tree, cfg.alpha, xy, nodes) - reward))
            g.append(reward)
            b.append(best_value(tree, cfg.alpha, xy, cfg.n_uavs))
        got.append(np.mean(g))
        bound.append(np.mean(b))
    got, bound = np.array(got), np.array(bound)
    print(f"Eq. 6.4 at the planner's nodes vs the env's reward: max |difference| {worst:.2e}")
    print(f"{args.episodes} episodes, seeds {args.seed}..{args.seed + args.episodes - 1}:")

    def ci(v: np.ndarray) -> float:
        return 1.96 * v.std(ddof=1) / np.sqrt(len(v))

    print(f"  quadtree-greedy-marginal g       {got.mean():.4f} ± {ci(got):.4f}")
    print(f"  per-step best placement (bound)  {bound.mean():.4f} ± {ci(bound):.4f}")
    print(f"  headroom                         {(bound - got).mean():.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
