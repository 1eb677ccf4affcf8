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

from . import batched_schema, schema  # noqa: F401  (batched_schema registers mappo and ippo)
from .runinfo import _yaml_safe, versions  # run-folder metadata (also training.train.versions)
from .schema import DICT_KEYS, ENVS, MODES, SECTIONS, ConfigError

COORDINATOR_IDS = {
    "search": "uavsurv/SearchCoordinator-v0",
    "observation": "uavsurv/ObservationCoordinator-v0",
}
try:
    from ..baselines._alias import command_name
except ImportError:  # a checkout's top-level ``training`` without an installation
    from baselines._alias import command_name

PROG = command_name("training.train", "uavsurv-train")
"""The command's name where uavsurv is installed (also ``python -m uavsurv.training.train``;
``python -m training.train`` in a bare checkout): its usage line and the start of its error
messages (``uavsurv-train: error: ...``)."""

CONFIGS = Path(__file__).resolve().parent / "configs"
"""The shipped configs (package data of the wheel), which ``--config NAME`` names."""


def shipped_configs() -> dict[str, Path]:
    """The shipped configs by name (``search`` for ``configs/search.yaml``), sorted."""
    return {path.stem: path for path in sorted(CONFIGS.glob("*.yaml"))}


def config_path(config: str | Path) -> Path:
    """The file of ``--config``: a path to a YAML file, or the name of a shipped config
    (``search`` or ``search.yaml``) when no such file exists.

    Raises:
        ConfigError: neither a file nor a shipped config.
    """
    file = Path(config)
    if file.exists() or len(file.parts) > 1:
        return file  # a path (missing ones are _read_config's error)
    shipped = shipped_configs()
    name = file.name.removesuffix(".yaml")
    if name in shipped:
        return shipped[name]
    hint = schema.did_you_mean(name, list(shipped))
    raise ConfigError(
        "config",
        f"config {str(config)!r} is neither a file nor a shipped config{hint}; "
        f"shipped: {', '.join(shipped)} (--list-configs)",
    )


def list_configs() -> str:
    """One line per shipped config: its name and the first line of its header comment."""
    shipped = shipped_configs()
    width = max(map(len, shipped), default=0)
    lines = []
    for name, path in shipped.items():
        first = next((line for line in path.read_text().splitlines() if line.strip()), "")
        about = first.lstrip("#").strip() if first.startswith("#") else ""
        lines.append(f"{name:<{width}}  {about}".rstrip())
    return "\n".join(lines)


Args = schema.make_args_class(__name__)
"""The arguments of a run: one field per key of :data:`training.schema.RUN_KEYS` (its default,
bounds and doc are there)."""
FIELDS = {f.name: f for f in dataclasses.fields(Args)}


# --------------------------------------------------------------------------- configuration


def _parse_value(text: str) -> Any:
    import yaml

    if text.strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    if text.strip().lower() in ("-inf", "-infinity"):
        return -math.inf
    return yaml.safe_load(text)


def _yaml_problem(exc: Exception) -> str:
    """One line of a YAML error: the problem and where."""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
    mark = getattr(exc, "problem_mark", None)
    return f"{problem} (line {mark.line + 1}, column {mark.column + 1})" if mark else problem


