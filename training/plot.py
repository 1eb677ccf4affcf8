"""Learning curves: the periodic evaluations (``evaluations.csv``) of runs against timesteps.

    python -m training.plot runs/search_ppo --metric search_time \\
        --out docs/figures/search_ppo.png \\
        --hline CS=55.1 --hline DDI=40.2

``--metric``: a column of ``evaluations.csv`` (``search_time``, ``error_rate``, ``mean_return``,
``g`` ...); ``--hline NAME=VALUE`` draws a reference level (a baseline's score).

``--mean LABEL`` draws the runs (training seeds of one config) as one curve: their mean at the
evaluation timesteps every run reached (each run's curve linearly interpolated there) and the
band between the lowest and the highest seed, with the seeds' count in the legend::

    python -m training.plot runs/goal1_s0 runs/goal1_s1 runs/goal1_s2 --mean "BC + MaskablePPO" \
        --metric search_time --hline DDI=52.8 --out docs/figures/goal1_curve.png

``--from-checkpoints N`` first re-evaluates every checkpoint of each run (``checkpoints/*.zip``
and the final ``model.zip``) on ``N`` episodes (seeds ``--eval-seed ...``, batched, sampled
actions unless ``--deterministic``) and writes ``curve.csv`` in the run folder, which is then
plotted instead of ``evaluations.csv`` (``--csv curve.csv`` plots an existing one again).

``--x wall_seconds`` plots against the training's wall time (the column both trainers write:
seconds since training started, after any behaviour cloning) instead of timesteps, and
``--group LABEL=RUN,RUN,...`` (repeatable) draws each group of runs as one mean curve with its
band, so that two trainers' seeds share one figure::

    python -m training.plot --x wall_seconds --metric search_time \
        --group "SB3 MaskablePPO=runs/goal1_s0,runs/goal1_s1" \
        --group "batched MAPPO=runs/fast_s0,runs/fast_s1" --hline DDI=52.3 --out curve.png
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

from .schema import command_name as _command_name

X_LABELS = {
    "timesteps": "timesteps (agent-steps in shared mode)",
    "wall_seconds": "wall time of training (s, after behaviour cloning)",
}
"""The x axes ``--x`` offers, with their labels."""


def read_evaluations(run: str | Path, name: str = "evaluations.csv") -> list[dict[str, float]]:
    """Rows of ``run/evaluations.csv`` (or another CSV of the run) as floats."""
    with open(Path(run) / name) as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def evaluate_checkpoints(
    run: str | Path, n_episodes: int, seed: int, deterministic: bool = False
) -> list[dict[str, float]]:
    """Evaluate each checkpoint and the final model of ``run``; writes ``run/curve.csv``."""
    import json
    import re

    from .policy import algo_class, evaluate_batched, read_run, summarize

    run = Path(run)
    _, cfg = read_run(run)
    cls = algo_class(cfg["algo"])
    models = []
    for path in (run / "checkpoints").glob("*_steps.zip"):
        match = re.search(r"_(\d+)_steps\.zip$", path.name)
        if match:
            models.append((int(match.group(1)), path))
    timing = run / "timing.json"
    final_steps = json.loads(timing.read_text())["timesteps"] if timing.exists() else None
    if final_steps is not None:
        models.append((int(final_steps), run / "model.zip"))
    rows = []
    for steps, path in sorted(models):
        model = cls.load(path, device="cpu")
        episodes = evaluate_batched(model, cfg, n_episodes, seed, deterministic=deterministic)
        rows.append({"timesteps": float(steps), **summarize(cfg["env"], episodes)})
    with open(run / "curve.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return rows


def _axes() -> tuple[Any, Any]:
    """A figure and its axes, drawn with matplotlib's file backend (Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(6.4, 4.0))


