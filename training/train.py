"""Train learned coordinators with stable-baselines3 on ``uavsurv/search-v0`` / ``observation-v0``.

Run from the repository root::

    python -m training.train --config training/configs/search.yaml --out runs/search_ppo
    python -m training.train --env observation --mode coordinator --algo a2c \\
        --config training/configs/observation.yaml --total-timesteps 200000 --seed 1 \\
        --n-envs 8 --out runs/obs_a2c --set env_kwargs.comm_range=1500 --set algo_kwargs.gamma=0.995

Modes
    ``shared``: one policy shared by all UAVs (decentralized execution, parameter sharing) over
    the batched vector env (:mod:`uavsurv_envs.vector`); each (episode, UAV) is one SB3 row, so
    ``--n-envs`` counts episodes (rows = n_envs * A) and timesteps are agent-steps. Inputs and
    optional reward shaping: :mod:`training.features`.
    ``coordinator``: the registered single-agent env (``uavsurv/SearchCoordinator-v0`` /
    ``ObservationCoordinator-v0``) in an SB3 ``DummyVecEnv`` of ``--n-envs`` copies; timesteps are
    env steps. DQN needs a ``Discrete`` action space, so it is refused here.

Configuration: the :class:`Args` dataclass, then the YAML file (``--config``; top-level keys
are :class:`Args` fields, plus ``algos: {ppo: {...}, a2c: {...}}`` and ``modes: {shared: {...},
coordinator: {...}}`` with overrides per algorithm and per mode, applied in that order), then
the explicit command-line flags, then ``--set key=value`` (dotted keys reach into
``env_kwargs``, ``algo_kwargs``, ``policy_kwargs``, ``shaping``; values are YAML, ``inf`` is
infinity). Everything is checked before training: an unknown key, environment argument,
algorithm argument or algorithm raises ``ValueError``.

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
import inspect
import json
import math
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ENVS = ("search", "observation")
MODES = ("shared", "coordinator")
COORDINATOR_IDS = {
    "search": "uavsurv/SearchCoordinator-v0",
    "observation": "uavsurv/ObservationCoordinator-v0",
}
SHAPING_KEYS = ("entropy", "confirm")
# Sections of a config file applied by the chosen algorithm / mode, in this order.
SECTIONS = ("algos", "modes")
# Algorithm arguments set by the script itself.
_RESERVED_ALGO_KWARGS = ("policy", "env", "seed", "device", "tensorboard_log", "verbose",
                         "policy_kwargs", "_init_setup_model")  # fmt: skip


@dataclass
class Args:
    """Arguments of a training run (see the module docstring for how they are resolved)."""

    env: str = "search"
    """``search`` or ``observation``."""
    mode: str = "shared"
    """``shared`` (parameter sharing over the vector env) or ``coordinator``."""
    algo: str = "ppo"
    """``ppo``, ``a2c``, ``dqn`` (shared mode only) or ``maskable_ppo`` (sb3-contrib's
    ``MaskablePPO`` with the env's action masks)."""
    config: str | None = None
    """YAML file the other values were read from (recorded, not re-read by :func:`main`)."""
    total_timesteps: int = 100_000
    """SB3 timesteps: agent-steps in shared mode, env steps in coordinator mode."""
    seed: int = 0
    """Seed of SB3/torch and base seed of the training episodes."""
    n_envs: int = 16
    """Parallel episodes."""
    out: str = "runs/default"
    """Output folder; it must be empty or new unless ``overwrite``."""
    overwrite: bool = False
    """Train into a non-empty ``out`` (its files are replaced)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Arguments of the ParallelEnv (``search_v0.parallel_env(**env_kwargs)``)."""
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    """Arguments of the SB3 algorithm (``learning_rate``, ``n_steps`` ...)."""
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    """SB3 ``policy_kwargs`` (``net_arch`` ...)."""
    obs_features: str = "flat"
    """Shared mode: ``flat``, ``ego`` (search) or ``marginal`` (observation), see
    :mod:`training.features`."""
    agent_id: bool | str = True
    """Shared mode: append the UAV's one-hot index to its input (``"scalar"``: one input
    ``i / 8``, the same length for every team size)."""
    ego_window: int = 0
    """``ego`` features: 0 for the ``(2L - 1) x (2W - 1)`` window, or an odd window side that
    makes the input independent of the grid (:mod:`training.features`)."""
    init_model: str | None = None
    """Start from this model's weights (a ``model.zip`` of the same algorithm and input) instead
    of fresh ones: a run continued (its steps count from 0 again; its budget adds to the first
    run's)."""
    mix: list[dict[str, Any]] = field(default_factory=list)
    """Shared mode: train on several env configurations at once, each ``env_kwargs``
    overrides plus its ``n_envs`` (:mod:`training.mix`); needs size-free inputs."""
    shaping: dict[str, float] = field(default_factory=dict)
    """Shared search mode: ``{"entropy": w_H, "confirm": w_C}`` potential-based shaping."""
    critic: str = "local"
    """Shared mode: ``local`` (SB3's critic on the UAV's own input) or ``central`` (a critic on
    the episode's global picture from ``state()``, decentralized actors; :mod:`training.mappo`)."""
    imitation: dict[str, Any] = field(default_factory=dict)
    """Shared mode: behaviour cloning of a scripted expert before PPO and an optional fading
    imitation loss beside it (keys and defaults: :data:`training.imitation.IMITATION_KEYS`;
    ``expert: DDI``; no ``expert``: off)."""
    eval_freq: int = 50_000
    """Timesteps between periodic evaluations (0: only at the end)."""
    eval_episodes: int = 100
    """Episodes per evaluation (seeds ``eval_seed ...``)."""
    eval_seed: int = 1_000_000_000
    """First evaluation seed, far from the training seeds."""
    eval_deterministic: bool = True
    """Greedy actions in the periodic evaluations (False: sampled from the policy)."""
    checkpoint_freq: int = 0
    """Timesteps between checkpoints (0: none)."""
    time_limit_minutes: float = 0.0
    """Stop training after this wall-clock time (0: none); the run is then saved and evaluated
    as if ``total_timesteps`` had been reached (``timing.json`` records the steps done)."""
    progress_bar: bool = True
    """Show SB3's progress bar (tqdm + rich)."""
    tensorboard: bool = True
    """Write TensorBoard logs to ``out/tb`` when tensorboard is importable."""
    device: str = "cpu"
    """Torch device."""
    torch_threads: int = 1
    """``torch.set_num_threads`` (the machine has 2 cores; the env step is numpy)."""
    verbose: int = 0
    """SB3 verbosity."""


FIELDS = {f.name: f for f in dataclasses.fields(Args)}
_DICT_FIELDS = ("env_kwargs", "algo_kwargs", "policy_kwargs", "shaping", "imitation")


# --------------------------------------------------------------------------- configuration


def _parse_value(text: str) -> Any:
    import yaml

    if text.strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    if text.strip().lower() in ("-inf", "-infinity"):
        return -math.inf
    return yaml.safe_load(text)


def _apply(values: dict[str, Any], updates: dict[str, Any], source: str) -> None:
    """Merge ``updates`` into ``values`` (dict fields are merged key by key)."""
    for key, value in updates.items():
        if key not in FIELDS:
            raise ValueError(
                f"unknown configuration key {key!r} in {source}; allowed: {sorted(FIELDS)}"
            )
        if key in _DICT_FIELDS:
            if value is None:
                value = {}
            if not isinstance(value, dict):
                raise ValueError(f"{key} in {source} must be a mapping, got {value!r}")
            values[key] = {**values.get(key, {}), **value}
        else:
            values[key] = value


def load_args(
    config: str | Path | None = None,
    sets: list[str] | tuple[str, ...] = (),
    **overrides: Any,
) -> Args:
    """Resolve the arguments: defaults, then ``config`` (YAML), ``overrides``, ``sets``.

    Args:
        config: YAML file of :class:`Args` fields (and optional ``algos``/``modes`` sections).
        sets: ``"key=value"`` strings; ``key`` may be dotted (``env_kwargs.n_uavs=3``).
        **overrides: :class:`Args` fields (``None`` values are ignored).

    Raises:
        ValueError: unknown key or malformed ``--set``.
    """
    import yaml

    values: dict[str, Any] = {}
    sections: dict[str, Any] = {}
    if config is not None:
        with open(config) as fh:
            data = yaml.safe_load(fh) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{config} must hold a mapping of configuration keys")
        for name in SECTIONS:
            sections[name] = data.pop(name, None) or {}
        _apply(values, data, str(config))
        values["config"] = str(config)
    explicit = {k: v for k, v in overrides.items() if v is not None}
    parsed_sets: dict[str, Any] = {}
    for item in sets:
        if "=" not in item:
            raise ValueError(f"--set expects key=value, got {item!r}")
        key, text = item.split("=", 1)
        key = key.strip()
        value = _parse_value(text)
        if "." in key:
            top, sub = key.split(".", 1)
            if top not in _DICT_FIELDS:
                raise ValueError(
                    f"--set {key}: only {list(_DICT_FIELDS)} take dotted keys, got {top!r}"
                )
            parsed_sets.setdefault(top, {})[sub] = value
        else:
            parsed_sets[key] = value
    # The algorithm and the mode pick their sections, so resolve them first.
    for name, key, choices in (("algos", "algo", None), ("modes", "mode", MODES)):
        chosen = parsed_sets.get(key, explicit.get(key, values.get(key, FIELDS[key].default)))
        table = sections.get(name) or {}
        if not isinstance(table, dict) or (choices and not set(table) <= set(choices)):
            raise ValueError(f"{name} in {config} must map {key} names to overrides")
        section = table.get(str(chosen).lower()) or {}
        _apply(values, section, f"{config} ({name}.{chosen})")
    _apply(values, explicit, "the arguments")
    _apply(values, parsed_sets, "--set")
    return Args(**values)


def env_arguments(env: str) -> list[str]:
    """Keyword arguments of the ParallelEnv of ``env``."""
    if env == "search":
        from uavsurv_envs.search.env import CooperativeSearchEnv as cls
    else:
        from uavsurv_envs.multiscale.env import MultiScaleObservationEnv as cls
    return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]