def _read_config(path: str | Path) -> dict[str, Any]:
    """The mapping of a YAML config file.

    Raises:
        ConfigError: missing or unreadable file, invalid YAML, not a mapping.
    """
    import yaml

    name = str(path)
    file = Path(path)
    if not file.exists():
        raise ConfigError("config", f"config file {name!r} does not exist")
    if file.is_dir():
        raise ConfigError("config", f"config {name!r} is a folder, not a YAML file")
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("config", f"config {name!r} cannot be read: {exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        problem = _yaml_problem(exc)
        raise ConfigError("config", f"config {name} is not valid YAML: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("config", f"config {name} must hold a mapping of configuration keys, "
                                    f"not a {type(data).__name__}")  # fmt: skip
    return data


def _apply(values: dict[str, Any], origins: dict[str, str], updates: Mapping[str, Any],
           source: str) -> None:  # fmt: skip
    """Merge ``updates`` into ``values`` (dict fields key by key); ``origins`` records which
    source gave each key (``algo_kwargs.n_steps``) for the error messages."""
    for key, value in updates.items():
        if key not in FIELDS:
            hint = schema.did_you_mean(str(key), FIELDS) or _nested_hint(str(key))
            raise ConfigError(str(key), f"{source}: unknown configuration key {key!r}{hint}; "
                                        f"allowed: {sorted(FIELDS)}")  # fmt: skip
        if key in DICT_KEYS:
            if value is None:
                value = {}
            if not isinstance(value, dict):
                raise ConfigError(key, f"{source}: {key} must be a mapping, got {value!r}")
            values[key] = {**values.get(key, {}), **value}
            origins.update({f"{key}.{sub}": source for sub in value})
        else:
            values[key] = value
        origins[key] = source


def _nested_hint(key: str) -> str:
    """`` (did you mean algo_kwargs.learning_rate?)`` for a nested key given at the top level."""
    tables = []
    for algo in schema.ALGORITHMS.values():
        tables += [("algo_kwargs", [k.name for k in algo.kwargs]),
                   ("policy_kwargs", [k.name for k in algo.policy_kwargs])]  # fmt: skip
    tables += [("env_kwargs", schema.env_arguments(env)) for env in ENVS]
    tables += [("shaping", [k.name for k in schema.SHAPING_KEYS]),
               ("imitation", [k.name for k in schema.IMITATION_KEYS])]  # fmt: skip
    for parent, names in tables:
        if key in names:
            return f" (did you mean {parent}.{key}?)"
    return ""


def _parse_sets(sets: list[str] | tuple[str, ...]) -> list[tuple[str, str, Any]]:
    """``(key, source, value)`` of each ``--set key=value``.

    Raises:
        ConfigError: no ``=``, a dotted key into a non-mapping, a value that is not YAML.
    """
    import yaml

    out = []
    for item in sets:
        source = f"--set {item}"
        if "=" not in item:
            raise ConfigError("set", f"--set expects key=value, got {item!r}")
        key, text = item.split("=", 1)
        key = key.strip()
        try:
            value = _parse_value(text)
        except yaml.YAMLError as exc:
            raise ConfigError(key, f"{source}: the value is not valid YAML: "
                                   f"{_yaml_problem(exc)}") from None  # fmt: skip
        if "." in key and key.split(".", 1)[0] not in DICT_KEYS:
            raise ConfigError(key, f"--set {key}: only {list(DICT_KEYS)} take dotted keys, got "
                                   f"{key.split('.', 1)[0]!r}")  # fmt: skip
        out.append((key, source, value))
    return out


def resolve(
    config: str | Path | None = None,
    sets: list[str] | tuple[str, ...] = (),
    sources: Mapping[str, str] | None = None,
    **overrides: Any,
) -> tuple[Args, dict[str, str]]:
    """:func:`load_args`, and which source gave each key (``"config x.yaml"``, ``"--seed"``,
    ``"--set n_envs=5"``): the command line names it in its error messages.

    Args:
        sources: the name of each override's source (default ``"the arguments"``).
    """
    values: dict[str, Any] = {}
    origins: dict[str, str] = {}
    sections: dict[str, Any] = {}
    if config is not None:
        data = _read_config(config_path(config))
        for name in SECTIONS:
            sections[name] = data.pop(name, None) or {}
        _apply(values, origins, data, f"config {config}")
        values["config"] = str(config)
        origins["config"] = f"config {config}"
    explicit = {k: v for k, v in overrides.items() if v is not None}
    parsed_sets = _parse_sets(sets)
    # The algorithm and the mode pick their sections, so resolve them first.
    choices = {"algos": list(schema.ALGORITHMS), "modes": list(MODES)}
    for name, key in (("algos", "algo"), ("modes", "mode")):
        chosen = explicit.get(key, values.get(key, FIELDS[key].default))
        chosen = next((v for k, _, v in reversed(parsed_sets) if k == key), chosen)
        table = sections.get(name) or {}
        if not isinstance(table, dict):
            raise ConfigError(name, f"config {config}: {name} must map {key} names to "
                                    f"overrides, got {table!r}")  # fmt: skip
        for section, body in table.items():
            if section not in choices[name]:
                hint = schema.did_you_mean(str(section), choices[name])
                raise ConfigError(name, f"config {config}: {name}: unknown {key} {section!r}"
                                        f"{hint}; available: {choices[name]}")  # fmt: skip
            if body is not None and not isinstance(body, dict):
                raise ConfigError(name, f"config {config}: {name}.{section} must be a mapping "
                                        f"of configuration keys, got {body!r}")  # fmt: skip
        section = table.get(str(chosen).lower()) or {}
        _apply(values, origins, section, f"config {config} ({name}.{str(chosen).lower()})")
    for key, value in explicit.items():
        _apply(values, origins, {key: value}, (sources or {}).get(key, "the arguments"))
    for key, source, value in parsed_sets:
        top = key.split(".", 1)[0]
        update = {top: {key.split(".", 1)[1]: value}} if "." in key else {key: value}
        _apply(values, origins, update, source)
    return Args(**values), origins


def load_args(
    config: str | Path | None = None,
    sets: list[str] | tuple[str, ...] = (),
    **overrides: Any,
) -> Args:
    """Resolve the arguments: defaults, then ``config`` (YAML), ``overrides``, ``sets``.

    Values are checked by :func:`check_args` (which :func:`main` calls first), not here.

    Args:
        config: YAML file of :class:`Args` fields (and optional ``algos``/``modes`` sections).
        sets: ``"key=value"`` strings; ``key`` may be dotted (``env_kwargs.n_uavs=3``).
        **overrides: :class:`Args` fields (``None`` values are ignored).

    Raises:
        ConfigError: a missing or invalid config file, an unknown key (with the closest valid
            one), a malformed ``--set``.
    """
    return resolve(config, sets, **overrides)[0]


def check_args(args: Args) -> Args:
    """Validate everything that can be checked before training starts; nothing is written.

    First every value against :mod:`training.schema` (no env built, no torch imported), then
    what needs the env's spaces or the baselines (shared mode): each component's input
    features on a probe vector env of one episode, the rollout buffer against the machine's
    memory, the imitation expert, and an ``init_model``'s input against this run's (from its
    ``config.yaml``).

    Returns:
        The arguments with their values normalised (``"3e-4"`` read as a number ...).

    Raises:
        ConfigError: with a message naming the key, the bad value and what is allowed.
    """
    from .batched_policy import BATCHED_ALGOS

    if str(args.algo).lower() in BATCHED_ALGOS:  # MAPPO / IPPO: training.batched_ppo's checks
        from .batched_ppo import check_args as check_batched_args

        return check_batched_args(args, check_common=_check_common)
    return _check_common(args)


def _check_common(args: Args) -> Args:
    """:func:`check_args` of the SB3 path: the schema, the components' features, the buffer's
    memory, the expert and ``init_model`` (the batched trainer calls it with its own rollout
    length, so :mod:`training.batched_ppo` does not import this script)."""
    checked = Args(**schema.check_run(dataclasses.asdict(args)))
    cfg = dataclasses.asdict(checked)
    from .mix import check_components

    features = check_components(cfg)
    if features:
        n_rows = sum(n_envs * f.n_uavs for f, n_envs in features)
        schema.check_buffer_memory(cfg, n_rows, features[0][0].dim)
    if cfg["imitation"].get("expert") is not None:
        _check_expert(cfg)
    if cfg["init_model"] is not None and features:
        _check_init_model(cfg, features[0][0].dim)
    return checked


def _check_expert(cfg: Mapping[str, Any]) -> None:
    """The imitation expert exists and can play every component's env."""
    from .imitation import imitation_settings, make_expert
    from .mix import components

    settings = imitation_settings(cfg["imitation"])
    try:
        expert = make_expert(settings)
    except ValueError as exc:
        raise ConfigError("imitation.expert", f"imitation.expert: {exc}") from None
    for kwargs, _, _ in components(cfg):
        try:
            expert.env_kwargs({k: schema.as_tuples(v) for k, v in kwargs.items()})
        except ValueError as exc:
            name = settings["expert"]
            raise ConfigError("imitation.expert", f"imitation.expert {name!r} cannot play the "
                                                  f"training env: {exc}") from None  # fmt: skip


def _check_init_model(cfg: Mapping[str, Any], dim: int) -> None:
    """An ``init_model`` of another algorithm, critic or input length is refused (when its
    run's ``config.yaml`` says; :func:`_load_weights` compares the spaces again)."""
    from .mix import component_cfg
    from .policy import features_for, read_run

    try:
        _, saved = read_run(cfg["init_model"])
    except (FileNotFoundError, ValueError):
        return
    path = cfg["init_model"]
    if str(saved.get("algo", "")).lower() != cfg["algo"]:
        raise ConfigError("init_model", f"init_model {path!r} is a {saved.get('algo')!r} model, "
                                        f"this run trains {cfg['algo']!r}")  # fmt: skip
    if saved.get("critic", "local") != cfg["critic"]:
        raise ConfigError("init_model", f"init_model {path!r} has critic "
                                        f"{saved.get('critic', 'local')!r}, this run "
                                        f"{cfg['critic']!r}")  # fmt: skip
    try:
        features = features_for(component_cfg(saved, saved["env_kwargs"]))
    except (KeyError, TypeError, ValueError):
        return
    if features is not None and features.dim != dim:
        raise ConfigError("init_model", f"init_model {path!r} has observation_space of "
                                        f"{features.dim} inputs (its config.yaml), this run "
                                        f"{dim}")  # fmt: skip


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
