"""The arguments of ``python -m baselines.evaluate``: its parser (:func:`build_parser`, the env
options' help from the envs' parameter tables), the settings of a command line like for like
(:func:`build_comparison`), and the checks of the options that name outputs and videos; the
command itself is :mod:`~.cli`."""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS

from .._alias import command_name
from ..base import available_policies
from .api import Comparison, plan_comparison
from .backends import BACKENDS
from .settings import ENVS, Setting
from .specs import AlgoSpec, accepts, check_names, parse_algos
from .video import AUTO_MAX_FRAMES, VIDEO_FORMATS

__all__ = [
    "ABBREVIATIONS",
    "DEFAULT_OBSERVATION_ALGOS",
    "DEFAULT_SEARCH_ALGOS",
    "ENV_FLAGS",
    "PROG",
    "build_comparison",
    "build_parser",
    "build_settings",
    "check_out",
    "check_record",
    "resolve_env",
    "scenarios_text",
]

SEARCH_PARAMS_BY_NAME = {p.name: p for p in SEARCH_PARAMS}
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


ABBREVIATIONS = {
    "US": "uncoordinated sweep search",
    "CS": "coordinated sweep search (belief update)",
    "CCT": "centralized decisions and information merging, team movement plans (Alg. 1-2)",
    "CDI": "centralized decisions, distributed information merging, individual plans (Alg. 3-4)",
    "DDI": "distributed decisions and information merging, individual plans (Alg. 5)",
    "DCI": "distributed decisions, centralized information merging, individual plans (5.3.4)",
    "DCS": "distributed cooperative search by expected entropy reduction",
}


PROG = command_name("baselines.evaluate", "uavsurv-evaluate")
"""The command's name where uavsurv is installed (also ``python -m uavsurv.baselines.evaluate``;
``python -m baselines.evaluate`` from a checkout), in its usage line and results' ``command``."""


def _algorithms_help() -> str:
    from ..base import describe_policies

    lines = ["algorithms (--algos NAME or 'NAME[key=value,...,label=...]'):"]
    for name, doc in describe_policies().items():
        lines.append(f"  {name:<26} {ABBREVIATIONS.get(name, doc)}")
    train = command_name("training.train", "uavsurv-train")
    rllib = command_name("training.rllib", "uavsurv-rllib")
    lines.append(f"  ppo:PATH, a2c:PATH, dqn:PATH   a model saved by {train}")
    lines.append(f"  rllib:PATH                 an RLlib checkpoint of {rllib}")
    module = command_name("baselines.evaluate").removeprefix("python -m ")
    lines.append(f"more: python -c 'import {module} as e; help(e)'")
    return "\n".join(lines)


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
        prog=PROG,
        description="Compare search (or observation) policies over many seeded episodes.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=_algorithms_help(),
    )
    add = parser.add_argument
    add("--env", choices=ENVS, default=None, help="environment (default: the --scenario's, else "
        "search)")  # fmt: skip
    add(
        "--scenario",
        default=None,
        help="a preset of uavsurv_envs.scenarios (the other options override its values)",
    )
    add("--list-scenarios", action="store_true", help="list the presets and exit")
    add("--algos", nargs="+", default=None, help="algorithms (default: all search baselines)")
    add(
        "--n-uavs",
        nargs="+",
        default=None,
        help="team sizes A: 3 | 2 3 5 | 2-5 (default: the --scenario's, else a listed learned "
        "policy's, else 3)",
    )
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
    add("--backend", choices=BACKENDS, default="local", help="local processes or Ray tasks")
    add("--ray-address", default=None, help="join a Ray cluster ('auto' or host:port)")
    add(
        "--resume",
        action="store_true",
        help="continue a killed run from its journal (<name>.journal.jsonl in --out)",
    )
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
    add(
        "--record",
        type=int,
        default=0,
        metavar="K",
        help="also write videos of the first K episodes of each algorithm and team size to "
        "<out>/<name>_videos/ (the evaluated episodes; the video extra)",
    )
    add(
        "--record-format",
        choices=VIDEO_FORMATS,
        default=None,
        help="format of the --record videos: gif (default) or mp4 (H.264, through imageio-ffmpeg)",
    )
    add(
        "--record-stride",
        type=_stride,
        default=None,
        metavar="N",
        help="keep every N-th frame of a --record episode, and the last (default auto: every "
        f"frame of an episode of up to {AUTO_MAX_FRAMES} frames, else the smallest N that "
        f"keeps at most {AUTO_MAX_FRAMES}; the frame rate is kept)",
    )
    return parser


def _stride(text: str) -> int | str:
    """``--record-stride``: ``auto`` or an integer >= 1."""
    if text == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be 'auto' or an integer >= 1, got {text!r}")
    return value


def _user_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The environment arguments the user gave (``--scenario`` included)."""
    search_only = {
        "grid_shape": args.grid,
        "p": args.p,
        "q": args.q,
        "theta_plus": args.theta_plus,
        "merge": args.merge,
        "comm_topology": args.comm_topology,
    }
    kwargs: dict[str, Any] = {}
    if args.scenario is not None:
        kwargs["scenario"] = args.scenario  # the preset's values, under the options below
    if args.env == "search":
        kwargs.update({k: v for k, v in search_only.items() if v is not None})
        if args.start is not None:
            kwargs["start"] = args.start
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
    """The settings (algorithm x team size) of a command line: :func:`build_comparison`'s."""
    return build_comparison(args).settings