def _finish(fig: Any, ax: Any, metric: str, out: str, hlines: dict[str, float] | None,
            title: str | None, x: str = "timesteps", first_colour: int = 0) -> None:  # fmt: skip
    """Reference levels, labels, legend; save ``out`` and close the figure."""
    import matplotlib.pyplot as plt

    for k, (name, value) in enumerate((hlines or {}).items()):
        ax.axhline(value, ls="--", lw=1, color=f"C{first_colour + k + 1}", label=name)
    ax.set_xlabel(X_LABELS[x])
    ax.set_ylabel(metric)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_runs(
    runs: list[str],
    metric: str,
    out: str,
    hlines: dict[str, float] | None = None,
    title: str | None = None,
    csv_name: str = "evaluations.csv",
    x: str = "timesteps",
) -> None:
    """Plot ``metric`` of each run against ``x`` (:data:`X_LABELS`), with optional reference
    levels."""
    fig, ax = _axes()
    for run in runs:
        rows = read_evaluations(run, csv_name)
        ax.plot([r[x] for r in rows], [r[metric] for r in rows], marker="o", ms=3,
                label=Path(run).name)  # fmt: skip
    _finish(fig, ax, metric, out, hlines, title, x)


def seed_band(
    runs: list[str], metric: str, csv_name: str = "evaluations.csv", x: str = "timesteps"
) -> tuple[list[float], list[float], list[float], list[float]]:
    """``(x, mean, lowest, highest)`` of ``metric`` over the runs (see ``--mean``): the first
    run's evaluation points (``x``: timesteps or wall seconds) up to the shortest run's last
    one, every run interpolated.

    Raises:
        ValueError: no runs.
    """
    import numpy as np

    if not runs:
        raise ValueError("seed_band needs at least one run")
    curves = []
    for run in runs:
        rows = read_evaluations(run, csv_name)
        curves.append((np.array([r[x] for r in rows]), np.array([r[metric] for r in rows])))
    end = min(t[-1] for t, _ in curves)
    grid = curves[0][0][curves[0][0] <= end]
    values = np.stack([np.interp(grid, t, v) for t, v in curves])
    return (grid.tolist(), values.mean(axis=0).tolist(), values.min(axis=0).tolist(),
            values.max(axis=0).tolist())  # fmt: skip


def plot_mean(
    runs: list[str],
    metric: str,
    out: str,
    label: str,
    hlines: dict[str, float] | None = None,
    title: str | None = None,
    csv_name: str = "evaluations.csv",
    x: str = "timesteps",
) -> None:
    """Plot the seeds' mean of ``metric`` with the lowest-highest band (:func:`seed_band`)."""
    plot_groups({label: runs}, metric, out, hlines, title, csv_name, x)


def plot_groups(
    groups: dict[str, list[str]],
    metric: str,
    out: str,
    hlines: dict[str, float] | None = None,
    title: str | None = None,
    csv_name: str = "evaluations.csv",
    x: str = "timesteps",
) -> None:
    """One mean curve with its lowest-highest band (:func:`seed_band`) per group of runs
    (label -> runs), on shared axes; reference levels take the colours after the groups'."""
    fig, ax = _axes()
    for k, (label, runs) in enumerate(groups.items()):
        steps, mean, low, high = seed_band(runs, metric, csv_name, x)
        seeds = f"mean of {len(runs)} seeds" if len(runs) > 1 else "1 seed"
        ax.plot(steps, mean, marker="o", ms=3, color=f"C{2 * k}", label=f"{label} ({seeds})")
        ax.fill_between(steps, low, high, color=f"C{2 * k}", alpha=0.25,
                        label="lowest-highest seed" if len(runs) > 1 else None)  # fmt: skip
    _finish(fig, ax, metric, out, hlines, title, x, first_colour=2 * len(groups) - 1)


def _hline(text: str) -> tuple[str, float]:
    """``--hline NAME=VALUE``."""
    name, sep, value = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name, float(value)
    except ValueError:
        msg = f"expects NAME=VALUE with a number, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None


def _group(text: str) -> tuple[str, list[str]]:
    """``--group LABEL=RUN,RUN,...``."""
    label, sep, runs = text.partition("=")
    folders = [r for r in runs.split(",") if r]
    if not sep or not label or not folders:
        msg = f"expects LABEL=RUN,RUN,... (a label and at least one run folder), got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return label, folders


