"""The command line of ``python -m baselines.evaluate`` (its page: :mod:`baselines.evaluate`)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS

from ..base import available_policies
from .api import evaluate_settings
from .io import write_csv, write_json
from .plots import plot_comparison
from .runner import ENVS, Setting
from .specs import accepts, parse_algos
from .tables import observation_table, search_table

SEARCH_PARAMS_BY_NAME = {p.name: p for p in SEARCH_PARAMS}

__all__ = [
    "DEFAULT_OBSERVATION_ALGOS",
    "DEFAULT_SEARCH_ALGOS",
    "build_parser",
    "build_settings",
    "main",
]

DEFAULT_SEARCH_ALGOS = ("random", "US", "CS", "CCT", "CDI", "DDI", "DCI", "DCS")

# (flag, env parameter, type): the env options of the command line. ``--start`` defaults to
# "ground_station" for the search env here (the chapter-5 set-up, which the planners need).
ENV_FLAGS: tuple[tuple[str, str, Any], ...] = (
    ("--n-targets", "n_targets", int),
    ("--grid", "grid_shape", None),
    ("--p", "p", float),
    ("--q", "q", float),
    ("--theta-plus", "theta_plus", float),
    ("--comm-range", "comm_range", float),
    ("--merge", "merge", str),
    ("--comm-topology", "comm_topology", str),
    ("--start", "start", str),
    ("--max-cycles", "max_cycles", int),
)


def _param_help(name: str) -> str:
    """Help of an env option from the parameter tables (search env first)."""
    texts = []
    for env, table in (("search", SEARCH_PARAMS), ("observation", OBSERVATION_PARAMS)):
        for p in table:
            if p.name == name:
                default = "inf" if p.default == math.inf else repr(p.default)
                texts.append(f"{env}: {p.doc} (default {default})")
    if name == "start":
        start = SEARCH_PARAMS_BY_NAME["start"].doc
        texts[0] = f"search: {start} (default here: ground_station)"
    if name == "grid_shape":
        texts[0] = "search grid LxW, e.g. 10x10; " + texts[0]
    return "; ".join(texts)


DEFAULT_OBSERVATION_ALGOS = ("quadtree-greedy", "quadtree-greedy-marginal", "quadtree-random")


def _team_sizes(items: Sequence[str]) -> list[int]:
    """``["2-5"]``, ``["2,3"]``, ``["2", "4"]`` -> sorted distinct team sizes."""
    sizes: list[int] = []
    for item in items:
        for part in (p.strip() for p in item.split(",") if p.strip()):
            try:
                if "-" in part[1:]:
                    low, high = part.split("-", 1)
                    sizes.extend(range(int(low), int(high) + 1))
                else:
                    sizes.append(int(part))
            except ValueError:
                raise ValueError(f"--n-uavs: not a team size or range: {part!r}") from None
    if not sizes or min(sizes) < 1:
        raise ValueError(f"--n-uavs: team sizes must be >= 1, got {items}")
    return sorted(set(sizes))


def _grid(text: str) -> tuple[int, int]:
    parts = text.lower().replace("×", "x").split("x")
    try:
        shape = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"grid must be LxW or N, got {text!r}") from None
    if len(shape) == 1:
        shape = (shape[0], shape[0])
    if len(shape) != 2:
        raise argparse.ArgumentTypeError(f"grid must be LxW or N, got {text!r}")
    return shape  # type: ignore[return-value]


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``python -m baselines.evaluate``."""
    parser = argparse.ArgumentParser(
        prog="python -m baselines.evaluate",
        description="Compare search (or observation) policies over many seeded episodes.",
        epilog="Algorithms: NAME or 'NAME[key=value,...]' (e.g. 'CCT[M=2]'); see the module "
        "docstring (python -c 'import baselines.evaluate as e; help(e)').",
    )
    add = parser.add_argument
    add("--env", choices=ENVS, default="search", help="environment (default: search)")
    add("--algos", nargs="+", default=None, help="algorithms (default: all search baselines)")
    add("--n-uavs", nargs="+", default=["3"], help="team sizes A: 3 | 2 3 5 | 2-5 (default 3)")
    # The env options' help comes from the env's parameter table (one source of truth).
    for flag, name, kind in ENV_FLAGS:
        add(
            flag, type=_grid if name == "grid_shape" else kind, default=None, help=_param_help(name)
        )
    add(
        "--env-kwargs",
        default=None,
        help="JSON object of further environment arguments; search env: "
        + ", ".join(p.name for p in SEARCH_PARAMS)
        + "; observation env: "
        + ", ".join(p.name for p in OBSERVATION_PARAMS),
    )
    add("--theta-minus", type=float, default=None, help="theta_minus of CDI/DDI/DCI")
    add("--solver", choices=("builtin", "ortools"), default=None, help="TSP/MTSP solver")
    add("--runs", type=int, default=100, help="episodes per algorithm and team size (100)")
    add("--seed", type=int, default=0, help="seed of the first episode (0)")
    add("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (2)")
    add("--reference", default=None, help="label of the algorithm for the gain column")
    add("--out", default="results", help="output folder (default results/)")
    add("--name", default="evaluate", help="file stem of the outputs (default evaluate)")
    add(
        "--plot",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write <name>.png (default on)",
    )
    add("--progress", action=argparse.BooleanOptionalAction, default=True, help="progress bar")
    return parser


