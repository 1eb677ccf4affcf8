"""Training seeds against the baselines, on the same evaluation episodes (docs/training.md).

::

    python -m training.compare runs/goal1_s0 runs/goal1_s1 runs/goal1_s2 --baselines DDI CS \\
        --runs 1000 --jobs 2 --out docs/figures/goal1_eval.json

Every run (a folder written by :mod:`training.train`) is evaluated as ``ALGO:RUN/MODEL``
(``ALGO`` the run's ``algo``) greedily and with sampled actions, and each baseline once, on the
episodes with seeds ``seed .. seed + runs - 1``.

The rows are like for like, as in :mod:`baselines.evaluate`
(:func:`~baselines.evaluation.api.plan_comparison`): every row runs with the same env
arguments but each algorithm's own information sharing (``merge``, ``comm_topology``,
``relay``: CCT through the ground station, a run with its training values; a baseline row's
``own_env_kwargs`` says where its env differs from the runs'). An argument takes, in this order:
the value given with ``--env-kwargs`` (or its ``scenario`` preset's), for every row, and an
algorithm that cannot run with it is refused; else the value an algorithm requires (DDI's
``start="ground_station"``, the runs' input shape); else the runs' training value (their
``env_kwargs``); else the env's default. The values of the second and third kind that change
the scenario are printed, one line each (``start='ground_station' for every row: required by
DDI; the training value of runs/goal1_s0 ...``), and saved under ``applied``; settings the rows
cannot share (``--env-kwargs`` against a requirement, a requirement against the runs' training
env) are refused before any episode runs, with one line naming the argument to set (exit 2).
``--env-kwargs`` evaluates every row off the training env on purpose (another grid or team for
size-free inputs, another communication range or packet loss): the runs' ``EnvShiftWarning``
is not shown.

The summary has one row per (run, mode) and per baseline, and per mode the mean over the
training seeds with a 95 % confidence interval (Student's t with ``n - 1`` degrees of freedom,
``t * sd / sqrt(n)``: the spread between training seeds, not the episodes' sampling error,
which each row's own ``*_ci95`` gives; for the error rate ``error_ci95_low`` and
``error_ci95_high``, the Wilson score interval, which stays wide at a rate of 0 or 1, where the
normal approximation's half-width ``error_ci95`` is 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .schema import command_name, flag_type, integer

METRICS = {
    "search": (
        "mean_time",
        "time_ci95",
        "median_time",
        "error_rate",
        "error_ci95",
        "error_ci95_low",
        "error_ci95_high",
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


def model_file(run: str | Path) -> str:
    """The final model of a run folder: ``model.pt`` for the batched trainer's ``mappo`` and
    ``ippo``, ``model.zip`` for the SB3 algorithms (by the run's ``config.yaml``; ``model.zip``
    where it cannot be read, for :func:`training.policy.read_run`'s message)."""
    import yaml

    try:
        with open(Path(run) / "config.yaml") as fh:
            algo = str((yaml.safe_load(fh) or {}).get("algo", "")).lower()
    except (OSError, yaml.YAMLError, AttributeError):
        return "model.zip"
    return "model.pt" if algo in ("mappo", "ippo") else "model.zip"


def compare(
    runs: list[str],
    baselines: list[str],
    n_runs: int,
    seed: int = 0,
    jobs: int = 1,
    model: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    *,
    names: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Evaluate the runs (greedy and sampled) and the baselines, like for like; see the module
    docstring.

    ``env_kwargs`` are the user's values for every row (an evaluation off the training env:
    another grid or team for size-free inputs, another communication range or packet loss); the
    learned rows' ``EnvShiftWarning`` about what differs from training is not shown. ``names``
    says how the user sets each env argument, for the messages (``{"start": "--env-kwargs"}``).

    Returns:
        ``versions``, ``env``, ``env_kwargs`` (what every row is built with, before its
        algorithm's own information sharing), ``env_kwargs_override`` (the user's),
        ``training_env_kwargs`` (the runs'), ``training_mix``, ``applied`` (the values
        algorithms brought to every row, each with a one-line ``text``), ``scenario`` (every
        resolved argument the rows share), ``varied`` (those that differ: the algorithms' own),
        ``runs``, ``first_seed``, ``model``, ``rows`` and ``over_seeds``.

    Raises:
        ValueError: no runs, runs of different envs or env settings, a bad run folder, or
            settings the rows cannot share (one line naming the argument to set).
    """
    try:
        from ..baselines.base import EnvShiftWarning
        from ..baselines.evaluation.api import evaluate_settings, plan_comparison
        from ..baselines.evaluation.scenario import PRESENTATION_KEYS, common, resolve
        from ..baselines.evaluation.specs import AlgoSpec
    except ImportError:  # run as python -m training.compare: __package__ is 'training'
        from baselines.base import EnvShiftWarning
        from baselines.evaluation.api import evaluate_settings, plan_comparison
        from baselines.evaluation.scenario import PRESENTATION_KEYS, common, resolve
        from baselines.evaluation.specs import AlgoSpec
    from .policy import _tuples, read_run

    if not runs:
        raise ValueError("compare needs at least one run folder")
    runs = [str(run) for run in runs]
    repeated = sorted({run for run in runs if runs.count(run) > 1})
    if repeated:
        raise ValueError(f"run folders given more than once: {repeated}")
    files = [model or model_file(run) for run in runs]
    cfgs = [read_run(Path(run) / name)[1] for run, name in zip(runs, files, strict=True)]
    env = cfgs[0]["env"]
    trained = dict(cfgs[0]["env_kwargs"])
    mix = cfgs[0].get("mix") or []
    for run, cfg in zip(runs, cfgs, strict=True):
        if (cfg["env"] != env or dict(cfg["env_kwargs"]) != trained
                or (cfg.get("mix") or []) != mix):  # fmt: skip
            raise ValueError(f"{run} was trained on another env than {runs[0]}; compare one config")
    override = dict(env_kwargs or {})
    given = {k: _tuples(v) for k, v in override.items()}
    learned = [AlgoSpec(run, f"{cfg['algo']}:{Path(run) / name}", {"deterministic": True})
               for run, cfg, name in zip(runs, cfgs, files, strict=True)]  # fmt: skip
    model = model or (files[0] if len(set(files)) == 1 else "each run's model")
    plan = plan_comparison([*learned, *baselines], env, given, names=names)
    settings, modes = [], []
    for setting in plan.settings[: len(runs)]:
        for mode in ("greedy", "sampled"):  # one plan: the policy's mode changes no env value
            kwargs = {"deterministic": mode == "greedy"}
            tags = {**setting.tags, "mode": mode}
            settings.append(dataclasses.replace(setting, policy_kwargs=kwargs, tags=tags))
            modes.append(mode)
    for setting in plan.settings[len(runs) :]:
        settings.append(dataclasses.replace(setting, tags={**setting.tags, "mode": "baseline"}))
        modes.append("baseline")
    with warnings.catch_warnings():
        if override:  # asked for: evaluated off the training env on purpose
            warnings.simplefilter("ignore", EnvShiftWarning)
        summaries, _ = evaluate_settings(settings, n_runs, seed, jobs)
    scenarios = [resolve(env, s["env_kwargs"]) for s in summaries]
    ignored = {"scenario", *PRESENTATION_KEYS}
    keys = METRICS[env]
    rows = []
    for summary, scenario, mode in zip(summaries, scenarios, modes, strict=True):
        row = {"run": summary["label"], "seed": None, "mode": mode,
               **{k: summary[k] for k in keys}}  # fmt: skip
        if mode == "baseline":  # where its env differs from the runs' (its own sharing)
            row["own_env_kwargs"] = {k: v for k, v in scenario.items()
                                     if k not in ignored and v != scenarios[0][k]}  # fmt: skip
        else:
            row["seed"] = cfgs[runs.index(summary["label"])]["seed"]
        rows.append(row)
    shared = common(env, scenarios)
    over_seeds = {}
    for mode in ("greedy", "sampled"):
        mine = [r for r in rows if r["mode"] == mode]
        over_seeds[mode] = {k: t_ci95([float(r[k]) for r in mine]) for k in keys}
    from .runinfo import versions

    return {"versions": versions(), "env": env, "env_kwargs": dict(plan.env_kwargs),
            "env_kwargs_override": override, "training_env_kwargs": trained,
            "training_mix": mix, "applied": plan.applied, "scenario": shared,
            "varied": [k for k in scenarios[0] if k not in shared], "runs": n_runs,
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


def notes(result: dict[str, Any]) -> list[str]:
    """The lines printed above the table: the scenario every row shares (what varies: the
    algorithms' own information sharing) and one line per group of values that algorithms
    brought to every row (``result["applied"]``)."""
    try:
        from ..baselines.evaluation.scenario import scenario_line
    except ImportError:  # run as python -m training.compare
        from baselines.evaluation.scenario import scenario_line

    line = scenario_line(result["env"], result["scenario"], result["varied"])
    return [line, *(note["text"] for note in result["applied"])]


def write_result(path: str | Path, result: Mapping[str, Any]) -> None:
    """``result`` as strict JSON (inf and NaN as strings, as the evaluation's results; other
    objects by ``str``), written atomically (:func:`baselines.evaluation.io.atomic_write`)."""
    try:
        from ..baselines.evaluation.io import atomic_write, jsonable
    except ImportError:  # run as python -m training.compare: __package__ is 'training'
        from baselines.evaluation.io import atomic_write, jsonable
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as handle:
        handle.write(json.dumps(jsonable(result), indent=2, default=str, allow_nan=False) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=command_name("training.compare"),
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("runs", nargs="+", help="run folders of one config (training seeds)")
    parser.add_argument("--baselines", nargs="*", default=[], help="e.g. DDI CS")
    parser.add_argument("--runs", type=flag_type("runs", integer(1)), default=1000,
                        dest="n_runs", help="episodes")  # fmt: skip
    parser.add_argument("--seed", type=flag_type("seed", integer(0)), default=0,
                        help="first evaluation seed")  # fmt: skip
    parser.add_argument("--jobs", type=flag_type("jobs", integer(1)), default=1)
    parser.add_argument("--model", default=None,
                        help="model file in each run folder (default: the run's final model, "
                             "model.zip of SB3, model.pt of mappo/ippo)")  # fmt: skip
    parser.add_argument("--out", default=None, help="JSON file for the result")
    parser.add_argument("--env-kwargs", default=None, dest="env_kwargs",
                        help="JSON env arguments for every row, over the runs' training env "
                        "(an algorithm that cannot run with them is refused), e.g. "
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
                         env_kwargs=override, names=_flag_names())  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        print(f"training.compare: error: {exc}")
        return 2
    if args.out:
        write_result(args.out, result)
    print("\n".join(notes(result)))
    print(markdown(result))
    return 0


def _flag_names() -> dict[str, str]:
    """How this command sets each env argument (for the messages): ``--env-kwargs``."""
    from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
    from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS

    return {p.name: "--env-kwargs" for p in (*SEARCH_PARAMS, *OBSERVATION_PARAMS)}


if __name__ == "__main__":
    raise SystemExit(main())
