"""Training seeds against the baselines, on the same evaluation episodes (issue 14's tables).

::

    python -m training.compare runs/goal1_s0 runs/goal1_s1 runs/goal1_s2 --baselines DDI CS \\
        --runs 1000 --jobs 2 --out docs/figures/goal1_eval.json

Every run (a folder written by :mod:`training.train`) is evaluated through
:func:`baselines.evaluate.evaluate` as ``ALGO:RUN/MODEL`` (``ALGO`` the run's ``algo``) greedily
and with sampled actions, on the episodes with seeds ``seed .. seed + runs - 1``, in the run's
training env (its ``env_kwargs``); each baseline is evaluated once on the same episodes and env,
with the communication its algorithm requires where that differs (e.g. CCT through the ground
station; the row's ``own_env_kwargs`` says what differed).
The summary has one row per (run, mode) and per baseline, and per mode the mean over the
training seeds with a 95 % confidence interval (Student's t with ``n - 1`` degrees of freedom,
``t * sd / sqrt(n)``: the spread between training seeds, not the episodes' sampling error,
which each row's own ``*_ci95`` gives).
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

from .schema import flag_type, integer

METRICS = {
    "search": (
        "mean_time",
        "time_ci95",
        "median_time",
        "error_rate",
        "error_ci95",
        "truncated_rate",
    ),
    "observation": ("g", "g_ci", "upsilon", "psi", "cost"),
}
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def t_ci95(values: list[float]) -> tuple[float, float]:
    """``(mean, half-width)`` of the 95 % Student-t interval of ``values`` (nan for n < 2)."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    if n - 1 in _T975:
        t = _T975[n - 1]
    else:
        from scipy.stats import t as student

        t = float(student.ppf(0.975, n - 1))
    return mean, t * sd / math.sqrt(n)


def compare(
    runs: list[str],
    baselines: list[str],
    n_runs: int,
    seed: int = 0,
    jobs: int = 1,
    model: str = "model.zip",
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate the runs (greedy and sampled) and the baselines; see the module docstring.

    ``env_kwargs`` override the runs' training env for every row (an evaluation off the
    training env: another grid or team for size-free inputs, another communication range or
    packet loss); the learned rows then warn (``EnvShiftWarning``) about what differs.

    Raises:
        ValueError: no runs, runs of different envs or env settings, or a bad run folder.
    """
    try:
        from ..baselines import make_policy
        from ..baselines.base import EnvShiftWarning
        from ..baselines.evaluate import evaluate
    except ImportError:  # run as python -m training.compare: __package__ is 'training'
        from baselines import make_policy
        from baselines.base import EnvShiftWarning
        from baselines.evaluate import evaluate
    from .policy import read_run

    if not runs:
        raise ValueError("compare needs at least one run folder")
    cfgs = [read_run(Path(run) / model)[1] for run in runs]
    env = cfgs[0]["env"]
    override = dict(env_kwargs or {})
    env_kwargs = dict(cfgs[0]["env_kwargs"])
    mix = cfgs[0].get("mix") or []
    for run, cfg in zip(runs, cfgs, strict=True):
        if (cfg["env"] != env or dict(cfg["env_kwargs"]) != env_kwargs
                or (cfg.get("mix") or []) != mix):  # fmt: skip
            raise ValueError(f"{run} was trained on another env than {runs[0]}; compare one config")
    env_kwargs.update(override)
    if "grid_shape" in env_kwargs:
        env_kwargs["grid_shape"] = tuple(env_kwargs["grid_shape"])
    keys = METRICS[env]
    rows = []
    for run, cfg in zip(runs, cfgs, strict=True):
        for mode, deterministic in (("greedy", True), ("sampled", False)):
            name = f"{cfg['algo']}:{Path(run) / model}"
            with warnings.catch_warnings():
                if override:  # asked for: evaluated off the training env on purpose
                    warnings.simplefilter("ignore", EnvShiftWarning)
                summary = evaluate(name, env_kwargs, n_runs, seed, jobs, env,
                                   policy_kwargs={"deterministic": deterministic})  # fmt: skip
            rows.append({"run": str(run), "seed": cfg["seed"], "mode": mode,
                         **{k: summary[k] for k in keys}})  # fmt: skip
    for name in baselines:
        # a baseline keeps the communication its algorithm prescribes (CCT and DCI through the
        # ground station, as in the thesis's comparisons); every other setting is the runs'
        required = make_policy(name).required_env_kwargs
        own = {k: v for k, v in required.items() if env_kwargs.get(k, v) != v}
        kwargs = {k: v for k, v in env_kwargs.items() if k not in own}
        summary = evaluate(name, kwargs, n_runs, seed, jobs, env)
        rows.append({"run": name, "seed": None, "mode": "baseline",
                     **{k: summary[k] for k in keys}, "own_env_kwargs": own})  # fmt: skip
    over_seeds = {}
    for mode in ("greedy", "sampled"):
        mine = [r for r in rows if r["mode"] == mode]
        over_seeds[mode] = {k: t_ci95([float(r[k]) for r in mine]) for k in keys}
    from .train import versions

    return {"versions": versions(), "env": env, "env_kwargs": env_kwargs,
            "env_kwargs_override": override, "training_mix": mix, "runs": n_runs,
            "first_seed": seed, "model": model, "rows": rows, "over_seeds": over_seeds}  # fmt: skip


def markdown(result: dict[str, Any]) -> str:
    """The rows and the over-seeds means as a Markdown table."""
    keys = METRICS[result["env"]]
    lines = ["| policy | mode | " + " | ".join(keys) + " |", "|---|---|" + "---|" * len(keys)]
    for mode, stats in result["over_seeds"].items():
        cells = [f"{m:.4g} ± {h:.2g}" for m, h in (stats[k] for k in keys)]
        lines.append(f"| **mean of seeds** | {mode} | " + " | ".join(cells) + " |")
    for row in result["rows"]:
        cells = [f"{float(row[k]):.4g}" for k in keys]
        lines.append(f"| {row['run']} | {row['mode']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.compare",
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("runs", nargs="+", help="run folders of one config (training seeds)")
    parser.add_argument("--baselines", nargs="*", default=[], help="e.g. DDI CS")
    parser.add_argument("--runs", type=flag_type("runs", integer(1)), default=1000,
                        dest="n_runs", help="episodes")  # fmt: skip
    parser.add_argument("--seed", type=flag_type("seed", integer(0)), default=0,
                        help="first evaluation seed")  # fmt: skip
    parser.add_argument("--jobs", type=flag_type("jobs", integer(1)), default=1)
    parser.add_argument("--model", default="model.zip", help="model file in each run folder")
    parser.add_argument("--out", default=None, help="JSON file for the result")
    parser.add_argument("--env-kwargs", default=None, dest="env_kwargs",
                        help="JSON overrides of the runs' training env for every row, e.g. "
                        "'{\"grid_shape\": [12, 12], \"n_uavs\": 5}'")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        if args.out and (Path(args.out).is_dir() or Path(args.out).parent.is_file()):
            raise ValueError(f"--out {args.out!r} cannot be written (a folder, or inside a file)")
        override = None
        if args.env_kwargs:
            try:
                override = json.loads(args.env_kwargs)
            except json.JSONDecodeError as exc:
                msg = f"--env-kwargs is not JSON ({exc.msg}): {args.env_kwargs!r}"
                raise ValueError(msg) from None
            if not isinstance(override, dict):
                raise ValueError(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
        result = compare(args.runs, args.baselines, args.n_runs, args.seed, args.jobs, args.model,
                         env_kwargs=override)  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        print(f"training.compare: error: {exc}")
        return 2
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
