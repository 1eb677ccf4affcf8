"""Where a search policy flies: stays, spread of the team, shared cells (docs/training.md's "what
the policy learned").

Plays each policy on the same seeded episodes of a search env and prints, over every UAV-step,
the share of "stay" moves, the mean Manhattan distance between two UAVs, the share of steps in
which two UAVs share a cell, the mean distance from the ground station, the share of moves
straight back to the cell left one step before (back and forth: the loops of a memoryless
greedy policy; a stay in between does not count), the share
of moves into a cell the UAV has not been in during the episode, and the mean search time::

    M=models/search_mix_size_free_bc_maskable_ppo/model.zip
    python -m benchmarks.flight_stats --grid 12x12 --n-uavs 5 --episodes 300 \\
        --algos DDI "maskable_ppo:$M[deterministic=False]"

``--blind staleness`` (or another of the search env's observation channels but the position,
on which the ego frame is built) measures what a trained policy does with one of its inputs: the
policy reads that channel as all ones (for the staleness: every cell never updated, as at the
start of an episode) while the env runs as always. A test-time ablation of the input, not a
policy trained without it.
"""

from __future__ import annotations

import itertools

import numpy as np

from benchmarks import common


def trail_counts(cells: np.ndarray) -> tuple[int, int, int]:
    """``(moves, reversals, first visits)`` of one UAV's cells ``(T + 1, 2)`` over an episode:
    a move is a step to another cell, a reversal a move that returns to the cell of two steps
    before right after leaving it (``A B A``), a first visit a move into a cell not in the
    trail before."""
    cells = np.asarray(cells)
    seen = {tuple(cells[0])}
    moves = reversals = first = 0
    for t in range(1, len(cells)):
        here = tuple(cells[t])
        if here == tuple(cells[t - 1]):
            continue
        moves += 1
        reversals += t >= 2 and here == tuple(cells[t - 2])
        first += here not in seen
        seen.add(here)
    return moves, reversals, first


def flight_stats(algo: str, env_kwargs: dict, episodes: int, seed: int = 0,
                 blind: tuple[str, ...] = ()) -> dict[str, float]:  # fmt: skip
    """The statistics of the module docstring for ``algo`` on episodes ``seed ...``; the policy
    reads the observation channels named in ``blind`` as all ones (module docstring)."""
    from training.features import check_blind
    from uavsurv_envs.search.views import CHANNELS

    policy, env = common.search_policy_env(algo, env_kwargs, episodes)
    blind = check_blind(blind)  # the training key's own rule
    hidden = [CHANNELS.index(c) for c in blind]

    def seen(obs: dict) -> dict:
        if not hidden:
            return obs
        out = {a: np.array(o, copy=True) for a, o in obs.items()}
        for o in out.values():
            o[hidden] = 1.0
        return out

    gs = np.asarray(env.unwrapped.ground_station)
    stays = moves = pairs = shared = 0
    dist = gs_dist = 0.0
    times = []
    trail = np.zeros(3, dtype=np.int64)  # moves, reversals, first visits
    for s in range(seed, seed + episodes):
        obs, infos = env.reset(seed=s)
        policy.reset(env, seed=s)
        paths = {a: [np.asarray(infos[a]["cell"])] for a in env.agents}
        while env.agents:
            actions = policy.act(seen(obs), infos)
            stays += sum(a == env.unwrapped.stay_action for a in actions.values())
            moves += len(actions)
            cells = [np.asarray(infos[a]["cell"]) for a in actions]
            for c1, c2 in itertools.combinations(cells, 2):
                d = int(np.abs(c1 - c2).sum())
                dist += d
                shared += d == 0
                pairs += 1
            gs_dist += sum(int(np.abs(c - gs).sum()) for c in cells)
            obs, _, _, _, infos = env.step(actions)
            for a in actions:
                if a in infos:
                    paths[a].append(np.asarray(infos[a]["cell"]))
        trail += np.sum([trail_counts(np.array(path)) for path in paths.values()], axis=0)
        times.append(env.unwrapped.last_episode["search_time"])
    return {
        "stay_share": stays / moves,
        "mean_pair_distance": dist / max(pairs, 1),
        "shared_cell_share": shared / max(pairs, 1),
        "mean_distance_from_station": gs_dist / moves,
        "reversal_share": float(trail[1] / max(trail[0], 1)),
        "first_visit_share": float(trail[2] / max(trail[0], 1)),
        "mean_time": float(np.mean(times)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = common.parser(__doc__, seed=True)
    parser.add_argument("--algos", nargs="+", required=True)
    common.add_search_setting(parser)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--blind", nargs="*", default=[],
                        help="observation channels the policies read as all ones")  # fmt: skip
    args = parser.parse_args(argv)
    env_kwargs = common.search_setting(args, parser)
    blind = f", the policies blind to {', '.join(args.blind)}" if args.blind else ""
    print(f"{common.describe_setting(args)}, {args.episodes} episodes from seed {args.seed}{blind}")
    common.print_policy_rows(
        parser,
        args.algos,
        lambda algo: flight_stats(algo, env_kwargs, args.episodes, args.seed, tuple(args.blind)),
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