def _defaults(env: str) -> dict[str, Any]:
    """The command's own defaults, below every algorithm's values: three UAVs, and the search
    env's UAVs start at the ground station (the chapter-5 set-up, which the planners need)."""
    return {"n_uavs": 3, **({"start": "ground_station"} if env == "search" else {})}


def _flag_names(env: str) -> dict[str, str]:
    """How the command line sets each env argument (for the messages)."""
    params = SEARCH_PARAMS if env == "search" else OBSERVATION_PARAMS
    names = {p.name: "--env-kwargs" for p in params}
    names.update({name: flag for flag, name, _ in ENV_FLAGS if name in names})
    names["n_uavs"] = "--n-uavs"
    return names


def build_comparison(args: argparse.Namespace) -> Comparison:
    """The settings (algorithm x team size) of a command line, like for like: every row shares
    every env argument but the team size (``--n-uavs``) and its algorithm's own information
    sharing (:func:`baselines.evaluation.scenario.like_for_like`). A value an algorithm
    requires (DDI's ``start="ground_station"``, a learned policy's input shape) or a learned
    policy's training value is applied to every row (and said in ``applied``) unless the
    command line sets it; settings the rows cannot share are refused.

    Raises:
        ValueError: unknown algorithms, malformed items, unusable global options, settings the
            rows cannot share.
    """
    resolve_env(args)
    default_algos = DEFAULT_SEARCH_ALGOS if args.env == "search" else DEFAULT_OBSERVATION_ALGOS
    specs = parse_algos(args.algos or default_algos)
    check_names(specs, available_policies())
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
    specs = [AlgoSpec(s.label, s.name, policy_kwargs[s.label]) for s in specs]
    team_sizes = _team_sizes(args.n_uavs) if args.n_uavs is not None else None
    return plan_comparison(specs, args.env, _user_env_kwargs(args), n_uavs=team_sizes,
                           defaults=_defaults(args.env), names=_flag_names(args.env))  # fmt: skip


def check_out(out: str, name: str) -> Path:
    """``<out>/<name>``, after checking that ``out`` is (or can be made) a writable folder;
    nothing is created here, so a command refused for another reason leaves no trace."""
    if not name or "/" in name or name.startswith("."):
        raise ValueError(f"--name must be a plain file stem, got {name!r}")
    path = Path(out)
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"--out {out!r}: {str(existing)!r} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out!r}: {str(existing)!r} is not writable")
    return path / name


def scenarios_text() -> str:
    from uavsurv_envs import scenarios

    lines = ["presets (--scenario NAME; uavsurv_envs.scenarios):"]
    for name in scenarios.names():
        lines.append(f"  {scenarios.describe(name)}")
    return "\n".join(lines)


def resolve_env(args: argparse.Namespace) -> None:
    """``--env`` from ``--scenario`` when not given (and a clear error when they disagree)."""
    if args.scenario is None:
        args.env = args.env or "search"
        return
    from uavsurv_envs import scenarios

    preset = scenarios.SCENARIOS.get(args.scenario)
    if preset is None:
        scenarios.get(args.scenario)  # raises the did-you-mean error
    if args.env is not None and args.env != preset.env:
        raise ValueError(f"--scenario {args.scenario} is a preset of the {preset.env} env, "
                         f"not --env {args.env}")  # fmt: skip
    args.env = preset.env


def check_record(args: argparse.Namespace) -> None:
    """``--record``, ``--record-format`` and ``--record-stride`` checked, and the libraries of
    the format there (an MP4 also needs the ffmpeg binary that imageio-ffmpeg ships or finds).

    Raises:
        ValueError: a negative ``--record``, a format or stride without ``--record``, or a
            missing library (the message says what to install).
    """
    if args.record < 0:
        raise ValueError(f"--record must be >= 0 (videos of the first K episodes), got "
                         f"{args.record}")  # fmt: skip
    if not args.record:
        given = [flag for flag, value in (("--record-format", args.record_format),
                                          ("--record-stride", args.record_stride))
                 if value is not None]  # fmt: skip
        if given:
            raise ValueError(f"{' and '.join(given)} needs --record K (K >= 1 videos per row)")
        return
    args.record_format = args.record_format or "gif"
    args.record_stride = args.record_stride or "auto"
    from uavsurv_envs.video import check_video_support

    try:
        check_video_support(args.record_format)
    except ImportError as exc:
        raise ValueError(f"--record-format {args.record_format}: {exc}") from None
    if args.record_format == "mp4":
        import imageio_ffmpeg

        try:
            imageio_ffmpeg.get_ffmpeg_exe()
        except RuntimeError as exc:
            raise ValueError(
                f"--record-format mp4: no ffmpeg binary ({exc}); install one with pip install "
                "--force-reinstall imageio-ffmpeg, or put ffmpeg on the PATH (or in "
                "IMAGEIO_FFMPEG_EXE), or use --record-format gif"
            ) from None