def check_args(args: Args) -> None:
    """Validate everything that can be checked before training starts.

    Raises:
        ValueError: with a message naming the bad value and what is allowed.
    """
    from .batched_policy import BATCHED_ALGOS

    if str(args.algo).lower() in BATCHED_ALGOS:  # MAPPO / IPPO: training.batched_ppo's checks
        from .batched_ppo import check_args as check_batched_args

        check_batched_args(args)
        return
    from .policy import ALGOS, algo_class

    if args.env not in ENVS:
        raise ValueError(f"env must be one of {list(ENVS)}, got {args.env!r}")
    if args.mode not in MODES:
        raise ValueError(f"mode must be one of {list(MODES)}, got {args.mode!r}")
    if not isinstance(args.algo, str) or args.algo.lower() not in ALGOS:
        raise ValueError(f"unknown algorithm {args.algo!r}; available: {sorted(ALGOS)}")
    if args.algo.lower() == "dqn" and args.mode == "coordinator":
        raise ValueError(
            "DQN needs a Discrete action space, but the coordinator's is MultiDiscrete "
            "(one move per UAV); use --mode shared or --algo ppo|a2c"
        )
    for name in ("total_timesteps", "n_envs", "eval_episodes", "torch_threads"):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    limit = args.time_limit_minutes
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit >= 0:
        raise ValueError(f"time_limit_minutes must be a number >= 0, got {limit!r}")
    for name in ("eval_freq", "checkpoint_freq", "seed", "eval_seed", "verbose"):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {args.out!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.overwrite:
        raise ValueError(
            f"out {args.out!r} is not empty (an earlier run?); choose another --out or pass "
            "--overwrite to replace its files"
        )
    allowed = env_arguments(args.env)
    unknown = sorted(set(args.env_kwargs) - set(allowed))
    if unknown:
        raise ValueError(f"unknown env_kwargs {unknown} for the {args.env} env; allowed: {allowed}")
    if args.env_kwargs.get("render_mode") is not None:
        raise ValueError("env_kwargs.render_mode must be None for training")
    from uavsurv_envs.vector import make_vector_env

    make_vector_env(args.env, 1, 0, **args.env_kwargs)  # validates the values
    cls = algo_class(args.algo)
    params = inspect.signature(cls.__init__).parameters
    accepted = [p for p in params if p not in ("self", *_RESERVED_ALGO_KWARGS)]
    bad = sorted(set(args.algo_kwargs) - set(accepted))
    if bad:
        raise ValueError(f"unknown algo_kwargs {bad} for {cls.__name__}; allowed: {accepted}")
    from .features import FEATURES

    if args.obs_features not in FEATURES:
        raise ValueError(f"obs_features must be one of {FEATURES}, got {args.obs_features!r}")
    if args.obs_features == "ego" and args.env != "search":
        raise ValueError("obs_features='ego' is for the search env only")
    if args.obs_features == "marginal" and args.env != "observation":
        raise ValueError("obs_features='marginal' is for the observation env only")
    from .mix import check_components, check_mix

    check_mix(args)
    if not args.mix:  # (a mix's components are checked by check_mix)
        check_components(dataclasses.asdict(args))
    if args.init_model is not None and not Path(args.init_model).is_file():
        raise ValueError(f"init_model {args.init_model!r} is not a file (a run's model.zip)")
    bad = sorted(set(args.shaping) - set(SHAPING_KEYS))
    if bad:
        raise ValueError(f"unknown shaping keys {bad}; allowed: {list(SHAPING_KEYS)}")
    if any(args.shaping.values()) and (args.env != "search" or args.mode != "shared"):
        raise ValueError("reward shaping is implemented for --env search --mode shared only")
    from .mappo import CRITICS

    if args.critic not in CRITICS:
        raise ValueError(f"critic must be one of {list(CRITICS)}, got {args.critic!r}")
    if args.critic == "central" and (args.mode != "shared" or args.algo.lower() == "dqn"):
        raise ValueError("critic='central' needs --mode shared and an actor-critic algorithm")
    from .imitation import imitation_settings

    imitation = imitation_settings(args.imitation)
    if imitation["expert"] is not None:
        if args.mode != "shared":
            raise ValueError("imitation is implemented for --mode shared only")
        if args.algo.lower() not in ("ppo", "a2c", "maskable_ppo"):
            raise ValueError(f"imitation needs an actor-critic algorithm, not {args.algo!r}")
        from .imitation import make_expert

        make_expert(imitation)  # validates the name and its arguments


# --------------------------------------------------------------------------- environments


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

        from .features import make_training_vec_env
        from .mix import component_cfg, components, make_concat_vec_env
        from .policy import _tuples, features_for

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

    from .mix import component_cfg, components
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
            means = {k: float(np.mean([s[k] for s in summaries])) for k in summaries[0]}
            summary = {"timesteps": float(self.num_timesteps), **means}
            if len(summaries) > 1:
                summary["episodes"] = float(sum(s["episodes"] for s in summaries))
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


def versions() -> dict[str, Any]:
    """Versions of Python and the libraries, and the git commit of the working tree if any."""
    import gymnasium
    import pettingzoo
    import stable_baselines3
    import torch

    import uavsurv_envs

    info: dict[str, Any] = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "uavsurv": uavsurv_envs.__version__,
    }
    # the checkout holding the code (``__file__`` is None when run as ``-m training.train``
    # through the checkout's alias of the installed package; uavsurv_envs sits beside training/)
    root = Path(uavsurv_envs.__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, timeout=5
        )
        if commit.returncode == 0:
            info["git_commit"] = commit.stdout.strip()
            info["git_dirty"] = bool(dirty.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def _yaml_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _yaml_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_yaml_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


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
        ValueError: invalid arguments (checked before anything is built or written).
    """
    from .batched_policy import BATCHED_ALGOS

    if str(args.algo).lower() in BATCHED_ALGOS:  # MAPPO / IPPO on the batched TorchRL env
        from .batched_ppo import main as batched_main

        return batched_main(args)
    check_args(args)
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
    }
    with open(out / "timing.json", "w") as fh:
        json.dump(timing, fh, indent=2)
    env.close()
    return {"final_eval": evaluator.rows[-1], "timing": timing, "out": str(out)}


def parse_args(argv: list[str] | None = None) -> Args:
    """Command line to :class:`Args` (flags override the YAML config; ``--set`` wins)."""
    parser = argparse.ArgumentParser(
        prog="python -m training.train", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--env", choices=ENVS)
    parser.add_argument("--mode", choices=MODES)
    parser.add_argument("--algo", help="ppo, a2c, dqn, maskable_ppo, mappo or ippo")
    parser.add_argument("--config", help="YAML file (training/configs/*.yaml)")
    parser.add_argument("--total-timesteps", type=int, dest="total_timesteps")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--n-envs", type=int, dest="n_envs", help="parallel episodes")
    parser.add_argument("--out", help="output folder (new or empty, unless --overwrite)")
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
    parser.add_argument("--eval-freq", type=int, dest="eval_freq")
    parser.add_argument("--eval-episodes", type=int, dest="eval_episodes")
    parser.add_argument("--checkpoint-freq", type=int, dest="checkpoint_freq")
    parser.add_argument(
        "--time-limit-minutes", type=float, dest="time_limit_minutes", help="wall-clock budget"
    )
    parser.add_argument("--verbose", type=int)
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
    ns = vars(parser.parse_args(argv))
    config = ns.pop("config")
    sets = ns.pop("sets")
    return load_args(config, sets, **ns)


def cli(argv: list[str] | None = None) -> int:
    """Entry point: parse, train, print the final evaluation."""
    try:
        args = parse_args(argv)
        result = main(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
