"""Checking a training run's resolved configuration without importing torch or building an env.

:func:`check_run` validates the values against every table (:mod:`training.run_keys`,
:mod:`training.algorithms`) and the relations between keys (a mode the algorithm supports, a
minibatch no larger than a rollout ...); :func:`check_env_kwargs` checks ``env_kwargs`` and a
``mix`` component's overrides with the env's own parameters (``uavsurv_envs.search.config.PARAMS``,
``uavsurv_envs.multiscale.config.PARAMS``); :func:`check_buffer_memory` bounds the rollout (or
replay) buffer by the machine's memory. The first bad value raises
:class:`training.config_rules.ConfigError`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .algorithms import ALGORITHMS, Algorithm
from .config_rules import ConfigError, check_table, did_you_mean, integer, with_defaults
from .features import TOKEN_IDS, size_free
from .run_keys import IMITATION_KEYS, MAX_EPISODES, RUN_KEYS, SHAPING_KEYS

# --------------------------------------------------------------------------- environments


def as_tuples(value: Any) -> Any:
    """YAML's lists as the tuples the env configs hold (nested too)."""
    if isinstance(value, list):
        return tuple(as_tuples(v) for v in value)
    return value


def env_params(env: str) -> tuple[Any, Any]:
    """``(PARAMS, config class)`` of ``env`` (``"search"`` or ``"observation"``)."""
    if env == "search":
        from uavsurv_envs.search.config import PARAMS, SearchConfig

        return PARAMS, SearchConfig
    from uavsurv_envs.multiscale.config import PARAMS, ObservationConfig

    return PARAMS, ObservationConfig


def env_arguments(env: str) -> list[str]:
    """The keyword arguments of the ParallelEnv of ``env``."""
    return [p.name for p in env_params(env)[0]]


def _failing_param(env: str, params: Sequence[Any], kwargs: Mapping[str, Any]) -> str | None:
    """The first parameter whose own check refuses its value (None: a relation between them)."""
    from uavsurv_envs import scenarios

    try:
        kwargs = scenarios.apply(env, kwargs)
    except ValueError:
        return "scenario"
    ctx: dict[str, Any] = {}
    for p in params:
        try:
            ctx[p.name] = p.check(p.name, kwargs.get(p.name, p.default), ctx)
        except (ValueError, TypeError):
            return p.name
    return None


def check_env_kwargs(env: str, kwargs: Mapping[str, Any], component: int | None = None) -> Any:
    """The env's validated config of ``kwargs`` (the env's PARAMS checks; no env is built).

    Args:
        env: ``"search"`` or ``"observation"``.
        kwargs: the env arguments (YAML lists are read as tuples).
        component: the index of a mix component (named ``mix[c]`` in the messages).

    Raises:
        ConfigError: an unknown argument (with the closest), or the env's message, named
            ``env_kwargs.NAME`` (``mix[c]: ...`` for a mix component).
    """
    params, config_class = env_params(env)
    names = [p.name for p in params]
    where = "env_kwargs" if component is None else f"mix[{component}]"
    unknown = sorted(str(k) for k in kwargs if k not in names)
    if unknown:
        place = f"for the {env} env" if component is None else f"in mix[{component}]"
        raise ConfigError(f"{where}.{unknown[0]}",
                          f"unknown env_kwargs {unknown} {place}{did_you_mean(unknown[0], names)};"
                          f" allowed: {names}")  # fmt: skip
    if kwargs.get("render_mode") is not None:
        raise ConfigError(f"{where}.render_mode", f"{where}.render_mode must be None for training")
    given = {k: as_tuples(v) for k, v in kwargs.items()}
    try:
        return config_class.create(**given)
    except (ValueError, TypeError) as exc:
        name = _failing_param(env, params, given)
        key = f"{where}.{name}" if name else where
        if component is not None:
            raise ConfigError(key, f"mix[{component}]: {exc}") from None
        raise ConfigError(key, f"{key}: {exc}") from None


# --------------------------------------------------------------------------- the run


