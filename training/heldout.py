"""A learned coordinator on settings it never trained on, against a baseline, over its
training seeds (docs/training.md, "One coordinator for every grid, team and link").

::

    python -m training.heldout runs/general_s0 runs/general_s1 runs/general_s2 \\
        --baseline DDI --runs 200 --seed 800000 --out docs/figures/general_heldout.json

Every setting of :data:`HELD_OUT` is one :func:`training.compare.compare` (the runs greedy and
sampled, the baseline, like for like on the episodes with seeds ``seed ...``). Per setting,
mode and training seed the result says whether the run **holds**: mean search time no slower
than the baseline's (``T <= T_base``), error rate at most ``ERROR_MARGIN`` above it and at most
``MAX_TRUNCATED`` of the episodes cut by ``max_cycles``.

Aggregates over settings and seeds as RL benchmarks now report them (Agarwal et al. 2021,
"Deep RL at the edge of the statistical precipice"; the definitions of their ``rliable``): the
score of a (seed, setting) is the baseline's mean search time over the run's (``T_base / T``:
above 1 faster than the baseline); the **IQM** (the mean of the middle 50 % of all scores,
``scipy.stats.trim_mean(scores, 0.25)``) with a 95 % **stratified bootstrap** interval (each
setting's seeds resampled on their own, percentile interval) and the **probability of
improvement** over the baseline, ``P(score > 1)`` per setting (ties count one half: the
Mann-Whitney statistic against the baseline's score of 1) averaged over settings, with its own
stratified bootstrap interval. Computed with scipy: rliable 1.2 needs ``arch < 8``, which fails
to import with pandas 3.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .schema import command_name, flag_type, integer

HELD_OUT: dict[str, dict[str, Any]] = {
    "12x12, A = 5": {"grid_shape": [12, 12], "n_uavs": 5},
    "16x16, A = 8": {"grid_shape": [16, 16], "n_uavs": 8},
    "10x10, A = 4, r = 3": {"grid_shape": [10, 10], "n_uavs": 4, "comm_range": 3.0},
    "20x20, A = 10": {"grid_shape": [20, 20], "n_uavs": 10},
    "12x12, A = 5, packet loss 0.3": {"grid_shape": [12, 12], "n_uavs": 5, "packet_loss": 0.3},
}
"""The settings of the generalisation claim, none of them in ``search_general.yaml``'s mix."""
REQUIRED = ("12x12, A = 5", "16x16, A = 8", "10x10, A = 4, r = 3")
"""The settings on which the claim must hold; the others are reported."""
ERROR_MARGIN = 0.03
MAX_TRUNCATED = 0.01
MODES = ("greedy", "sampled")


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of all scores (rliable's ``aggregate_iqm``)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(scores, dtype=float).reshape(-1), 0.25))


def improvement_probability(scores: np.ndarray, reference: float = 1.0) -> float:
    """``P(X > Y)`` of a run's score ``X`` over the reference's ``Y`` (its one score per
    setting), ties one half, averaged over settings (columns): rliable's
    ``probability_of_improvement`` against a reference that scores ``reference`` everywhere."""
    s = np.asarray(scores, dtype=float)
    per_task = (s > reference).mean(axis=0) + 0.5 * (s == reference).mean(axis=0)
    return float(per_task.mean())


def stratified_interval(scores: np.ndarray, statistic: Any, reps: int = 2000,
                        seed: int = 0) -> tuple[float, float]:  # fmt: skip
    """95 % percentile interval of ``statistic(scores)`` over bootstrap samples that resample
    each setting's (column's) runs with replacement on their own (rliable's stratified
    bootstrap)."""
    s = np.asarray(scores, dtype=float)
    rng = np.random.default_rng(seed)
    n = s.shape[0]
    values = np.empty(reps)
    for k in range(reps):
        idx = rng.integers(0, n, size=s.shape)  # rows drawn per column
        values[k] = statistic(np.take_along_axis(s, idx, axis=0))
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def holds(run: Mapping[str, Any], base: Mapping[str, Any]) -> dict[str, bool]:
    """Which of the claim's three conditions a run's row meets against the baseline's."""
    return {
        "no_slower": float(run["mean_time"]) <= float(base["mean_time"]),
        "error_within_3_points": float(run["error_rate"])
        <= float(base["error_rate"]) + ERROR_MARGIN + 1e-12,
        "truncated_at_most_1_percent": float(run["truncated_rate"]) <= MAX_TRUNCATED + 1e-12,
    }


def heldout(runs: Sequence[str], baseline: str = "DDI", n_runs: int = 200, seed: int = 800_000,
            jobs: int = 1, settings: Sequence[str] | None = None) -> dict[str, Any]:  # fmt: skip
    """Evaluate the runs and the baseline on every held-out setting (module docstring).

    Returns:
        ``settings`` (per setting: the compare result's rows, each run row with its ``holds``),
        ``aggregate`` (per mode: ``iqm``, ``iqm_ci95``, ``p_improvement``,
        ``p_improvement_ci95``, the score matrix ``scores`` [seed][setting]), ``holds`` (per
        run and mode: whether every required setting holds), and the arguments.
    """
    from .compare import compare

    names = list(settings or HELD_OUT)
    unknown = [s for s in names if s not in HELD_OUT]
    if unknown:
        raise ValueError(f"unknown settings {unknown}; known: {list(HELD_OUT)}")
    out: dict[str, Any] = {"baseline": baseline, "runs": n_runs, "first_seed": seed,
                           "run_folders": list(runs), "settings": {}}  # fmt: skip
    for name in names:
        result = compare(list(runs), [baseline], n_runs, seed, jobs,
                         env_kwargs=HELD_OUT[name])  # fmt: skip
        base = next(r for r in result["rows"] if r["mode"] == "baseline")
        for row in result["rows"]:
            if row["mode"] != "baseline":
                row["holds"] = holds(row, base)
        out["settings"][name] = {"env_kwargs": HELD_OUT[name], "rows": result["rows"],
                                 "over_seeds": result["over_seeds"],
                                 "versions": result["versions"]}  # fmt: skip
    out["aggregate"], out["holds"] = {}, {}
    for mode in MODES:
        scores = np.array([[_score(out["settings"][name]["rows"], run, mode) for name in names]
                           for run in runs])  # fmt: skip
        out["aggregate"][mode] = {
            "scores": scores.tolist(),
            "iqm": iqm(scores),
            "iqm_ci95": stratified_interval(scores, iqm),
            "p_improvement": improvement_probability(scores),
            "p_improvement_ci95": stratified_interval(scores, improvement_probability),
        }
        for run in runs:
            rows = [_row(out["settings"][n]["rows"], run, mode) for n in names if n in REQUIRED]
            out["holds"].setdefault(run, {})[mode] = all(all(r["holds"].values()) for r in rows)
    return out


def _row(rows: list[dict[str, Any]], run: str, mode: str) -> dict[str, Any]:
    return next(r for r in rows if r["run"] == run and r["mode"] == mode)


def _score(rows: list[dict[str, Any]], run: str, mode: str) -> float:
    base = next(r for r in rows if r["mode"] == "baseline")
    t = float(_row(rows, run, mode)["mean_time"])
    return float(base["mean_time"]) / t if t > 0 else math.inf


def markdown(result: Mapping[str, Any]) -> str:
    """One line per setting and mode: the baseline, each seed and the mean over seeds."""
    lines = ["| setting | policy | mode | T | e | truncated | holds |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, setting in result["settings"].items():
        for row in setting["rows"]:
            ok = ""
            if row["mode"] != "baseline":
                failed = [k for k, v in row["holds"].items() if not v]
                ok = "no: " + ", ".join(failed) if failed else "yes"
            lines.append(f"| {name} | {row['run']} | {row['mode']} "
                         f"| {float(row['mean_time']):.1f} "
                         f"| {100 * float(row['error_rate']):.1f} % "
                         f"| {100 * float(row['truncated_rate']):.1f} % | {ok} |")  # fmt: skip
        if len(result["run_folders"]) > 1:
            lines += _mean_lines(name, setting["over_seeds"], len(result["run_folders"]))
    for mode, agg in result["aggregate"].items():
        lo, hi = agg["iqm_ci95"]
        plo, phi = agg["p_improvement_ci95"]
        lines.append(f"\n{mode}: IQM of T_{result['baseline']} / T {agg['iqm']:.3f} "
                     f"[{lo:.3f}, {hi:.3f}], P(improvement over {result['baseline']}) "
                     f"{agg['p_improvement']:.2f} [{plo:.2f}, {phi:.2f}]")  # fmt: skip
    return "\n".join(lines)


def _mean_lines(name: str, over_seeds: Mapping[str, Any], n_seeds: int) -> list[str]:
    """Per mode, the mean over the training seeds with its 95 % Student-t half-width (the
    compare result's ``over_seeds``: ``[mean, half-width]`` per metric)."""
    lines = []
    for mode in MODES:
        if mode not in over_seeds:
            continue
        m = {k: [float(x) for x in v] for k, v in over_seeds[mode].items()}
        t, e, trunc = m["mean_time"], m["error_rate"], m["truncated_rate"]
        lines.append(f"| {name} | mean of {n_seeds} seeds | {mode} | {t[0]:.1f} ± {t[1]:.1f} "
                     f"| {100 * e[0]:.1f} ± {100 * e[1]:.1f} % "
                     f"| {100 * trunc[0]:.1f} ± {100 * trunc[1]:.1f} % | |")  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=command_name("training.heldout"),
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("runs", nargs="+", help="run folders of one config (training seeds)")
    parser.add_argument("--baseline", default="DDI")
    parser.add_argument("--runs", type=flag_type("runs", integer(1)), default=200,
                        dest="n_runs", help="episodes per setting")  # fmt: skip
    parser.add_argument("--seed", type=flag_type("seed", integer(0)), default=800_000,
                        help="first evaluation seed")  # fmt: skip
    parser.add_argument("--jobs", type=flag_type("jobs", integer(1)), default=1)
    parser.add_argument("--settings", nargs="*", default=None,
                        help=f"a subset of {list(HELD_OUT)}")  # fmt: skip
    parser.add_argument("--out", default=None, help="JSON file for the result")
    args = parser.parse_args(argv)
    try:
        result = heldout(args.runs, args.baseline, args.n_runs, args.seed, args.jobs,
                         args.settings)  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        print(f"training.heldout: error: {exc}")
        return 2
    if args.out:
        from .compare import write_result

        write_result(args.out, result)
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
