"""The command line of ``python -m baselines.evaluate`` (its page: :mod:`baselines.evaluate`):
:func:`main` runs the command, its arguments read and checked by :mod:`~.arguments`."""

from __future__ import annotations

import argparse
import contextlib
import errno
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from .api import Comparison, check_setting, evaluate_settings
from .arguments import (
    ABBREVIATIONS,  # noqa: F401 (the names of before, importable from here)
    DEFAULT_OBSERVATION_ALGOS,
    DEFAULT_SEARCH_ALGOS,
    ENV_FLAGS,  # noqa: F401
    PROG,
    SEARCH_PARAMS_BY_NAME,  # noqa: F401
    build_comparison,
    build_parser,
    build_settings,
    check_out,
    check_record,
    resolve_env,
    scenarios_text,
)
from .backends import Journal, RayUnavailable, WorkerDied
from .io import OutputLock, OutputsBusy, file_digest, own_scenario, write_csv, write_json
from .plots import comparison_title, plot_comparison
from .scenario import common, resolve, scenario_line
from .settings import Setting
from .tables import observation_table, search_table

__all__ = [
    "DEFAULT_OBSERVATION_ALGOS",
    "DEFAULT_SEARCH_ALGOS",
    "build_comparison",
    "build_parser",
    "build_settings",
    "main",
]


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
    checks every line of it first (:class:`~.journal.Journal`).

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
        print(scenarios_text())
        return 0
    try:
        resolve_env(args)
        if args.runs < 1 or args.jobs < 1:
            raise ValueError(f"--runs and --jobs must be >= 1, got {args.runs} and {args.jobs}")
        stem = check_out(args.out, args.name)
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
        check_record(args)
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
