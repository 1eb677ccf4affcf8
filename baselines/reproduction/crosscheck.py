"""An independent implementation of chapter 4's search with unlimited communication, to check
that Table 4.2's AVG and WIOG numbers come from Eq. 4.4 and 4.8 and not from our env's code.

It shares nothing with :mod:`uavsurv_envs.search` but the sweep's path generator
(:class:`baselines.policies.sweep.LawnmowerSweep`, the mobility): probabilities instead of
log-odds, its own sensor draws (``default_rng([seed, 77])``), Eq. 4.1 in probability form, and
its own merge loop written from section 4.3 with every UAV linked (r = ∞): a cell is merged where
the UAVs' stamps differ; BU (Eq. 4.3) gives an outdated UAV the value of the first UAV with the
newest stamp; AVG (Eq. 4.4 as printed) gives a UAV whose own value is 0.5 and that sees n = 2
distinct values the other one, and every other UAV the mean of the n distinct values; WIOG (Eq.
4.8) gives every UAV ``w * mean + (1 - w) * IOG``, IOG the product of the distinct values' odds
(Eq. 4.5-4.7); the merged stamp is the newest. The search ends when any UAV's map has a cell with
P >= θ+. Simultaneous observations of one cell are not fused (rare with random starts)::

    python -m baselines.reproduction.crosscheck --runs 1000     # A = 2 ... 5: T, e, gain over UC

docs/reproduction.md (Table 4.2) quotes its gains beside ours.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from ..policies.sweep import LawnmowerSweep

__all__ = ["episode", "main", "merge"]

SHAPE = (10, 10)
TARGET = (5, 6)
P, Q, THETA, WEIGHT = 0.9, 0.2, 0.99, 0.7
RULES = ("none", "bu", "avg", "wiog")


def merge(probs: np.ndarray, stamps: np.ndarray, rule: str) -> tuple[np.ndarray, np.ndarray]:
    """One merge of ``(A, C)`` maps, every UAV linked to every other (module docstring)."""
    new_p, new_s = probs.copy(), stamps.copy()
    for cell in np.nonzero(stamps.max(axis=0) != stamps.min(axis=0))[0]:
        st = stamps[:, cell]
        tmax = st.max()
        vals = sorted(set(probs[:, cell].tolist()))
        n, mean = len(vals), sum(vals) / len(vals)
        odds = float(np.prod([v / (1 - v) for v in vals]))
        wiog = WEIGHT * mean + (1 - WEIGHT) * odds / (1 + odds)
        for i in range(probs.shape[0]):
            own = probs[i, cell]
            if rule == "bu":
                if st[i] < tmax:
                    new_p[i, cell] = probs[int(np.argmax(st)), cell]
            elif rule == "avg":
                special = n == 2 and own == 0.5
                new_p[i, cell] = (vals[1] if vals[0] == own else vals[0]) if special else mean
            else:
                new_p[i, cell] = wiog
            new_s[i, cell] = tmax
    return new_p, new_s


def episode(n_uavs: int, rule: str, seed: int, max_cycles: int = 1000) -> tuple[int, bool]:
    """One search: its time and whether it declared an empty cell."""
    rng = np.random.default_rng([seed, 77])
    rows, cols = SHAPE
    starts = [(int(rng.integers(rows)), int(rng.integers(cols))) for _ in range(n_uavs)]
    sweeps = [LawnmowerSweep(SHAPE, s, rng) for s in starts]
    probs = np.full((n_uavs, rows * cols), 0.5)
    stamps = np.zeros((n_uavs, rows * cols), dtype=int)
    for t in range(1, max_cycles + 1):
        for i, sweep in enumerate(sweeps):
            cell = sweep.next_cell()
            k = cell[0] * cols + cell[1]
            detected = rng.random() < (P if cell == TARGET else Q)
            p_obs, q_obs = (P, Q) if detected else (1 - P, 1 - Q)
            probs[i, k] = p_obs * probs[i, k] / (p_obs * probs[i, k] + q_obs * (1 - probs[i, k]))
            stamps[i, k] = t
        if rule != "none":
            probs, stamps = merge(probs, stamps, rule)
        hit = np.argwhere(probs >= THETA)
        if hit.size:
            return t, bool(hit[0][1] != TARGET[0] * cols + TARGET[1])
    return max_cycles, False


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.reproduction.crosscheck",
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--team", type=int, nargs="+", default=[2, 3, 4, 5])
    args = parser.parse_args(argv)
    for a in args.team:
        mean_t = {}
        for rule in RULES:
            times, errors = zip(*(episode(a, rule, s) for s in range(args.runs)), strict=True)
            t = np.array(times, dtype=float)
            ci = 1.96 * t.std(ddof=1) / np.sqrt(t.size) if t.size > 1 else float("nan")
            mean_t[rule] = t.mean()
            gain = 100 * (mean_t["none"] - t.mean()) / mean_t["none"]
            print(f"A = {a} {rule:>4}: T {t.mean():.1f} ± {ci:.1f}, e {100 * np.mean(errors):.1f} %"
                  + ("" if rule == "none" else f", gain {gain:+.1f}"), flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
