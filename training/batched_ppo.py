"""MAPPO and IPPO on the batched TorchRL env: ``algo: mappo`` / ``algo: ippo`` in a
``python -m training.train`` config::

    python -m training.train --config training/configs/search_fast.yaml --out runs/fast

:func:`main` runs the iterations of :class:`training.batched_trainer.Trainer` (a rollout of
``frames_per_batch`` team frames on :class:`uavsurv_envs.torchrl_env.VectorTorchRLEnv`, then
``num_epochs`` passes of TorchRL's ``ClipPPOLoss``; the rollout, the behaviour cloning, the
device and the randomness are described there) and writes the run folder. The actor is shared
by the UAVs (parameter sharing) and samples from TorchRL's ``MaskedCategorical`` on the env's
masks; the critic reads the global picture (``mappo``) or each UAV's own input (``ippo``), see
:mod:`training.batched_policy`. The inputs and the optional potential-based shaping are the
SB3 path's (:mod:`training.features`), so a run evaluates exactly as it trained.

Hyper-parameters (``algos: {mappo: {algo_kwargs: {...}}}``; BenchMARL's names): see
:data:`PPO_KEYS`. Frames count episode-steps (BenchMARL, TorchRL); ``total_timesteps``, the
progress log and ``timing.json`` count agent-steps (frames x A), as the SB3 path.

Run folder (as the SB3 path's, :mod:`training.train`): ``config.yaml``, ``versions.json``,
``model.pt`` / ``best_model.pt`` / ``checkpoints/`` (:mod:`training.batched_policy`),
``evaluations.csv``, ``progress.csv`` (one row per iteration, also printed), ``timing.json``,
``imitation.json``, ``tb/`` (TensorBoard scalars) and ``learning_curve.png`` (search time or g
of the periodic evaluations; needs matplotlib).

The settings and their checks are :mod:`training.batched_settings` (:data:`PPO_KEYS`,
:func:`ppo_settings`, :func:`check_args`), importable from here too.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .batched_mix import MixTrainer
from .batched_policy import MODEL_FILE, evaluate_summary
from .batched_settings import PPO_KEYS, _run_cfg, check_args, ppo_settings
from .batched_trainer import Trainer

__all__ = ["PPO_KEYS", "Trainer", "_run_cfg", "check_args", "main", "ppo_settings"]


# --------------------------------------------------------------------------- main


def _episode_summary(env: str, episodes: list[dict[str, Any]]) -> dict[str, float]:
    """Mean search time T and error rate e (search) or g (observation) of training episodes."""
    if not episodes:
        return {}
    if env == "search":
        return {"search_time": float(np.mean([e["search_time"] for e in episodes])),
                "error_rate": float(np.mean([e["error"] for e in episodes]))}  # fmt: skip
    return {"g": float(np.mean([e["g"] for e in episodes]))}


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)


def _tensorboard(args: Any, out: Path) -> Any:
    if not args.tensorboard:
        return None
    if importlib.util.find_spec("tensorboard") is None:
        print("TensorBoard logging skipped: tensorboard is not installed "
              "(pip install 'uavsurv[train]')", file=sys.stderr)  # fmt: skip
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(out / "tb" / f"{args.env}_{args.mode}_{args.algo}_1"))


def _learning_curve(out: Path, env: str) -> None:
    """``learning_curve.png`` of the periodic evaluations (skipped without matplotlib)."""
    if importlib.util.find_spec("matplotlib") is None:
        return
    from .plot import plot_runs

    metric = "search_time" if env == "search" else "g"
    plot_runs([str(out)], metric, str(out / "learning_curve.png"))


def main(args: Any, check_common: Callable[[Any], Any]) -> dict[str, Any]:
    """Train a mappo/ippo run (module docstring); returns the final evaluation and the timing.

    ``check_common`` is the SB3 path's checks (:func:`check_args`); ``python -m training.train``
    (:func:`training.train.main`) is the way in.

    Raises:
        ValueError: invalid arguments (checked before anything is built or written).
    """
    started = time.perf_counter()  # timing.json's run_wall_seconds counts from here
    check_args(args, check_common)
    import torch
    import yaml

    from .runinfo import _yaml_safe, versions

    torch.set_num_threads(args.torch_threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = _run_cfg(args)
    with open(out / "config.yaml", "w") as fh:
        yaml.safe_dump(_yaml_safe(cfg), fh, sort_keys=False)
    info = versions()
    import tensordict
    import torchrl

    info.update(torchrl=torchrl.__version__, tensordict=tensordict.__version__)
    with open(out / "versions.json", "w") as fh:
        json.dump(info, fh, indent=2)

    trainer = MixTrainer(cfg) if cfg.get("mix") else Trainer(cfg)
    from .imitation import imitation_settings

    settings = imitation_settings(args.imitation)
    if settings["expert"] is not None:
        trainer.pretrain(settings, out)
    writer = _tensorboard(args, out)
    evaluations: list[dict[str, float]] = []
    progress: list[dict[str, float]] = []
    best = -math.inf
    eval_seconds = 0.0
    start = time.perf_counter()

    def evaluate() -> dict[str, float]:
        nonlocal best, eval_seconds
        t0 = time.perf_counter()
        summary = {"timesteps": float(trainer.agent_steps),
                   **evaluate_summary(trainer.actor, cfg, args.eval_episodes, args.eval_seed,
                                      deterministic=args.eval_deterministic)}  # fmt: skip
        summary["wall_seconds"] = time.perf_counter() - start
        evaluations.append(summary)
        _write_csv(out / "evaluations.csv", evaluations)
        if writer is not None:
            for key, value in summary.items():
                if key not in ("timesteps", "episodes", "wall_seconds"):
                    writer.add_scalar(f"eval/{key}", value, trainer.agent_steps)
        if summary["mean_return"] > best:
            best = summary["mean_return"]
            trainer.save(out / "best_model.pt")
        eval_seconds += time.perf_counter() - t0
        return summary

    evaluate()
    next_eval = args.eval_freq if args.eval_freq > 0 else math.inf
    next_checkpoint = args.checkpoint_freq if args.checkpoint_freq > 0 else math.inf
    limit = args.time_limit_minutes * 60.0
    stopped_by_time = False
    collect_seconds = update_seconds = env_seconds = 0.0
    iteration = 0
    while trainer.agent_steps < args.total_timesteps:
        if limit > 0 and time.perf_counter() - start >= limit:
            stopped_by_time = True
            break
        iteration += 1
        t0 = time.perf_counter()
        env_before = trainer.step_seconds
        done = trainer.agent_steps / args.total_timesteps
        if limit > 0:
            done = max(done, (time.perf_counter() - start) / limit)
        tau = trainer.anneal(done)
        trainer.rollout()
        data = trainer.batch()
        t1 = time.perf_counter()
        coef = trainer.imitation_step()
        losses = trainer.update(data, trainer.agent_steps / args.total_timesteps)
        t2 = time.perf_counter()
        collect_seconds += t1 - t0
        update_seconds += t2 - t1
        env_seconds += trainer.step_seconds - env_before
        frames = trainer.rows_per_rollout
        row = {"iteration": float(iteration), "timesteps": float(trainer.agent_steps),
               "agent_steps_per_s": frames / (t2 - t0),
               "collect_agent_steps_per_s": frames / (t1 - t0),
               "update_seconds": t2 - t1, "episodes": float(len(trainer.episodes)),
               **_episode_summary(args.env, trainer.episodes),
               **{f"train/{k}": v for k, v in losses.items()},
               "imitation_coef": coef, "temperature": tau}  # fmt: skip
        if trainer.episodes:
            row["mean_return"] = float(np.mean([e["return"] for e in trainer.episodes]))
        trainer.episodes = []
        progress.append(row)
        _write_csv(out / "progress.csv", progress)
        quality = (f"T {row['search_time']:.1f} e {row['error_rate']:.3f}"
                   if "search_time" in row else
                   f"g {row['g']:.4f}" if "g" in row else "no episode ended")  # fmt: skip
        print(f"iter {iteration} agent-steps {trainer.agent_steps} "
              f"agent-steps/s {row['agent_steps_per_s']:.0f} {quality}", flush=True)  # fmt: skip
        if writer is not None:
            for key, value in row.items():
                if key not in ("iteration", "timesteps"):
                    writer.add_scalar(f"rollout/{key}" if "/" not in key else key, value,
                                      trainer.agent_steps)  # fmt: skip
        if trainer.agent_steps >= next_eval:
            evaluate()
            while next_eval <= trainer.agent_steps:
                next_eval += args.eval_freq
        if trainer.agent_steps >= next_checkpoint:
            trainer.save(out / "checkpoints" / f"model_{trainer.agent_steps}_steps.pt")
            while next_checkpoint <= trainer.agent_steps:
                next_checkpoint += args.checkpoint_freq
    if not evaluations or evaluations[-1]["timesteps"] != trainer.agent_steps:
        evaluate()
    wall = time.perf_counter() - start
    trainer.save(out / MODEL_FILE)
    train_wall = wall - eval_seconds
    timing = {
        "timesteps": int(trainer.agent_steps),
        "wall_seconds": wall,
        "eval_seconds": eval_seconds,
        "fps": trainer.agent_steps / train_wall if train_wall > 0 else float("nan"),
        "env_step_seconds": env_seconds,
        "env_step_share": env_seconds / train_wall if train_wall > 0 else float("nan"),
        "num_envs": trainer.rows_per_rollout // trainer.steps,
        "stopped_by_time_limit": stopped_by_time,
        # the whole run: checks, start-up, cloning, training and the final evaluation
        "run_wall_seconds": time.perf_counter() - started,
        "iterations": iteration,
        "collect_seconds": collect_seconds,
        "update_seconds": update_seconds,
    }
    with open(out / "timing.json", "w") as fh:
        json.dump(timing, fh, indent=2)
    if writer is not None:
        writer.close()
    _learning_curve(out, args.env)
    trainer.close()
    return {"final_eval": evaluations[-1], "timing": timing, "out": str(out)}
