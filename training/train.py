"""Train learned coordinators with stable-baselines3 on ``uavsurv/search-v0`` / ``observation-v0``.

The command ``uavsurv-train`` (also ``python -m uavsurv.training.train``; from a checkout
without an installation ``python -m training.train``)::

    uavsurv-train --config search --out runs/search_ppo
    uavsurv-train --env observation --mode coordinator --algo a2c \\
        --config observation --total-timesteps 200000 --seed 1 \\
        --n-envs 8 --out runs/obs_a2c --set env_kwargs.comm_range=1500 --set algo_kwargs.gamma=0.995
    uavsurv-train --list-configs       # the shipped configs (--config NAME); a path works too

Modes
    ``shared``: one policy shared by all UAVs (decentralized execution, parameter sharing) over
    the batched vector env (:mod:`uavsurv_envs.vector`); each (episode, UAV) is one SB3 row, so
    ``--n-envs`` counts episodes (rows = n_envs * A) and timesteps are agent-steps. Inputs and
    optional reward shaping: :mod:`training.features`.
    ``coordinator``: the registered single-agent env (``uavsurv/SearchCoordinator-v0`` /
    ``ObservationCoordinator-v0``) in an SB3 ``DummyVecEnv`` of ``--n-envs`` copies; timesteps are
    env steps. DQN needs a ``Discrete`` action space, so it is refused here.

Configuration: the defaults of :class:`Args`, then the YAML file (``--config``; top-level keys
are :class:`Args` fields, plus ``algos: {ppo: {...}, a2c: {...}}`` and ``modes: {shared: {...},
coordinator: {...}}`` with overrides per algorithm and per mode, applied in that order), then
the explicit command-line flags, then ``--set key=value`` (dotted keys reach into
``env_kwargs``, ``algo_kwargs``, ``policy_kwargs``, ``shaping``, ``imitation``; values are YAML,
``inf`` is infinity). Every key, its type, bounds, default and doc, is defined once in
:mod:`training.schema` (``--help`` lists them; :class:`Args` is built from them), and
:func:`check_args` checks every value and the relations between them before anything is built
or written: the command line then prints one line naming the key, the value, what is allowed
and the file or flag that gave it, and exits with status 2.

Output folder: ``model.zip`` (final), ``best_model.zip`` (best periodic evaluation),
``checkpoints/``, ``config.yaml`` (the resolved arguments; :mod:`training.policy` reads it),
``versions.json``, ``evaluations.csv`` (timesteps, mean return, search time / error rate or g),
``timing.json`` (SB3 fps, share of wall time in the env step) and ``tb/`` (TensorBoard, when
tensorboard is installed).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import importlib.util
import json
import math
import re
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import schema
from .args import (  # noqa: F401  (the run's arguments; training.train.X kept for callers)
    CONFIGS,
    COORDINATOR_IDS,
    FIELDS,
    PROG,
    Args,
    _check_common,
    _read_config,
    check_args,
    config_path,
    list_configs,
    load_args,
    resolve,
    shipped_configs,
)
from .runinfo import _yaml_safe, versions  # run-folder metadata (also training.train.versions)
from .schema import ENVS, MODES, ConfigError


class _TimedVecEnv:
    """Mixin-free timer: wraps ``step_wait``/``reset`` of an SB3 VecEnv to sum their wall time."""

    @staticmethod
    def wrap(venv: Any) -> Any:
        from stable_baselines3.common.vec_env import VecEnvWrapper

        class TimedVecEnv(VecEnvWrapper):
            def __init__(self, inner: Any) -> None:
                super().__init__(inner)
                self.env_seconds = 0.0

            def reset(self) -> Any:
                start = time.perf_counter()
                out = self.venv.reset()
                self.env_seconds += time.perf_counter() - start
                return out

            def step_async(self, actions: np.ndarray) -> None:
                self._t = time.perf_counter()
                self.venv.step_async(actions)

            def step_wait(self) -> Any:
                out = self.venv.step_wait()
                self.env_seconds += time.perf_counter() - self._t
                return out

            def action_masks(self) -> np.ndarray:
                return np.stack(self.venv.env_method("action_masks"))

        return TimedVecEnv(venv)


def make_train_env(args: Args) -> Any:
    """The SB3 ``VecEnv`` of a run (timed; see :class:`_TimedVecEnv`)."""
    if args.mode == "shared":
        from uavsurv_envs.vector import make_vector_env, to_sb3

        from .mix import component_cfg, components, make_concat_vec_env
        from .policy import _tuples, features_for
        from .shaping import make_training_vec_env

        cfg = dataclasses.asdict(args)
        gamma = float(args.algo_kwargs.get("gamma", 0.99))
        parts = []
        for kwargs, n_envs, offset in components(cfg):
            env_kwargs = {k: _tuples(v) for k, v in kwargs.items()}
            venv = make_vector_env(args.env, n_envs, args.seed + offset, **env_kwargs)
            features = features_for(component_cfg(cfg, kwargs))
            theta_plus = getattr(venv.config, "theta_plus", 0.99)
            parts.append(
                make_training_vec_env(to_sb3(venv), features, args.shaping, gamma, theta_plus)
            )
        sb3 = parts[0] if len(parts) == 1 else make_concat_vec_env(parts)
        if args.critic == "central":
            from .mappo import central_critic_vec_env

            sb3 = central_critic_vec_env(sb3, venv, args.env)
    else:
        import gymnasium
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv

        import uavsurv_envs  # noqa: F401  (registers the ids)

        env_id = COORDINATOR_IDS[args.env]
        kwargs = dict(args.env_kwargs)
        sb3 = DummyVecEnv(
            [lambda: Monitor(gymnasium.make(env_id, **kwargs)) for _ in range(args.n_envs)]
        )
    return _TimedVecEnv.wrap(sb3)


# --------------------------------------------------------------------------- callbacks


def _make_eval_callback(args: Args, out: Path) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    from .mix import component_cfg, components, mean_summary
    from .policy import evaluate_batched, summarize

    class PeriodicEval(BaseCallback):
        """Evaluates on the fixed seeds ``eval_seed ...`` every ``eval_freq`` timesteps (batched,
        greedy unless ``eval_deterministic`` is False), logs ``eval/*``, appends to
        ``evaluations.csv`` and keeps the best model (by mean return)."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = args.eval_freq if args.eval_freq > 0 else math.inf
            self.best = -math.inf
            self.rows: list[dict[str, float]] = []
            self.seconds = 0.0
            self.stopped_by_time = False
            self.cfg = dataclasses.asdict(args)

        def evaluate(self) -> dict[str, float]:
            start = time.perf_counter()
            summaries = []
            for kwargs, _, offset in components(self.cfg):  # one, without a mix
                rows = evaluate_batched(
                    self.model,
                    component_cfg(self.cfg, kwargs),
                    args.eval_episodes,
                    args.eval_seed + offset,
                    deterministic=args.eval_deterministic,
                )
                summaries.append(summarize(args.env, rows))
            # a mix: the means over its components (each of eval_episodes episodes)
            summary = {"timesteps": float(self.num_timesteps), **mean_summary(summaries)}
            summary["wall_seconds"] = time.perf_counter() - self.t0
            for key, value in summary.items():
                if key not in ("timesteps", "episodes", "wall_seconds"):
                    self.logger.record(f"eval/{key}", value)
            self.rows.append(summary)
            with open(out / "evaluations.csv", "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(summary))
                writer.writeheader()
                writer.writerows(self.rows)
            if summary["mean_return"] > self.best:
                self.best = summary["mean_return"]
                self.model.save(out / "best_model.zip")
            self.seconds += time.perf_counter() - start
            return summary

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()
            self.evaluate()

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.evaluate()
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += args.eval_freq
            limit = args.time_limit_minutes * 60.0
            if limit > 0 and time.perf_counter() - self.t0 >= limit:
                self.stopped_by_time = True
                return False
            return True

        def _on_training_end(self) -> None:
            if not self.rows or self.rows[-1]["timesteps"] != self.num_timesteps:
                self.evaluate()

    return PeriodicEval()


# --------------------------------------------------------------------------- provenance


# --------------------------------------------------------------------------- main


def _load_weights(model: Any, cls: type, path: str, device: str) -> None:
    """``init_model``: copy the weights of the model at ``path`` into ``model``.

    Raises:
        ValueError: the saved model's input or action space differs.
    """
    saved = cls.load(path, device=device)
    for name in ("observation_space", "action_space"):
        if getattr(saved, name) != getattr(model, name):
            raise ValueError(
                f"init_model {path!r} has {name} {getattr(saved, name)}, this run "
                f"{getattr(model, name)}"
            )
    model.policy.load_state_dict(saved.policy.state_dict())


def _warm_start(args: Args, model: Any, out: Path) -> Any:
    """Behaviour cloning before training (``args.imitation``, :mod:`training.imitation`):
    writes ``imitation.json`` and returns the fading-loss callback (None when off)."""
    from .imitation import collect, imitation_callback, imitation_settings, pretrain
    from .policy import MASKED_ALGOS

    settings = imitation_settings(args.imitation)
    if settings["expert"] is None:
        return None
    masked = args.algo.lower() in MASKED_ALGOS
    start = time.perf_counter()
    demo = collect(dataclasses.asdict(args), settings)
    stats = {"expert": settings["expert"], "collect_seconds": time.perf_counter() - start}
    stats.update(pretrain(model, demo, settings, masked, seed=args.seed))
    with open(out / "imitation.json", "w") as fh:
        json.dump(stats, fh, indent=2)
    if settings["loss_coef"] > 0:
        return imitation_callback(demo, settings, masked, seed=args.seed)
    return None


def main(args: Args) -> dict[str, Any]:
    """Train, evaluate periodically, save; returns the final evaluation and the timing.

    Raises:
        ConfigError: invalid arguments (checked before anything is built or written).
    """
    started = time.perf_counter()  # timing.json's run_wall_seconds counts from here
    from .batched_policy import BATCHED_ALGOS

    if str(args.algo).lower() in BATCHED_ALGOS:  # MAPPO / IPPO on the batched TorchRL env
        from .batched_ppo import main as batched_main

        return batched_main(args, check_common=_check_common)
    args = check_args(args)
    import torch
    import yaml
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from .policy import algo_class

    torch.set_num_threads(args.torch_threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = _yaml_safe(dataclasses.asdict(args))
    with open(out / "config.yaml", "w") as fh:
        yaml.safe_dump(cfg, fh, sort_keys=False)
    with open(out / "versions.json", "w") as fh:
        json.dump(versions(), fh, indent=2)

    env = make_train_env(args)
    cls = algo_class(args.algo)
    tb = None
    if args.tensorboard:
        if importlib.util.find_spec("tensorboard") is not None:
            tb = str(out / "tb")
        else:
            print("TensorBoard logging skipped: tensorboard is not installed "
                  "(pip install 'uavsurv[train]')", file=sys.stderr)  # fmt: skip
    policy: Any = "MlpPolicy"
    policy_kwargs = dict(args.policy_kwargs)
    if "activation_fn" in policy_kwargs:  # a name in the config, the class for SB3
        policy_kwargs["activation_fn"] = getattr(
            torch.nn, schema.ACTIVATIONS[policy_kwargs["activation_fn"]]
        )
    if args.critic == "central":
        from .mappo import policy_class
        from .policy import features_for

        policy = policy_class(args.algo)
        policy_kwargs["actor_dim"] = features_for(dataclasses.asdict(args)).dim
    model = cls(
        policy,
        env,
        seed=args.seed,
        device=args.device,
        verbose=args.verbose,
        tensorboard_log=tb,
        policy_kwargs=policy_kwargs or None,
        **args.algo_kwargs,
    )
    if args.init_model is not None:
        _load_weights(model, cls, args.init_model, args.device)
    callbacks = []
    imitation = _warm_start(args, model, out)
    if imitation is not None:
        callbacks.append(imitation)
    evaluator = _make_eval_callback(args, out)
    callbacks.append(evaluator)
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(args.checkpoint_freq // env.num_envs, 1),
                save_path=str(out / "checkpoints"),
                name_prefix="model",
            )
        )
    start = time.perf_counter()
    model.learn(
        total_timesteps=args.total_timesteps,
        callback=CallbackList(callbacks),
        progress_bar=args.progress_bar,
        tb_log_name=f"{args.env}_{args.mode}_{args.algo}",
    )
    wall = time.perf_counter() - start
    model.save(out / "model.zip")
    train_wall = wall - evaluator.seconds
    timing = {
        "timesteps": int(model.num_timesteps),
        "wall_seconds": wall,
        "eval_seconds": evaluator.seconds,
        "fps": model.num_timesteps / train_wall if train_wall > 0 else float("nan"),
        "env_step_seconds": env.env_seconds,
        "env_step_share": env.env_seconds / train_wall if train_wall > 0 else float("nan"),
        "num_envs": env.num_envs,
        "stopped_by_time_limit": evaluator.stopped_by_time,
        # the whole run: checks, start-up, cloning, training and the final evaluation
        "run_wall_seconds": time.perf_counter() - started,
    }
    with open(out / "timing.json", "w") as fh:
        json.dump(timing, fh, indent=2)
    env.close()
    return {"final_eval": evaluator.rows[-1], "timing": timing, "out": str(out)}


def _flag(name: str) -> Any:
    """The argparse ``type`` of the flag of :data:`training.schema.RUN_KEYS` ``name``."""
    names = list(schema.ALGORITHMS) if name == "algo" else ()
    return schema.flag_type(name, schema.RUN_KEY[name].rule, names)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=__doc__.split("\n\n")[0],
        epilog=schema.help_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--env", choices=ENVS)
    parser.add_argument("--mode", choices=MODES)
    parser.add_argument("--algo", type=_flag("algo"),
                        help=f"one of {', '.join(schema.ALGORITHMS)}")  # fmt: skip
    parser.add_argument("--config", help="a YAML file, or the name of a shipped config "
                        "(search, observation, ...; see --list-configs)")  # fmt: skip
    parser.add_argument("--list-configs", action="store_true",
                        help="list the shipped configs and exit")  # fmt: skip
    parser.add_argument("--total-timesteps", type=_flag("total_timesteps"), dest="total_timesteps")
    parser.add_argument("--seed", type=_flag("seed"))
    parser.add_argument("--n-envs", type=_flag("n_envs"), dest="n_envs", help="parallel episodes")
    parser.add_argument("--out", type=_flag("out"),
                        help="output folder (new or empty, unless --overwrite)")  # fmt: skip
    parser.add_argument(
        "--overwrite", action="store_true", default=None, help="train into a non-empty --out"
    )
    parser.add_argument(
        "--no-tensorboard",
        dest="tensorboard",
        action="store_false",
        default=None,
        help="no TensorBoard logs (default: written to <out>/tb)",
    )
    parser.add_argument("--eval-freq", type=_flag("eval_freq"), dest="eval_freq")
    parser.add_argument("--eval-episodes", type=_flag("eval_episodes"), dest="eval_episodes")
    parser.add_argument("--checkpoint-freq", type=_flag("checkpoint_freq"), dest="checkpoint_freq")
    parser.add_argument("--time-limit-minutes", type=_flag("time_limit_minutes"),
                        dest="time_limit_minutes",
                        help="minutes of training after any behaviour cloning (0: none; "
                             "start-up and the final evaluation come on top)")  # fmt: skip
    parser.add_argument("--verbose", type=_flag("verbose"))
    parser.add_argument(
        "--no-progress-bar", dest="progress_bar", action="store_false", default=None
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config value, e.g. env_kwargs.n_uavs=3 or algo_kwargs.gamma=0.995",
    )
    return parser


def _parse(argv: list[str] | None) -> tuple[Args, dict[str, str]]:
    ns = vars(_parser().parse_args(argv))
    if ns.pop("list_configs"):
        print(list_configs())
        raise SystemExit(0)
    config = ns.pop("config")
    sets = ns.pop("sets")
    flags = {k: "--" + ("no-" if k in ("tensorboard", "progress_bar") else "")
             + k.replace("_", "-") for k in ns}  # fmt: skip
    return resolve(config, sets, sources=flags, **ns)


def parse_args(argv: list[str] | None = None) -> Args:
    """Command line to :class:`Args` (flags override the YAML config; ``--set`` wins)."""
    return _parse(argv)[0]


def located(exc: ConfigError, origins: Mapping[str, str]) -> str:
    """``exc``'s message prefixed with the source of its key (``config x.yaml: ...``), found
    for the key or the nearest mapping holding it; messages that name their source as it."""
    key = exc.key
    while key:
        if key in origins:
            source = origins[key]
            text = str(exc)
            return text if source in text or exc.key == "config" else f"{source}: {text}"
        key = re.sub(r"(\.[^.\[]*|\[\d+\])$", "", key) if re.search(r"[.\[]", key) else ""
    return str(exc)


def cli(argv: list[str] | None = None) -> int:
    """Entry point: parse, check, train, print the final evaluation; returns the exit status
    (2 and one line ``training.train: error: ...`` for a bad flag, file or value)."""
    try:
        args, origins = _parse(argv)
    except SystemExit as exc:  # argparse: usage and its error line printed (or --help)
        return exc.code if isinstance(exc.code, int) else 2
    except ConfigError as exc:  # these name their source
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    try:
        result = main(args)
    except ConfigError as exc:  # raised before anything was built or written
        print(f"{PROG}: error: {located(exc, origins)}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