def _check_curves(runs: list[str], csv_name: str, metric: str, x: str = "timesteps") -> None:
    """Every run has ``csv_name`` with ``x`` and ``metric`` columns and a row.

    Raises:
        ValueError: naming the run and what is missing.
    """
    for run in runs:
        path = Path(run) / csv_name
        if not path.is_file():
            raise ValueError(f"{path} does not exist (a run folder of training.train?)")
        with open(path) as fh:
            reader = csv.DictReader(fh)
            columns = reader.fieldnames or []
            first = next(reader, None)
        missing = [c for c in (x, metric) if c not in columns]
        if missing:
            raise ValueError(f"{path} has no column {missing[0]!r}; it has {columns}")
        if first is None:
            raise ValueError(f"{path} has no rows")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 and one ``training.plot: error:`` line for a
    missing run, CSV or column)."""
    from .schema import flag_type, integer

    parser = argparse.ArgumentParser(
        prog=_command_name("training.plot"), description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("runs", nargs="*", help="run folders (with evaluations.csv)")
    parser.add_argument("--metric", default="mean_return")
    parser.add_argument("--out", required=True, help="PNG file")
    parser.add_argument("--title", default=None)
    parser.add_argument("--hline", action="append", default=[], metavar="NAME=VALUE",
                        type=_hline)  # fmt: skip
    parser.add_argument("--from-checkpoints", type=flag_type("from_checkpoints", integer(0)),
                        default=0, metavar="N")  # fmt: skip
    parser.add_argument("--eval-seed", type=flag_type("eval_seed", integer(0)),
                        default=1_000_000_000)  # fmt: skip
    parser.add_argument("--deterministic", action="store_true")
    parser.add_argument("--csv", default="evaluations.csv", help="CSV of the run to plot")
    parser.add_argument("--mean", default=None, metavar="LABEL",
                        help="one curve: the runs' mean and lowest-highest band")  # fmt: skip
    parser.add_argument("--group", action="append", default=[], type=_group,
                        metavar="LABEL=RUN,RUN,...",
                        help="a mean curve of these runs (repeatable; not with RUNS)")  # fmt: skip
    parser.add_argument("--x", choices=list(X_LABELS), default="timesteps",
                        help="the x axis: agent-steps or the training's wall time")  # fmt: skip
    args = parser.parse_args(argv)
    groups = dict(args.group)
    if bool(groups) == bool(args.runs):
        parser.error("give run folders or --group LABEL=RUN,..., not both or neither")
    if groups and (args.mean is not None or args.from_checkpoints):
        parser.error("--group draws its own mean curves: no --mean or --from-checkpoints")
    if len(groups) < len(args.group):
        parser.error("each --group needs its own LABEL")
    csv_name = args.csv
    hlines = dict(args.hline)
    try:
        if Path(args.out).is_dir() or Path(args.out).parent.is_file():
            raise ValueError(f"--out {args.out!r} cannot be written (a folder, or inside a file)")
        if args.from_checkpoints:
            from .policy import read_run

            for run in args.runs:
                read_run(run)  # a run folder with a model and its config, before any work
            for run in args.runs:
                evaluate_checkpoints(run, args.from_checkpoints, args.eval_seed,
                                     args.deterministic)  # fmt: skip
            csv_name = "curve.csv"
        _check_curves(args.runs or [r for rs in groups.values() for r in rs], csv_name,
                      args.metric, args.x)  # fmt: skip
    except (FileNotFoundError, ValueError) as exc:
        print(f"training.plot: error: {exc}", file=sys.stderr)
        return 2
    if groups:
        plot_groups(groups, args.metric, args.out, hlines, args.title, csv_name, args.x)
    elif args.mean is not None:
        plot_mean(args.runs, args.metric, args.out, args.mean, hlines, args.title, csv_name,
                  args.x)  # fmt: skip
    else:
        plot_runs(args.runs, args.metric, args.out, hlines, args.title, csv_name, args.x)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