def algo_kwargs_of(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The run's ``algo_kwargs`` completed with its algorithm's defaults."""
    return with_defaults(ALGORITHMS[cfg["algo"]].kwargs, cfg["algo_kwargs"])


def check_run(values: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a run's configuration (the fields of ``Args``) without building anything.

    Returns:
        The values normalised (numbers from strings, ``algo`` in lower case ...), every top-level
        key present; nested mappings keep only the keys given.

    Raises:
        ConfigError: the first bad key or value (module docstring).
    """
    cfg = with_defaults(RUN_KEYS, check_table(RUN_KEYS, values, "", "configuration keys"))
    algo = ALGORITHMS[cfg["algo"]]
    place = f" for {cfg['algo']}"
    cfg["algo_kwargs"] = check_table(algo.kwargs, cfg["algo_kwargs"], "algo_kwargs",
                                     "algo_kwargs", algo.reserved, place)  # fmt: skip
    cfg["policy_kwargs"] = check_table(
        algo.policy_kwargs, cfg["policy_kwargs"], "policy_kwargs", "policy_kwargs", None, place
    )
    cfg["shaping"] = check_table(SHAPING_KEYS, cfg["shaping"], "shaping", "shaping keys")
    cfg["imitation"] = check_table(IMITATION_KEYS, cfg["imitation"], "imitation", "imitation keys")
    cfg["mix"] = [_check_mix_entry(c, entry) for c, entry in enumerate(cfg["mix"])]
    _check_relations(cfg, algo)
    configs = [check_env_kwargs(cfg["env"], cfg["env_kwargs"])]
    if cfg["mix"]:
        configs = [check_env_kwargs(cfg["env"], {**cfg["env_kwargs"], **_overrides(entry)}, c)
                   for c, entry in enumerate(cfg["mix"])]  # fmt: skip
    _check_rollout(cfg, algo, rows(cfg, configs))
    _check_files(cfg)
    return cfg


def _overrides(entry: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in entry.items() if k != "n_envs"}


def _check_mix_entry(c: int, entry: Mapping[str, Any]) -> dict[str, Any]:
    entry = dict(entry)
    entry["n_envs"] = integer(1, MAX_EPISODES)(f"mix[{c}].n_envs", entry.get("n_envs"))
    return entry


def rows(cfg: Mapping[str, Any], configs: Sequence[Any]) -> int:
    """SB3 rows of the run: episodes x UAVs (shared mode, over a mix's components) or episodes
    (coordinator mode); ``configs`` are the components' env configs."""
    if cfg["mode"] != "shared":
        return int(cfg["n_envs"])
    if cfg["mix"]:
        return sum(int(e["n_envs"]) * int(c.n_uavs) for e, c in zip(cfg["mix"], configs,
                                                                       strict=True))  # fmt: skip
    return int(cfg["n_envs"]) * int(configs[0].n_uavs)


def _check_relations(cfg: dict[str, Any], algo: Algorithm) -> None:
    import importlib.util

    name, mode, shared = cfg["algo"], cfg["mode"], cfg["mode"] == "shared"
    if importlib.util.find_spec(algo.library) is None:
        pip = algo.library.replace("_", "-")
        raise ConfigError("algo", f"algo {name!r} needs the {pip} package, which is not "
                                  "installed (pip install 'uavsurv[train]')")  # fmt: skip
    if mode not in algo.modes:
        why = algo.modes_why or f"algo {name!r} trains in mode {' or '.join(algo.modes)} only"
        raise ConfigError("algo", why)
    env, features = cfg["env"], cfg["obs_features"]
    if features == "ego" and env != "search":
        raise ConfigError("obs_features", "obs_features='ego' is for the search env only")
    if features == "marginal" and env != "observation":
        raise ConfigError("obs_features", "obs_features='marginal' is for the observation env only")
    if shared and cfg["ego_window"] and features != "ego":
        raise ConfigError("ego_window", f"ego_window is for obs_features='ego', not {features!r}")
    if shared and cfg["global_pool"] and features != "ego":
        raise ConfigError("global_pool", f"global_pool is for obs_features='ego', not {features!r}")
    if cfg["blind"] and (env != "search" or not shared):
        raise ConfigError("blind", "blind is for the search env's channels in --mode shared, got "
                                   f"env {env!r}, mode {mode!r}")  # fmt: skip
    if cfg["belief"] != "probability" and (env != "search" or not shared):
        raise ConfigError("belief", f"belief={cfg['belief']!r} is for the search env's map in "
                                    f"--mode shared, got env {env!r}, mode {mode!r}")  # fmt: skip
    if cfg["critic"] == "set":
        raise ConfigError("critic", "critic='set' is the batched trainer's (algo: mappo)")
    if cfg["cell_rank"]:
        raise ConfigError("cell_rank", "cell_rank is the batched trainer's (algo: mappo "
                                       "or ippo, agent_id 'token' or 'ranked_token')")  # fmt: skip
    if cfg["agent_id"] in TOKEN_IDS:
        raise ConfigError("agent_id", f"agent_id={cfg['agent_id']!r} is the batched trainer's "
                                      "(algo: mappo or ippo)")  # fmt: skip
    if cfg["critic"] == "central" and (not shared or not algo.actor_critic):
        raise ConfigError(
            "critic", "critic='central' needs --mode shared and an actor-critic algorithm"
        )
    if any(cfg["shaping"].values()) and (env != "search" or not shared):
        raise ConfigError("shaping", "reward shaping is implemented for --env search --mode shared "
                                     "only (set its weights to 0)")  # fmt: skip
    if cfg["imitation"].get("expert") is not None:
        if not shared:
            raise ConfigError("imitation.expert", "imitation is implemented for --mode shared only")
        if not algo.actor_critic:
            raise ConfigError(
                "imitation.expert", f"imitation needs an actor-critic algorithm, not {name!r}"
            )
    if cfg["mix"]:
        if not shared:
            raise ConfigError("mix", "mix is implemented for --mode shared only")
        if cfg["critic"] != "local":
            raise ConfigError("mix", "mix needs critic='local' (the central critic's input has "
                                     "the length of one env's)")  # fmt: skip
        if not size_free(cfg):
            raise ConfigError("mix", "mix needs size-free inputs: obs_features 'ego' with an "
                                     "ego_window > 0 and agent_id 'scalar', 'token', "
                                     "'ranked_token' or false (training/features.py)")  # fmt: skip
        total = sum(e["n_envs"] for e in cfg["mix"])
        if total > MAX_EPISODES:
            raise ConfigError("mix", f"mix: the components' n_envs add up to {total:,}, more than "
                                     f"{MAX_EPISODES:,} episodes at once")  # fmt: skip
    if cfg["progress_bar"]:
        missing = [m for m in ("tqdm", "rich") if importlib.util.find_spec(m) is None]
        if missing:
            raise ConfigError("progress_bar", f"progress_bar needs {' and '.join(missing)} "
                                              "(pip install 'uavsurv[train]'), or pass "
                                              "--no-progress-bar")  # fmt: skip


def _check_rollout(cfg: Mapping[str, Any], algo: Algorithm, n_rows: int) -> None:
    kwargs = algo_kwargs_of(cfg)
    if algo.on_policy and "n_steps" in kwargs:
        rollout = int(kwargs["n_steps"]) * n_rows
        text = f"n_steps x rows = {kwargs['n_steps']} x {n_rows} = {rollout:,}"
        if rollout < 2:
            raise ConfigError(
                "algo_kwargs.n_steps",
                f"algo_kwargs.n_steps: a rollout needs at least 2 steps ({text})",
            )
        if "batch_size" in kwargs and kwargs["batch_size"] > rollout:
            raise ConfigError("algo_kwargs.batch_size",
                              f"algo_kwargs.batch_size {kwargs['batch_size']:,} is larger than a "
                              f"rollout ({text}); lower it or raise n_steps or n_envs")  # fmt: skip
    if not algo.on_policy and "buffer_size" in kwargs:
        if kwargs["batch_size"] > kwargs["buffer_size"]:
            raise ConfigError("algo_kwargs.batch_size",
                              f"algo_kwargs.batch_size {kwargs['batch_size']:,} is larger than "
                              f"algo_kwargs.buffer_size {kwargs['buffer_size']:,}")  # fmt: skip
        if kwargs["learning_starts"] >= cfg["total_timesteps"]:
            raise ConfigError("algo_kwargs.learning_starts",
                              f"algo_kwargs.learning_starts {kwargs['learning_starts']:,} is not "
                              f"below total_timesteps {cfg['total_timesteps']:,}: the run would "
                              "never update")  # fmt: skip


def _nearest_existing(path: Path) -> Path:
    for parent in (path, *path.parents):
        if parent.exists():
            return parent
    return Path(".")


def _check_files(cfg: Mapping[str, Any]) -> None:
    import os
    import zipfile

    out = Path(cfg["out"])
    if out.exists() and not out.is_dir():
        raise ConfigError("out", f"out {cfg['out']!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not cfg["overwrite"]:
        raise ConfigError("out", f"out {cfg['out']!r} is not empty (an earlier run?); choose "
                                 "another --out or pass --overwrite to replace its "
                                 "files")  # fmt: skip
    base = _nearest_existing(out.absolute())
    if not base.is_dir():
        raise ConfigError("out", f"out {cfg['out']!r} cannot be created: {str(base)!r} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ConfigError("out", f"out {cfg['out']!r} cannot be created: {str(base)!r} is not "
                                 "writable")  # fmt: skip
    model = cfg["init_model"]
    if model is not None:
        if not Path(model).is_file():
            raise ConfigError(
                "init_model", f"init_model {model!r} is not a file (a run's model.zip)"
            )
        if not zipfile.is_zipfile(model):
            raise ConfigError(
                "init_model", f"init_model {model!r} is not a saved model (a run's model.zip)"
            )


def physical_memory() -> int | None:
    """Bytes of memory of this machine (None where the OS does not say)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def check_buffer_memory(cfg: Mapping[str, Any], n_rows: int, input_dim: int,
                        memory: int | None = None) -> None:  # fmt: skip
    """The algorithm's buffer fits in ``memory`` (default: :func:`physical_memory`).

    An on-policy rollout holds ``n_steps x rows`` float32 rows of the input and about 8 more
    numbers (action, reward, value, log-probability, return, advantage, start flag, plus the
    action mask of a masked algorithm); a replay buffer ``min(buffer_size, total_timesteps)``
    rows of two inputs (before and after the step) and the rest. The estimate is a lower bound
    of the run's memory (the vector env and the network come on top).

    Raises:
        ConfigError: the estimate exceeds ``memory``.
    """
    algo = ALGORITHMS[cfg["algo"]]
    kwargs = algo_kwargs_of(cfg)
    memory = physical_memory() if memory is None else memory
    extra = 8 + (14 if algo.masked else 0)  # the observation env has 14 moves, search 5
    if algo.on_policy and "n_steps" in kwargs:
        n, width, key = int(kwargs["n_steps"]) * n_rows, input_dim + extra, "n_envs"
        what = f"the rollout buffer (n_steps {kwargs['n_steps']:,} x {n_rows:,} rows"
    elif "buffer_size" in kwargs:
        n = min(int(kwargs["buffer_size"]), int(cfg["total_timesteps"]))
        width, key = 2 * input_dim + extra, "algo_kwargs.buffer_size"
        what = f"the replay buffer ({n:,} rows"
    else:
        return
    need = 4 * n * width
    if memory and need > memory:
        raise ConfigError(key, f"{key}: {what} of {width:,} numbers) needs about "
                               f"{need / 2**30:,.1f} GiB, more than this machine's "
                               f"{memory / 2**30:,.1f} GiB; lower n_steps, n_envs or "
                               "buffer_size")  # fmt: skip
