"""Copy a trained run into ``models/NAME/`` small enough to ship in the repository.

::

    python -m training.ship runs/goal1_s0 models/search8x8_a2_bc_maskable_ppo --runs 5

Writes ``model.zip`` (an SB3 run's model with an empty optimizer state: Adam's moment estimates
are two thirds of a saved PPO model and are not needed to act; fine-tuning from a shipped model
starts Adam afresh) or ``model.pt`` (a batched mappo/ippo run's networks, which hold no
optimizer state: :func:`training.batched_policy.save_model`), the run's
``config.yaml`` and ``versions.json``, and ``check.json``: the evaluation through
:func:`baselines.evaluate.evaluate` of the shipped model on ``--runs`` episodes from ``--seed``
in the run's training env (or in it with ``--env-kwargs`` overrides: a size-free model on a
held-out grid and team), greedy and sampled, which ``tests/training/test_models.py`` reproduces.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import warnings
from pathlib import Path
from typing import Any

from .schema import command_name, flag_type, integer

CHECK_KEYS = {"search": ("mean_time", "error_rate"), "observation": ("g",)}


def ship(run: str | Path, dest: str | Path, runs: int = 5, seed: int = 0,
         model: str | None = None,
         env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """Copy ``run/model`` to ``dest`` (module docstring); returns the ``check.json`` content.

    ``model`` None: the run's final model by its config's ``algo``, ``model.pt`` for mappo/ippo
    and ``model.zip`` for SB3 (:func:`training.compare.model_file`).

    Raises:
        FileNotFoundError: no model or config in ``run``.
        ValueError: ``dest`` is a file, or the run's config is not valid.
    """
    try:
        from ..baselines.base import EnvShiftWarning
        from ..baselines.evaluate import evaluate
    except ImportError:  # run as python -m training.ship: __package__ is 'training'
        from baselines.base import EnvShiftWarning
        from baselines.evaluate import evaluate
    from .policy import _tuples

    if model is None:
        from .compare import model_file

        model = model_file(run)
    batched = Path(model).suffix == ".pt"
    model_path, cfg = _read(Path(run) / model, batched)
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise ValueError(f"dest {str(dest)!r} is a file, not a folder")
    dest.mkdir(parents=True, exist_ok=True)
    shipped = dest / ("model.pt" if batched else "model.zip")
    other = dest / ("model.zip" if batched else "model.pt")
    other.unlink(missing_ok=True)  # a folder ships one model (tests/training/test_models.py)
    if batched:
        shutil.copyfile(model_path, shipped)
    else:
        from .policy import algo_class

        loaded = algo_class(cfg["algo"]).load(model_path, device="cpu")
        old = loaded.policy.optimizer
        loaded.policy.optimizer = type(old)(loaded.policy.parameters(), **old.defaults)
        loaded.save(shipped)
    for name in ("config.yaml", "versions.json"):
        shutil.copyfile(model_path.parent / name, dest / name)
    override = dict(env_kwargs or {})
    recorded = {**cfg["env_kwargs"], **override}
    env_kwargs = {k: _tuples(v) for k, v in recorded.items()}  # the training env (+ overrides)
    expected = {}
    for mode in ("greedy", "sampled"):
        kwargs = {"deterministic": mode == "greedy"}
        name = f"{cfg['algo']}:{shipped}"
        with warnings.catch_warnings():
            if override:  # evaluated off the training env on purpose
                warnings.simplefilter("ignore", EnvShiftWarning)
            summary = evaluate(
                name, env_kwargs, runs=runs, seed=seed, env=cfg["env"], policy_kwargs=kwargs
            )
        expected[mode] = {k: summary[k] for k in CHECK_KEYS[cfg["env"]]}
    check = {"algo": cfg["algo"], "env": cfg["env"], "env_kwargs": recorded,
             "runs": runs, "seed": seed,
             "source": f"{Path(run).name}/{model}", "expected": expected}  # fmt: skip
    from .compare import write_result

    write_result(dest / "check.json", check)  # strict JSON (comm_range inf as "inf"), atomic
    return check


NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}
"""The strings strict JSON holds for the non-finite floats (``jsonable``'s ``str(float)``)."""


def read_check(folder: str | Path) -> dict[str, Any]:
    """A shipped model's ``check.json`` as :func:`ship` wrote it, its ``env_kwargs`` ready for
    the env: ``"inf"``/``"-inf"``/``"nan"`` as floats again and lists as tuples (numbers are
    never strings among the env's arguments, so the three strings are unambiguous there). A
    file written before check.json was strict (``Infinity`` tokens) reads the same."""
    check = json.loads((Path(folder) / "check.json").read_text())
    check["env_kwargs"] = {
        k: tuple(v) if isinstance(v, list) else NONFINITE.get(v, v) if isinstance(v, str) else v
        for k, v in check["env_kwargs"].items()
    }
    return check


def _read(path: Path, batched: bool) -> tuple[Path, dict[str, Any]]:
    """``(model path, run config)`` of an SB3 (``.zip``) or a batched (``.pt``) run's model."""
    if batched:
        from .batched_policy import read_run
    else:
        from .policy import read_run
    return read_run(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=command_name("training.ship"),
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("run", help="run folder written by training.train")
    parser.add_argument("dest", help="models/NAME")
    parser.add_argument("--runs", type=flag_type("runs", integer(1)), default=5,
                        help="episodes of check.json")  # fmt: skip
    parser.add_argument("--seed", type=flag_type("seed", integer(0)), default=0)
    parser.add_argument("--model", default=None,
                        help="the run's model file (default: model.pt for mappo/ippo runs, "
                        "model.zip for SB3 ones; best_model.zip ...)")  # fmt: skip
    parser.add_argument("--env-kwargs", default=None, dest="env_kwargs", type=_json_object,
                        help="JSON overrides of the training env for check.json")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        check = ship(args.run, args.dest, args.runs, args.seed, args.model, args.env_kwargs)
    except (FileNotFoundError, ValueError) as exc:
        print(f"training.ship: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(check, indent=2))
    return 0


def _json_object(text: str) -> dict[str, Any]:
    """``--env-kwargs``: a JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc.msg}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


if __name__ == "__main__":
    raise SystemExit(main())
