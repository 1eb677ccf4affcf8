"""Two seed sets of one experiment side by side, and the comparisons that hold on both.

Every result of docs/reproduction.md and docs/beyond.md is checked on two disjoint seed sets
(``python -m baselines.reproduce ... --seed 0 100000``: ``<name>.json`` and
``<name>_seed100000.json``). This module reads both and prints, per setting, T ± its 95 % CI and
e on each set (and the gain or g where the experiment has them)::

    python -m baselines.reproduction.seedsets fig5_6            # docs/figures, seeds 0, 100000
    python -m baselines.reproduction.seedsets fig5_6 --order "label=CS" "label=CCT" n_uavs

``--order A B KEY`` compares the settings matching ``A`` with those matching ``B`` at every value
of ``KEY`` (e.g. every team size) and says, on each set, which is faster and whether the CIs
separate: a comparative sentence of the docs is stated as a finding only if the CIs separate in
the same direction on both sets (:func:`verdict`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from .common import markdown, output_name

__all__ = ["SECOND_SEED", "compare", "load", "main", "side_by_side", "verdict"]

SECOND_SEED = 100_000
"""The first seed of the second set (as :data:`baselines.reproduce.SECOND_SEED`)."""

NAME_KEYS = (
    "label", "strategy", "algo", "merge_receivers", "avg_unvisited", "merge_simultaneous",
    "merge", "n_uavs", "n_targets", "q", "comm_range", "grid", "alpha", "depth", "start",
    "noise", "uav_failure_prob", "flight_time", "zone", "comm_delay", "M", "theta_minus",
)  # fmt: skip
"""Summary keys that may name a setting (those that vary within the experiment are shown)."""


def load(name: str, out_dir: str = "docs/figures", seed: int = 0) -> dict[str, Any]:
    """The JSON result of ``name`` on the seed set starting at ``seed``."""
    with open(os.path.join(out_dir, output_name(name, seed) + ".json")) as handle:
        return json.load(handle)


def _names(summaries: Sequence[Mapping[str, Any]]) -> list[str]:
    keys = [k for k in NAME_KEYS if any(k in s for s in summaries)]
    return [k for k in keys if len({json.dumps(s.get(k)) for s in summaries}) > 1]


def _t(s: Mapping[str, Any]) -> str:
    ci = s.get("time_ci95", math.nan)
    return f"{s['mean_time']:.1f} ± {ci:.1f}" if math.isfinite(ci) else f"{s['mean_time']:.1f}"


def side_by_side(first: Mapping[str, Any], second: Mapping[str, Any]) -> str:
    """A Markdown table of both sets' summaries (the same settings in the same order)."""
    a, b = first["summaries"], second["summaries"]
    if len(a) != len(b):
        raise ValueError(f"{first['name']}: {len(a)} settings on one set, {len(b)} on the other")
    keys = _names(a)
    header = [*keys]
    chapter6 = "g" in a[0] and "mean_time" not in a[0]
    if chapter6:
        header += ["g (set 1)", "g (set 2)"]
    else:
        header += ["T ± CI (set 1)", "T ± CI (set 2)", "e % (set 1)", "e % (set 2)"]
    if "gain" in a[0] or any("gain" in s for s in a):
        header += ["gain (set 1)", "gain (set 2)"]
    rows = []
    for x, y in zip(a, b, strict=True):
        row: list[Any] = [x.get(k, "") for k in keys]
        if chapter6:
            row += [f"{x['g']:.3f} ± {x['g_ci']:.3f}", f"{y['g']:.3f} ± {y['g_ci']:.3f}"]
        else:
            row += [_t(x), _t(y), f"{100 * x['error_rate']:.1f}", f"{100 * y['error_rate']:.1f}"]
        if "gain" in header[-1]:
            row += [f"{x['gain']:+.1f}" if "gain" in x else "", f"{y['gain']:+.1f}" if "gain" in y
                    else ""]  # fmt: skip
        rows.append(row)
    return markdown(rows, header)


def _match(s: Mapping[str, Any], spec: str) -> bool:
    key, _, value = spec.partition("=")
    return str(s.get(key)) == value


def verdict(x: Mapping[str, Any], y: Mapping[str, Any], key: str = "mean_time") -> str:
    """``"<"`` / ``">"``: ``x``'s value is below / above ``y``'s with separate 95 % CIs; ``"~"``:
    the CIs overlap (no order is claimed)."""
    ci = {"mean_time": "time_ci95", "error_rate": "error_ci95", "g": "g_ci"}[key]
    lo_x, hi_x = x[key] - x[ci], x[key] + x[ci]
    lo_y, hi_y = y[key] - y[ci], y[key] + y[ci]
    if hi_x < lo_y:
        return "<"
    if hi_y < lo_x:
        return ">"
    return "~"


def compare(
    sets: Sequence[Mapping[str, Any]], a: str, b: str, by: str, key: str = "mean_time"
) -> list[tuple[Any, list[str]]]:
    """For every value of ``by``: the verdict of ``a`` against ``b`` on each set."""
    out = []
    values = [s[by] for s in sets[0]["summaries"] if _match(s, a)]
    for v in values:
        marks = []
        for data in sets:
            xs = [s for s in data["summaries"] if _match(s, a) and s[by] == v]
            ys = [s for s in data["summaries"] if _match(s, b) and s[by] == v]
            marks.append(verdict(xs[0], ys[0], key) if xs and ys else "?")
        out.append((v, marks))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.reproduction.seedsets",
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("experiment")
    parser.add_argument(
        "--out",
        default="docs/figures",
        help="the folder of the results (default: docs/figures, the committed "
        "ones; the reproduce command's own default is results/reproduction)",
    )
    parser.add_argument("--seed", type=int, default=SECOND_SEED, help="the second set's seed")
    parser.add_argument("--order", nargs=3, metavar=("A", "B", "KEY"), default=None)
    parser.add_argument("--metric", default="mean_time", choices=("mean_time", "error_rate", "g"))
    args = parser.parse_args(argv)
    sets = [load(args.experiment, args.out, 0), load(args.experiment, args.out, args.seed)]
    if args.order is None:
        print(side_by_side(*sets))
        return 0
    for value, marks in compare(sets, *args.order, key=args.metric):
        both = marks[0] == marks[1] and marks[0] != "~"
        print(f"{args.order[2]} = {value}: set 1 {marks[0]}, set 2 {marks[1]}"
              f"{'  (holds on both)' if both else ''}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