def _user_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Environment arguments the user gave (plus the search env's ground-station start)."""
    search_only = {
        "grid_shape": args.grid,
        "p": args.p,
        "q": args.q,
        "theta_plus": args.theta_plus,
        "merge": args.merge,
        "comm_topology": args.comm_topology,
    }
    kwargs: dict[str, Any] = {}
    if args.env == "search":
        kwargs.update({k: v for k, v in search_only.items() if v is not None})
        kwargs["start"] = args.start if args.start is not None else "ground_station"
    else:
        given = [k for k, v in search_only.items() if v is not None]
        if given:
            raise ValueError(
                f"options for the search env only given with --env observation: {given}"
            )
        if args.start is not None:
            kwargs["start"] = args.start
    if args.n_targets is not None:
        kwargs["n_targets"] = args.n_targets
    if args.comm_range is not None:
        kwargs["comm_range"] = args.comm_range
    if args.max_cycles is not None:
        kwargs["max_cycles"] = args.max_cycles
    if args.env_kwargs:
        try:
            extra = json.loads(args.env_kwargs)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs is not valid JSON: {exc}") from None
        if not isinstance(extra, dict):
            raise ValueError("--env-kwargs must be a JSON object")
        if "n_uavs" in extra:
            raise ValueError("set the team size with --n-uavs, not --env-kwargs")
        kwargs.update(extra)
    return kwargs


def build_settings(args: argparse.Namespace) -> list[Setting]:
    """The settings (algorithm x team size) of a command line, validated for names.

    Raises:
        ValueError: unknown algorithms, malformed items, unusable global options.
    """
    default_algos = DEFAULT_SEARCH_ALGOS if args.env == "search" else DEFAULT_OBSERVATION_ALGOS
    specs = parse_algos(args.algos or default_algos)
    known = available_policies()
    unknown = [s.name for s in specs if ":" not in s.name and s.name not in known]
    if unknown:
        raise ValueError(f"unknown algorithms {unknown}; available: {known}")
    globals_ = {"theta_minus": args.theta_minus, "solver": args.solver}
    policy_kwargs: dict[str, dict[str, Any]] = {s.label: dict(s.kwargs) for s in specs}
    for key, value in globals_.items():
        if value is None:
            continue
        takers = [s for s in specs if accepts(s.name, key)]
        if not takers:
            option = "--" + key.replace("_", "-")
            raise ValueError(f"{option} is not an argument of any of {[s.label for s in specs]}")
        for spec in takers:
            policy_kwargs[spec.label].setdefault(key, value)
    env_kwargs = _user_env_kwargs(args)
    return [
        Setting(
            spec.name,
            {**env_kwargs, "n_uavs": n_uavs},
            policy_kwargs[spec.label],
            args.env,
            tags={"label": spec.label, "n_uavs": n_uavs},
        )
        for spec in specs
        for n_uavs in _team_sizes(args.n_uavs)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m baselines.evaluate`` (see the module docstring).

    Returns:
        0 on success. Invalid arguments exit with status 2 and a message, before any episode.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.runs < 1 or args.jobs < 1:
            raise ValueError(f"--runs and --jobs must be >= 1, got {args.runs} and {args.jobs}")
        settings = build_settings(args)
        labels = list(dict.fromkeys(s.tags["label"] for s in settings))
        reference = args.reference
        if reference is None and args.env == "search":
            reference = "US" if "US" in labels else labels[0]
        if reference is not None and reference not in labels:
            raise ValueError(f"--reference {reference!r} is not one of the algorithms {labels}")
        start = time.perf_counter()
        summaries, rows = evaluate_settings(
            settings,
            args.runs,
            args.seed,
            args.jobs,
            progress=args.progress and sys.stderr.isatty(),
        )
    except ValueError as exc:
        parser.error(str(exc))
    wall = time.perf_counter() - start
    for summary in summaries:
        summary.pop("wall_time_all_settings", None)
    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, args.name)
    write_csv(stem + ".csv", [row for group in rows for row in group])
    write_json(
        stem + ".json",
        {
            "command": "python -m baselines.evaluate " + " ".join(argv or sys.argv[1:]),
            "env": args.env,
            "runs": args.runs,
            "seed": args.seed,
            "jobs": args.jobs,
            "reference": reference,
            "wall_time": wall,
            "summaries": summaries,
        },
    )
    if args.env == "search":
        table = search_table(summaries, reference)
    else:
        table = observation_table(summaries)
    print(table)
    if args.env == "search":
        print(f"gain % = ((T_ref - T) / T_ref) * 100 with T_ref the mean T of {reference}")
    print(
        f"\n{args.runs} runs per row, seeds {args.seed}..{args.seed + args.runs - 1}, "
        f"{args.jobs} jobs, {wall:.1f} s; rows in {stem}.csv, summaries in {stem}.json"
    )
    if args.plot:
        try:
            path = plot_comparison(summaries, stem + ".png", args.env)
            print(f"figure: {path}")
        except ImportError:
            print(
                "matplotlib is not installed (pip install -e '.[eval]'): no figure", file=sys.stderr
            )
    return 0
