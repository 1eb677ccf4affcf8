"""What confirming together is worth: a policy whose UAVs wait for a teammate before a
last-chance look (docs/training.md's "Confirming together").

With one target the error rate is q times the last-chance looks at empty cells
(:mod:`benchmarks.error_sources`), except for looks that two UAVs take at one cell in the same
step: their readings are fused (section 4.3, ``simultaneous="fuse"``), so such a pair errs only
when both readings are positive (q² instead of q). :class:`ConfirmTogether` wraps a policy that
decides every step from where its UAVs are (the shipped learned coordinator by default; not a
planner that follows a route of its own, such as DDI) with one rule: a UAV whose next cell is
one positive reading from θ+ in its map waits next to it (stepping out if it is in it) until
the nearest free teammate it is linked to is next to the cell too, and then both enter it in
the same step. Everything else is the wrapped policy's. An experiment of ours, not an algorithm
of the thesis, printed beside the wrapped policy with the figures of
:mod:`benchmarks.error_sources`; the rule reads the waiting UAV's own map and calls only a
teammate linked to it in that step::

    python -m benchmarks.confirm_together --grid 16x16 --n-uavs 8 --episodes 1000 --seed 1000000
"""

from __future__ import annotations

import numpy as np

from benchmarks import common

SHIPPED = "mappo:models/search_general_cell_rank_mappo[deterministic=True]"


class ConfirmTogether:
    """``base`` (a policy of :func:`baselines.base.make_policy` that decides every step from its
    UAVs' cells) with the pairing rule of the module docstring; the baselines' interface
    (``env_kwargs``, ``reset``, ``act``); a teammate farther than ``reach`` cells (Manhattan)
    from the cell is not waited for."""

    def __init__(self, base, reach: float = float("inf")) -> None:
        self.base = base
        self.reach = reach
        self.name = f"{base.name} confirming together"

    def env_kwargs(self, kwargs: dict) -> dict:
        return self.base.env_kwargs(kwargs)

    def reset(self, env, seed: int | None = None) -> None:
        from uavsurv_envs.search.occupancy import DECLARE_TOL, threshold_logodds

        self.base.reset(env, seed=seed)
        self.env = env.unwrapped
        cfg = self.env.config
        p, q = np.array(cfg.sensors, dtype=np.float64).T
        self.llr_pos = dict(zip(env.possible_agents, np.log(p / q), strict=True))
        self.holders = cfg.holders
        self.theta = threshold_logodds(cfg.theta_plus) - DECLARE_TOL
        self.shape = cfg.grid_shape

    def act(self, obs: dict, infos: dict) -> dict:
        from baselines.policies.common import neighbour_names
        from uavsurv_envs.search.actions import D_COL, D_ROW, STAY

        actions = dict(self.base.act(obs, infos))
        here = {a: tuple(int(v) for v in infos[a]["cell"]) for a in actions}

        def after(a: str, move: int) -> tuple[int, int]:
            r, c = here[a][0] + int(D_ROW[move]), here[a][1] + int(D_COL[move])
            return (r, c) if 0 <= r < self.shape[0] and 0 <= c < self.shape[1] else here[a]

        def dist(a: str, cell: tuple[int, int]) -> int:
            return abs(here[a][0] - cell[0]) + abs(here[a][1] - cell[1])

        def towards(a: str, cell: tuple[int, int]) -> int:
            allowed = np.flatnonzero(infos[a]["action_mask"])
            return int(min(allowed, key=lambda m: (dist_after(a, m, cell), m)))

        def dist_after(a: str, move: int, cell: tuple[int, int]) -> int:
            r, c = after(a, move)
            return abs(r - cell[0]) + abs(c - cell[1])

        busy: set[str] = set()
        for a in sorted(actions):
            cell = after(a, actions[a])
            if a in busy or self.env.logodds(a)[cell] + self.llr_pos[a] < self.theta:
                continue
            going = [b for b in actions if b != a and after(b, actions[b]) == cell]
            linked = neighbour_names(infos[a]["neighbours"], self.holders)  # who it can call
            free = [b for b in actions if b != a and b not in busy and b in linked]
            if going or not free:
                busy.update([a, *going])
                continue
            mate = min(free, key=lambda b: (dist(b, cell), b))
            if dist(mate, cell) > self.reach:  # too far to wait for: look alone
                continue
            busy.update([a, mate])
            if dist(mate, cell) <= 1:  # both enter (or stay in) the cell in this step
                actions[mate] = towards(mate, cell)
                continue
            actions[mate] = towards(mate, cell)
            if here[a] == cell:  # wait next to it: step out
                moves = [m for m in np.flatnonzero(infos[a]["action_mask"]) if m != STAY]
                actions[a] = int(moves[0])
            else:
                actions[a] = STAY
        return actions


def main(argv: list[str] | None = None) -> int:
    from benchmarks.error_sources import error_sources

    parser = common.parser(__doc__, seed=True)
    parser.add_argument("--base", default=SHIPPED, help=f"the policy to wrap ({SHIPPED})")
    parser.add_argument("--reach", type=float, default=float("inf"),
                        help="the farthest teammate waited for, in cells (unlimited)")  # fmt: skip
    common.add_search_setting(parser)
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args(argv)
    env_kwargs = common.search_setting(args, parser)

    def policy(name: str):
        if name == args.base:
            return name
        return ConfirmTogether(common.make_search_policy(args.base), args.reach)

    print(f"{common.describe_setting(args)}, {args.episodes} episodes from seed {args.seed}")
    rows = [args.base, f"{args.base} confirming together"]
    common.print_policy_rows(
        parser, rows, lambda name: error_sources(policy(name), env_kwargs, args.episodes, args.seed)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
