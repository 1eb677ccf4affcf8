"""Where a search policy's false declarations come from (docs/training.md's "what still limits
the error rate").

With one target (B = 1) an episode errs when the first cell a holder declares (P >= θ+, Eq. 3.9)
is empty. A look moves a cell's log-odds by ``log(p/q)`` on a positive reading and by
``log((1-p)/(1-q))`` on a negative one (Eq. 4.1), so an empty cell is declared only by a positive
reading taken while its log-odds is within one positive step of θ+: a **last-chance look**. The
reading is positive with probability q whatever the policy did before, and the episode ends at the
first such positive, so (Wald's identity) **the error rate is q times the mean number of
last-chance looks at empty cells per episode**, the fatal one included. A policy sets its error
rate only through that number; this script measures it, with the looks at empty cells by the
level the looking UAV's own map had before the look (never seen, below the prior, raised but not
yet one step from θ+, one step from θ+), and checks the identity (``e`` against ``q · n_last``)::

    python -m benchmarks.error_sources --grid 16x16 --n-uavs 8 --episodes 1000 \\
        --seed 1000000 --algos DDI "mappo:models/search_general_cell_rank_mappo"

The level is read on the looker's map before the step; two looks at one cell in the same step
(fused, section 4.3) and a map that a merge changed in the same step make the identity
approximate, not exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks import common

LEVELS = ("unseen", "below", "raised", "last_chance")
"""The classes of a look at an empty cell by the log-odds ``l`` the looker's map held before it:
``l == 0`` (never updated), ``l < 0``, ``0 < l < θ - log(p/q)``, ``l >= θ - log(p/q)``."""


def look_levels(before: np.ndarray, llr_pos: np.ndarray, theta: float) -> np.ndarray:
    """The index in :data:`LEVELS` of each look, from the log-odds ``before`` the looker's map
    held at the cell and the looker's ``log(p/q)``; ``theta`` is θ+ in log-odds."""
    before = np.asarray(before, dtype=np.float64)
    out = np.where(before < 0.0, 1, np.where(before == 0.0, 0, 2))
    return np.where(before + np.asarray(llr_pos) >= theta, 3, out)


def episode_looks(algo: Any, env_kwargs: dict, episodes: int, seed: int = 0):
    """For each of the episodes ``seed, seed + 1, ...`` of ``algo`` (an ``--algos`` string or a
    policy object): ``(episode, level, cell, q, together)``, the env's episode metrics and, for
    every look at an empty cell, its :data:`LEVELS` index, the cell, the looker's false-alarm
    probability q and whether another UAV looked at the cell in the same step (the readings are
    then fused, section 4.3).

    Raises:
        ValueError: ``episodes`` below 1, or an env with other than one target.
    """
    from uavsurv_envs.search.occupancy import DECLARE_TOL, threshold_logodds

    policy, env = common.search_policy_env(algo, env_kwargs, episodes)
    cfg = env.unwrapped.config
    if cfg.n_targets != 1:
        raise ValueError(f"n_targets must be 1 for this decomposition, got {cfg.n_targets}")
    sensors = np.array(cfg.sensors, dtype=np.float64)  # (A, 2): p, q of each UAV
    llr_pos = np.log(sensors[:, 0] / sensors[:, 1])
    theta = threshold_logodds(cfg.theta_plus) - DECLARE_TOL
    index = {a: i for i, a in enumerate(env.possible_agents)}
    cols = cfg.grid_shape[1]
    for s in range(seed, seed + episodes):
        obs, infos = env.reset(seed=s)
        policy.reset(env, seed=s)
        record = []  # (uav, cell, level before, step) of every look
        t = 0
        while env.agents:
            t += 1
            maps = {a: env.unwrapped.logodds(a).ravel() for a in env.agents}
            actions = policy.act(obs, infos)
            obs, _, _, _, infos = env.step(actions)
            for a in actions:
                if a in infos:
                    r, c = (int(v) for v in infos[a]["cell"])
                    record.append((index[a], r * cols + c, maps[a][r * cols + c], t))
        ep = env.unwrapped.last_episode
        target = [r * cols + c for r, c in ep["target_cells"]]
        uav, cell, before, step = (np.array(v) for v in zip(*record, strict=True))
        key = step * cfg.grid_shape[0] * cols + cell  # one (step, cell) pair
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        empty = ~np.isin(cell, target)
        level = look_levels(before[empty], llr_pos[uav[empty]], theta)
        yield ep, level, cell[empty], sensors[uav[empty], 1], counts[inverse][empty] > 1


def error_sources(algo: Any, env_kwargs: dict, episodes: int, seed: int = 0) -> dict[str, float]:
    """The module docstring's figures for ``algo`` on episodes ``seed, seed + 1, ...``: the mean
    search time, the error rate ``e``, the share of truncated episodes, the mean number of
    looks at empty cells per episode by level (``looks_<level>``), the mean number of empty
    cells that reached the last-chance level (``cells_last_chance``), the last-chance looks
    taken by two or more UAVs in one step (``last_chance_together``), and ``q · n_last``
    (``predicted_error``)."""
    looks = np.zeros(len(LEVELS))
    q_last = cells_last = errors = time = truncated = 0.0
    together = 0.0
    for ep, level, cell, q, shared in episode_looks(algo, env_kwargs, episodes, seed):
        time += ep["search_time"]
        errors += ep["error"]
        truncated += ep["truncated"]
        looks += np.bincount(level, minlength=len(LEVELS))
        last = level == LEVELS.index("last_chance")
        q_last += q[last].sum()
        together += np.count_nonzero(last & shared)
        cells_last += np.unique(cell[last]).size
    n = float(episodes)
    out = {"mean_time": time / n, "error": errors / n, "truncated": truncated / n}
    out |= {f"looks_{name}": float(v / n) for name, v in zip(LEVELS, looks, strict=True)}
    out |= {"last_chance_together": float(together / n), "cells_last_chance": cells_last / n,
            "predicted_error": float(q_last / n)}  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    parser = common.parser(__doc__, seed=True)
    parser.add_argument("--algos", nargs="+", required=True)
    common.add_search_setting(parser)
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args(argv)
    env_kwargs = common.search_setting(args, parser)
    print(f"{common.describe_setting(args)}, {args.episodes} episodes from seed {args.seed}")
    common.print_policy_rows(
        parser, args.algos, lambda algo: error_sources(algo, env_kwargs, args.episodes, args.seed)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
