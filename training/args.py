"""The arguments of a training run: defaults, the YAML config, the flags and ``--set``, and every
check made before anything is built or written (:func:`check_args`).

The configuration rules are those of :mod:`training.train` (its module docstring): every key is
defined once in :mod:`training.schema`, :class:`Args` is built from it. This module imports
no trainer at module level (the batched trainer's own checks are imported when a mappo/ippo
run is checked), so the command (:mod:`training.train`, which re-exports every name) and
tools that read run arguments (benchmarks) share it without import cycles.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import batched_schema, schema  # noqa: F401  (batched_schema registers mappo and ippo)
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
