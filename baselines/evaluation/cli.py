"""The command line of ``python -m baselines.evaluate`` (its page: :mod:`baselines.evaluate`)."""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS

from .._alias import command_name
from ..base import available_policies
from .api import Comparison, check_setting, evaluate_settings, plan_comparison
from .backends import BACKENDS, Journal, RayUnavailable, WorkerDied
from .io import OutputLock, OutputsBusy, file_digest, own_scenario, write_csv, write_json
from .plots import comparison_title, plot_comparison
from .runner import ENVS, Setting
from .scenario import common, resolve, scenario_line
from .specs import AlgoSpec, accepts, check_names, parse_algos
from .tables import observation_table, search_table
from .video import AUTO_MAX_FRAMES, VIDEO_FORMATS

SEARCH_PARAMS_BY_NAME = {p.name: p for p in SEARCH_PARAMS}

__all__ = [
    "DEFAULT_OBSERVATION_ALGOS",
    "DEFAULT_SEARCH_ALGOS",
    "build_comparison",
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
    _resolve_env(args)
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


def _check_out(out: str, name: str) -> Path:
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


def _scenarios_text() -> str:
    from uavsurv_envs import scenarios

    lines = ["presets (--scenario NAME; uavsurv_envs.scenarios):"]
    for name in scenarios.names():
        lines.append(f"  {scenarios.describe(name)}")
    return "\n".join(lines)


def _resolve_env(args: argparse.Namespace) -> None:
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


def _remove(paths: Sequence[Path]) -> None:
    for path in paths:
        path.unlink(missing_ok=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m baselines.evaluate`` (see the module docstring).

    Every argument is checked before any episode runs. Finished episodes go to a journal
    (``<name>.journal.jsonl``) as they arrive; the outputs of an earlier run with the same name
    are removed once the backend is up, and written atomically at the end (CSV and figure, then
    the JSON that names the CSV's digest), so what is on disk is either this run's whole result
    or nothing.

    While it runs, the command holds ``<name>.lock`` in ``--out`` (:class:`~.io.OutputLock`): a
    second command with the same ``--out`` and ``--name`` is refused at once. The journal is
    opened once the backend is up (a Ray cluster that cannot be joined leaves none); ``--resume``
    checks every line of it first (:class:`~.backends.Journal`).

    Returns:
        0 on success; 1 when the Ray cluster cannot be joined (within about half a minute); 2
        for invalid arguments, a journal that cannot be resumed (the file and the line are
        named) or outputs another run holds the lock of (its file and process are named), before
        any episode; 3 when workers died and the run could not finish (the journal keeps the
        finished episodes: rerun with ``--resume``); 74 (:data:`EXIT_DISK_FULL`) when the disk
        is full (the file is named; the journal keeps the finished episodes); 130 on Ctrl-C,
        within a second or two, with the same hint. Each failure is one line, no traceback.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.list_scenarios:
        print(_scenarios_text())
        return 0
    try:
        _resolve_env(args)
        if args.runs < 1 or args.jobs < 1:
            raise ValueError(f"--runs and --jobs must be >= 1, got {args.runs} and {args.jobs}")
        stem = _check_out(args.out, args.name)
        comparison = build_comparison(args)
        settings = comparison.settings
        labels = list(dict.fromkeys(s.tags["label"] for s in settings))
        reference = args.reference
        if reference is None and args.env == "search":
            reference = "US" if "US" in labels else labels[0]
        if reference is not None and reference not in labels:
            raise ValueError(f"--reference {reference!r} is not one of the algorithms {labels}")
        for setting in settings:
            check_setting(setting, args.seed)
        _check_record(args)
        if args.ray_address is not None and args.backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        if args.backend == "ray":
            import importlib.util

            if importlib.util.find_spec("ray") is None:
                raise ValueError("--backend ray needs Ray: pip install 'uavsurv[ray]'")
    except ValueError as exc:
        parser.error(str(exc))
    stem.parent.mkdir(parents=True, exist_ok=True)
    command = f"{PROG} " + " ".join(sys.argv[1:] if argv is None else argv)
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(OutputLock(f"{stem}.lock", command))
        except OutputsBusy as exc:
            _refuse(parser, str(exc))
        except ImportError as exc:
            if getattr(exc, "name", None) != "filelock":
                raise
            print("warning: filelock is not installed (pip install 'uavsurv[eval]'): two runs "
                  "with the same --out and --name are not kept apart", file=sys.stderr)  # fmt: skip
        except OSError as exc:  # the lock file cannot be created
            reason = _disk_full(exc) if exc.errno in _DISK_FULL else exc.strerror or str(exc)
            print(f"error: cannot take the lock {stem}.lock: {reason}", file=sys.stderr)
            return EXIT_DISK_FULL if exc.errno in _DISK_FULL else 1
        return _run(parser, args, command, comparison, reference, stem)


def _check_record(args: argparse.Namespace) -> None:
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


def _refuse(parser: argparse.ArgumentParser, message: str) -> NoReturn:
    """Exit with status 2 and one line (not a usage error: no usage text)."""
    print(f"{parser.prog}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _run(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    command: str,
    comparison: Comparison,
    reference: str | None,
    stem: Path,
) -> int:
    """The run of :func:`main`, its arguments checked (under the lock of its outputs)."""
    settings = comparison.settings
    outputs = [Path(f"{stem}.{ext}") for ext in ("csv", "json", "png")]
    videos = Path(f"{stem}_videos")

    def remove_earlier_outputs() -> None:
        """Never leave an earlier run's results (nor its videos) beside a new run's journal;
        done once the backend is up, so a run that cannot start keeps them."""
        _remove(outputs)
        if videos.is_dir():
            _remove([p for p in videos.iterdir() if p.suffix in (".gif", ".mp4")])

    journal = Journal(f"{stem}.journal.jsonl", settings, args.runs, args.seed,
                      on_open=remove_earlier_outputs)  # fmt: skip
    try:
        if journal.exists() and not args.resume:
            raise ValueError(
                f"{journal.path} holds the episodes of an unfinished run: continue it with "
                "--resume, or remove the file"
            )
        if args.resume:
            journal.done()  # a journal of another run, or a damaged one, is refused here
    except ValueError as exc:
        _refuse(parser, str(exc))
    if journal.dropped is not None:
        print(f"warning: {journal.path} line {journal.dropped} is cut short (the run was "
              "stopped while writing it): it is dropped and its episodes run again",
              file=sys.stderr)  # fmt: skip

    def saved() -> str:
        with contextlib.suppress(ValueError, OSError):  # count again: a signal may have come
            journal.done()  # between a write and its count
        return f"{journal.episodes} finished episodes are saved in {journal.path}"

    start = time.perf_counter()
    try:
        summaries, rows = evaluate_settings(
            settings,
            args.runs,
            args.seed,
            args.jobs,
            progress=args.progress and sys.stderr.isatty(),
            backend=args.backend,
            ray_address=args.ray_address,
            journal=journal,
            resume=args.resume,
        )
        wall = time.perf_counter() - start
        written = _write_outputs(args, command, comparison, reference, outputs, summaries, rows,
                                 wall)  # fmt: skip
    except WorkerDied as exc:
        print(f"error: {exc}\n{saved()}; continue with the same command and --resume",
              file=sys.stderr)  # fmt: skip
        return 3
    except RayUnavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _remove(outputs)  # a result written in part is no result
        if journal.exists():
            print(f"\ninterrupted: {saved()}; continue with the same command and --resume",
                  file=sys.stderr)  # fmt: skip
        else:
            print("\ninterrupted before any episode finished", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno not in _DISK_FULL:
            raise
        _remove(outputs)
        if journal.exists():
            kept = f"{saved()}: free space and continue with the same command and --resume"
        else:
            kept = "no episode was saved: free space and run the command again"
        print(f"error: {_disk_full(exc)}; {kept}", file=sys.stderr)
        return EXIT_DISK_FULL
    journal.close(remove=True)
    csv_path, json_path, shared, varied, figure = written
    try:
        progress = args.progress and sys.stderr.isatty()
        videos_written = _record(args, settings, stem, progress) if args.record else []
    except OSError as exc:
        if exc.errno not in _DISK_FULL:
            raise
        print(f"error: {_disk_full(exc)}; the results are written ({csv_path}, {json_path}), "
              "not the videos: free space and record them again", file=sys.stderr)  # fmt: skip
        return EXIT_DISK_FULL
    if args.env == "search":
        table = search_table(summaries, reference)
    else:
        table = observation_table(summaries)
    print(scenario_line(args.env, shared, varied))
    for note in comparison.applied:
        print(note["text"])
    print(table)
    if args.env == "search":
        print(f"gain % = ((T_ref - T) / T_ref) * 100 with T_ref the mean T of {reference}")
    print(
        f"\n{args.runs} runs per row, seeds {args.seed}..{args.seed + args.runs - 1}, "
        f"{args.jobs} jobs ({args.backend}), {wall:.1f} s; rows in {csv_path}, "
        f"summaries in {json_path}"
    )
    if figure is not None:
        print(f"figure: {figure}")
    if videos_written:
        print(f"{len(videos_written)} videos in {videos_written[0].parent}")
    return 0


_DISK_FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))
EXIT_DISK_FULL = 74
"""The exit status when the disk is full (``EX_IOERR`` of sysexits.h)."""


def _disk_full(exc: OSError) -> str:
    what = "the disk is full" if exc.errno == errno.ENOSPC else "the disk quota is exceeded"
    return f"{what} (writing {exc.filename or 'the results'})"


def _write_outputs(
    args: argparse.Namespace,
    command: str,
    comparison: Comparison,
    reference: str | None,
    outputs: list[Path],
    summaries: list[dict[str, Any]],
    rows: list[list[dict[str, Any]]],
    wall: float,
) -> tuple[Path, Path, dict[str, Any], list[str], Any]:
    """The CSV, the figure and then the JSON that names the CSV's digest (each atomically).

    Returns:
        The CSV's and the JSON's paths, the shared scenario, the varied keys and the figure.
    """
    scenarios = [resolve(args.env, s["env_kwargs"]) for s in summaries]
    shared = common(args.env, scenarios)
    varied = [k for k in scenarios[0] if k not in shared]
    for summary, scenario in zip(summaries, scenarios, strict=True):
        summary.pop("wall_time_all_settings", None)
        summary["own_scenario"] = own_scenario(scenario, shared)  # row_scenario() rebuilds it
    csv_path, json_path, png_path = outputs
    write_csv(str(csv_path), [row for group in rows for row in group])
    figure = None
    if args.plot:
        try:
            figure = plot_comparison(summaries, str(png_path), args.env,
                                     title=comparison_title(args.env, shared))  # fmt: skip
        except ImportError:
            print("matplotlib is not installed (pip install 'uavsurv[eval]'): no figure",
                  file=sys.stderr)  # fmt: skip
    write_json(
        str(json_path),
        {
            "command": command,
            "env": args.env,
            "runs": args.runs,
            "seed": args.seed,
            "jobs": args.jobs,
            "backend": args.backend,
            "reference": reference,
            "wall_time": wall,
            "scenario": shared,
            "varied": varied,
            "applied": comparison.applied,
            "csv": csv_path.name,
            "csv_sha256": file_digest(csv_path),
            "rows": sum(len(group) for group in rows),
            "summaries": summaries,
        },
    )
    return csv_path, json_path, shared, varied, figure


def _record(
    args: argparse.Namespace, settings: Sequence[Setting], stem: Path, progress: bool = False
) -> list[Path]:
    """Videos (``--record-format``, thinned by ``--record-stride``) of the first ``--record``
    episodes of every setting (the same seeds), with a progress bar over the videos when
    ``progress`` (tqdm, the eval extra)."""
    from .video import record_setting

    seeds = range(args.seed, args.seed + min(args.record, args.runs))
    folder = stem.parent / f"{stem.name}_videos"
    fmt, stride = args.record_format or "gif", args.record_stride or "auto"
    bar = None
    if progress:
        try:
            from tqdm import tqdm
        except ImportError:  # tqdm is optional (the eval extra), as for the episodes' bar
            pass
        else:
            bar = tqdm(total=len(settings) * len(seeds), desc="videos", unit="video",
                       dynamic_ncols=True, leave=False)  # fmt: skip
    paths = []
    try:
        for setting in settings:
            for seed in seeds:
                paths += record_setting(setting, [seed], folder, fmt=fmt, stride=stride)
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return paths
