"""Every key a training run accepts, defined once: its type, bounds, default and one line of doc.

:data:`RUN_KEYS` are the top-level keys of a config file, of ``--set KEY=VALUE`` and the fields
of :class:`training.train.Args` (built from them by :func:`make_args_class`). The nested mappings
have tables of their own: :data:`SHAPING_KEYS`, :data:`IMITATION_KEYS`, and per algorithm its
``algo_kwargs`` and ``policy_kwargs`` in :data:`ALGORITHMS`, the one registry of ``algo`` values
(a new algorithm is one :func:`register_algorithm` call). ``env_kwargs`` and a ``mix``
component's overrides are the env's own parameters (``uavsurv_envs.search.config.PARAMS``,
``uavsurv_envs.multiscale.config.PARAMS``), checked by the env's config without building an env.

:func:`check_run` validates a resolved configuration against all of them and the relations
between keys (a mode the algorithm supports, a minibatch no larger than a rollout ...), without
importing torch or building an env. The first bad value raises :class:`ConfigError`: its
message names the dotted key, what is allowed and the value
(``algo_kwargs.n_steps must be an integer >= 1, at most 1,048,576, got -128``) and its ``key``
lets the command line say which file or flag gave the value. An unknown key gets the closest
valid one ("did you mean"). :func:`help_text` writes the tables for ``--help``.

Bounds chosen here, not by the libraries:
    * ``n_envs``, ``eval_episodes``, a mix component's ``n_envs`` and the mix's total: at most
      :data:`MAX_EPISODES` = 65,536 episodes at once. Every array of the vector env and of the
      batched evaluation has a leading episode axis, allocated when it is built: 65,536
      episodes of the default 10 x 10 search with 2 UAVs take about 1.1 GiB (18 kB each,
      measured after a reset) before any rollout buffer, larger grids and teams more. That is
      about 2,000 times the shipped configs' 16 to 40 episodes (512 for the batched trainer)
      and far beyond what a few cores step in useful time.
      :func:`check_buffer_memory` then bounds the rollout (or replay) buffer by the machine's
      memory, the allocation that grows with ``n_steps`` and the input length too.
    * ``n_steps``: at most 2**20 steps per rollout and row (SB3's default is 2,048).
    * ``seed``: at most 2**32 - 1 (SB3 seeds numpy's legacy generator, which refuses more);
      ``eval_seed``: at most 2**61 (the vector env's seeds stay below 2**62 with the mix's
      offsets and the episodes played).
    * ``torch_threads``: at most 256.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
import numbers
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .features import AGENT_IDS, FEATURES, check_agent_id, check_ego_window, size_free
from .mappo import CRITICS

ENVS = ("search", "observation")
MODES = ("shared", "coordinator")
SECTIONS = ("algos", "modes")
"""Sections of a config file applied by the chosen algorithm / mode, in this order."""
DICT_KEYS = ("env_kwargs", "algo_kwargs", "policy_kwargs", "shaping", "imitation")
"""Top-level keys that are mappings, merged key by key (``--set env_kwargs.n_uavs=3``)."""
MAX_EPISODES = 65_536
MAX_N_STEPS = 2**20
MAX_SEED = 2**32 - 1
MAX_EVAL_SEED = 2**61
MAX_TORCH_THREADS = 256


class ConfigError(ValueError):
    """A configuration value that is not allowed.

    Attributes:
        key: its dotted path (``algo_kwargs.n_steps``, ``mix[1].n_envs``, ``config``).
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


# --------------------------------------------------------------------------- rules


_INVALID = object()
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


class Rule:
    """What a value may be: ``text`` completes "KEY must be ...", ``convert`` returns the value
    normalised (``"3e-4"``, which PyYAML reads as a string, becomes 0.0003) or ``_INVALID``."""

    def __init__(self, text: str | Callable[[], str], convert: Callable[[Any], Any],
                 choices: Callable[[], Sequence[Any]] | None = None) -> None:  # fmt: skip
        self._text, self.convert, self._choices = text, convert, choices

    @property
    def text(self) -> str:
        return self._text() if callable(self._text) else self._text

    def __call__(self, key: str, value: Any) -> Any:
        out = self.convert(value)
        if out is _INVALID:
            hint = did_you_mean(value, self._choices()) if self._choices else ""
            raise ConfigError(key, f"{key} must be {self.text}, got {value!r}{hint}")
        return out


def did_you_mean(value: Any, names: Iterable[Any]) -> str:
    """`` (did you mean 'x'?)`` for the name closest to ``value``, or ``""``."""
    strings = [str(n) for n in names if isinstance(n, str)]
    if not isinstance(value, str) or not strings:
        return ""
    lower = {s.lower(): s for s in strings}
    close = difflib.get_close_matches(value.lower(), list(lower), n=1)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
        return float(value)
    return None


def integer(low: int | None = None, high: int | None = None) -> Rule:
    """An integer in ``[low, high]`` (integral floats and numeric strings are converted)."""
    text = "an integer" + (f" >= {low}" if low is not None else "")
    text += f", at most {high:,}" if high is not None else ""

    def convert(value: Any) -> Any:
        if isinstance(value, bool):
            return _INVALID
        if isinstance(value, numbers.Integral):
            n = int(value)
        elif isinstance(value, str) and re.fullmatch(r"\s*[-+]?\d+\s*", value):
            n = int(value)
        else:
            x = _number(value)
            if x is None or not math.isfinite(x) or x != int(x):
                return _INVALID
            n = int(x)
        if (low is not None and n < low) or (high is not None and n > high):
            return _INVALID
        return n

    return Rule(text, convert)


def real(low: float | None = None, high: float | None = None, *, low_open: bool = False,
         high_open: bool = False) -> Rule:  # fmt: skip
    """A finite number within the bounds (numeric strings such as ``"3e-4"`` are converted)."""
    if low is not None and high is not None:
        text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    elif low is not None:
        text = f"a number {'>' if low_open else '>='} {low:g}"
    elif high is not None:
        text = f"a number {'<' if high_open else '<='} {high:g}"
    else:
        text = "a finite number"

    def convert(value: Any) -> Any:
        x = _number(value)
        if x is None or not math.isfinite(x):
            return _INVALID
        if low is not None and (x < low or (low_open and x == low)):
            return _INVALID
        if high is not None and (x > high or (high_open and x == high)):
            return _INVALID
        return x

    return Rule(text, convert)


def boolean() -> Rule:
    """``true`` or ``false`` (not 0, 1 or a string)."""
    return Rule("true or false", lambda v: bool(v) if type(v).__name__ in ("bool", "bool_")
                else _INVALID)  # fmt: skip


def choice(values: Sequence[Any] | Callable[[], Sequence[Any]], text: str | None = None,
           lower: bool = False) -> Rule:  # fmt: skip
    """One of ``values`` (a callable: read at each check, for a registry that grows)."""
    get = values if callable(values) else (lambda: values)

    def convert(value: Any) -> Any:
        if lower and isinstance(value, str):
            value = value.lower()
        for v in get():
            if value == v and type(value) is type(v):
                return v
        return _INVALID

    return Rule(text or (lambda: f"one of {list(get())}"), convert, get)


def optional(rule: Rule) -> Rule:
    """``null`` or ``rule``."""
    return Rule(lambda: f"null or {rule.text}", lambda v: None if v is None else rule.convert(v))


def text() -> Rule:
    """A non-empty string."""
    return Rule("a non-empty string", lambda v: v if isinstance(v, str) and v.strip() else _INVALID)


def mapping() -> Rule:
    """A mapping (``null`` is an empty one)."""
    return Rule("a mapping", lambda v: {} if v is None else dict(v) if isinstance(v, Mapping)
                else _INVALID)  # fmt: skip


def _widths(value: Any) -> Any:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        return _INVALID
    out = [integer(1).convert(v) for v in value]
    return _INVALID if any(w is _INVALID for w in out) else out


def net_arch(split: bool) -> Rule:
    """Hidden layer widths: a list, or (``split``) ``{pi: [...], vf: [...]}`` per network."""
    text = "a list of layer widths (integers >= 1)"

    def convert(value: Any) -> Any:
        if split and isinstance(value, Mapping):
            if not set(value) <= {"pi", "vf"}:
                return _INVALID
            out = {k: _widths(v) for k, v in value.items()}
            return _INVALID if any(v is _INVALID for v in out.values()) else out
        return _widths(value)

    return Rule(text + (" or {pi: [...], vf: [...]}" if split else ""), convert)


def _converted(check: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def convert(value: Any) -> Any:
        try:
            return check(value)
        except ValueError:
            return _INVALID

    return convert


_DEVICE = re.compile(r"(cpu|auto|mps|cuda(:\d+)?)")


# --------------------------------------------------------------------------- keys


@dataclass(frozen=True)
class Key:
    """One configuration key: its name, default, what it may be and one line of doc."""

    name: str
    default: Any
    rule: Rule
    doc: str


def check_table(keys: Sequence[Key], values: Mapping[str, Any], where: str, what: str,
                reserved: Mapping[str, str] | None = None,
                place: str = "") -> dict[str, Any]:  # fmt: skip
    """``values`` checked against ``keys`` (the given keys only, normalised).

    Args:
        keys: the table.
        values: the mapping to check.
        where: its dotted path (``"imitation"``; ``""`` at the top level).
        what: its name in the unknown-key message (``"imitation keys"``).
        reserved: names that exist but may not be set, with the reason.
        place: said after the unknown keys (``" for ppo"``).

    Raises:
        ConfigError: an unknown or reserved key (with the closest valid one), or a bad value.
    """
    by_name = {k.name: k for k in keys}
    for name in values:
        if name in by_name:
            continue
        path = f"{where}.{name}" if where else str(name)
        if reserved and name in reserved:
            raise ConfigError(path, f"{path} cannot be set here: {reserved[name]}")
        unknown = sorted(str(n) for n in values if n not in by_name)
        hint = did_you_mean(unknown[0], by_name)
        raise ConfigError(path, f"unknown {what} {unknown}{place}{hint}; allowed: "
                               f"{sorted(by_name)}")  # fmt: skip
    return {
        name: by_name[name].rule(f"{where}.{name}" if where else name, value)
        for name, value in values.items()
    }


def with_defaults(keys: Sequence[Key], values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` completed with the defaults of ``keys``."""
    return {**{k.name: copy.deepcopy(k.default) for k in keys}, **values}


SHAPING_KEYS: tuple[Key, ...] = (
    Key("entropy", 0.0, real(0.0),
        "w_H: weight of the information gathered, 1 - mean cell entropy."),
    Key("confirm", 0.0, real(0.0),
        "w_C: weight of the log-odds progress of the most advanced cell towards theta_plus."),
)  # fmt: skip
"""``shaping:`` (shared search mode), potential-based (:mod:`training.features`)."""

IMITATION_KEYS: tuple[Key, ...] = (
    Key("expert", None, optional(text()),
        "the scripted planner cloned (a baselines.base.make_policy name, e.g. DDI); null: off."),
    Key("expert_kwargs", {}, mapping(), "keyword arguments of the expert policy."),
    Key("episodes", 500, integer(1), "expert episodes played on the training env."),
    Key("epochs", 10, integer(0), "passes of behaviour cloning over the demonstrations."),
    Key("batch_size", 512, integer(1), "pairs per cloning minibatch."),
    Key("learning_rate", 1e-3, real(0.0, low_open=True), "Adam's step size while cloning."),
    Key("value_coef", 0.5, real(0.0), "weight of the critic's loss on the expert's returns."),
    Key("loss_coef", 0.0, real(0.0),
        "imitation loss beside PPO's at the start (0: none), fading linearly ..."),
    Key("fade_timesteps", 1_000_000, integer(1), "... to 0 over these timesteps."),
    Key("steps_per_rollout", 4, integer(0), "imitation minibatch steps after each rollout."),
    Key("class_weights", "none", choice(("none", "balanced"), "'none' or 'balanced'"),
        "'balanced': each move's pairs weighted by the inverse of its share."),
)  # fmt: skip
"""``imitation:`` (shared mode): cloning a scripted expert (:mod:`training.imitation`)."""


# --------------------------------------------------------------------------- algorithms


@dataclass(frozen=True)
class Algorithm:
    """One value of ``algo``: what the checks and the help need to know about it.

    Attributes:
        name: the config's name (lower case).
        doc: one line.
        library: the module that provides it (its presence is checked without importing it).
        kwargs: its ``algo_kwargs``, with the library's defaults.
        policy_kwargs: its ``policy_kwargs``.
        reserved: arguments of the library's class a config may not set, with the reason.
        modes: the modes it trains in; ``modes_why`` says why not the others.
        actor_critic: it has an actor and a critic (``critic: central``, imitation).
        masked: it uses the env's action masks.
        on_policy: every update uses a rollout of ``n_steps`` steps of every row, in
            minibatches of ``batch_size``; else a replay buffer of ``buffer_size`` rows.
    """

    name: str
    doc: str
    library: str
    kwargs: tuple[Key, ...]
    policy_kwargs: tuple[Key, ...]
    reserved: Mapping[str, str] = dataclasses.field(default_factory=dict)
    modes: tuple[str, ...] = MODES
    modes_why: str = ""
    actor_critic: bool = True
    masked: bool = False
    on_policy: bool = True


ALGORITHMS: dict[str, Algorithm] = {}
"""The registry of ``algo`` values, in registration order."""


def register_algorithm(algo: Algorithm) -> Algorithm:
    """Add ``algo`` to :data:`ALGORITHMS` (its name is then a valid ``algo``)."""
    ALGORITHMS[algo.name] = algo
    return algo


_SCRIPT = "set by training.train"
SB3_RESERVED = {
    "policy": _SCRIPT, "env": _SCRIPT, "_init_setup_model": _SCRIPT,
    "seed": f"{_SCRIPT} from the top-level seed", "device": f"{_SCRIPT} from the top-level device",
    "verbose": f"{_SCRIPT} from the top-level verbose",
    "tensorboard_log": f"{_SCRIPT} from the top-level tensorboard (written to out/tb)",
    "policy_kwargs": "use the top-level policy_kwargs",
    "rollout_buffer_class": "a Python class, which a config cannot hold",
    "rollout_buffer_kwargs": "arguments of a buffer class a config cannot choose",
    "replay_buffer_class": "a Python class, which a config cannot hold",
    "replay_buffer_kwargs": "arguments of a buffer class a config cannot choose",
    "use_sde": "state-dependent exploration is for continuous actions; the UAVs' are discrete",
    "sde_sample_freq": "state-dependent exploration is for continuous actions",
    "optimize_memory_usage": "SB3's replay buffer refuses it with its default timeout handling",
}  # fmt: skip
"""Arguments of the SB3 classes that a config may not set (``tests`` compare every class's
signature with its table and these)."""


def _learning_rate(default: float) -> Key:
    return Key("learning_rate", default, real(0.0),
               "optimizer step size, a constant (SB3's schedules are functions; 0: the weights "
               "stay)")  # fmt: skip


def _n_steps(default: int) -> Key:
    return Key("n_steps", default, integer(1, MAX_N_STEPS), "steps of every row per rollout")


_GAMMA = Key("gamma", 0.99, real(0.0, 1.0), "discount factor")
_MAX_GRAD_NORM = Key("max_grad_norm", 0.5, real(0.0, low_open=True), "gradient clipping norm")
_STATS_WINDOW = Key("stats_window_size", 100, integer(1), "episodes in the logged means")
_ACTOR_CRITIC_COMMON = (
    Key("ent_coef", 0.0, real(0.0), "entropy bonus weight"),
    Key("vf_coef", 0.5, real(0.0), "value loss weight"),
    _MAX_GRAD_NORM,
)
_PPO_KWARGS = (
    _learning_rate(3e-4),
    _n_steps(2048),
    Key("batch_size", 64, integer(2), "minibatch size (at most n_steps x rows)"),
    Key("n_epochs", 10, integer(1), "passes over each rollout"),
    _GAMMA,
    Key("gae_lambda", 0.95, real(0.0, 1.0), "GAE lambda"),
    Key("clip_range", 0.2, real(0.0, low_open=True), "PPO clipping of the policy ratio"),
    Key("clip_range_vf", None, optional(real(0.0, low_open=True)), "value clipping (null: none)"),
    Key("normalize_advantage", True, boolean(), "normalise the advantages per minibatch"),
    *_ACTOR_CRITIC_COMMON,
    Key("target_kl", None, optional(real(0.0, low_open=True)),
        "stop an update's epochs past this KL divergence (null: never)"),
    _STATS_WINDOW,
)  # fmt: skip
_A2C_KWARGS = (
    _learning_rate(7e-4),
    _n_steps(5),
    _GAMMA,
    Key("gae_lambda", 1.0, real(0.0, 1.0), "GAE lambda (1: plain returns)"),
    *_ACTOR_CRITIC_COMMON,
    Key("rms_prop_eps", 1e-5, real(0.0, low_open=True), "RMSprop epsilon"),
    Key("use_rms_prop", True, boolean(), "RMSprop (false: Adam)"),
    Key("normalize_advantage", False, boolean(), "normalise the advantages"),
    _STATS_WINDOW,
)
_DQN_KWARGS = (
    _learning_rate(1e-4),
    Key("buffer_size", 1_000_000, integer(1), "replay buffer rows"),
    Key("learning_starts", 100, integer(0), "timesteps before the first update"),
    Key("batch_size", 32, integer(1), "minibatch size (at most buffer_size)"),
    Key("tau", 1.0, real(0.0, 1.0, low_open=True), "target network update coefficient"),
    _GAMMA,
    Key("train_freq", 4, integer(1), "timesteps between updates"),
    Key("gradient_steps", 1, integer(-1), "gradient steps per update (-1: as many as steps)"),
    Key("target_update_interval", 10_000, integer(1), "timesteps between target updates"),
    Key("exploration_fraction", 0.1, real(0.0, 1.0), "share of training while epsilon falls"),
    Key("exploration_initial_eps", 1.0, real(0.0, 1.0), "initial epsilon"),
    Key("exploration_final_eps", 0.05, real(0.0, 1.0), "final epsilon"),
    Key("max_grad_norm", 10, real(0.0, low_open=True), "gradient clipping norm"),
    _STATS_WINDOW,
)
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU"}
"""``policy_kwargs.activation_fn`` names and their ``torch.nn`` classes."""
_ACTOR_CRITIC_POLICY = (
    Key("net_arch", None, optional(net_arch(split=True)),
        "hidden layers, shared widths or {pi: [...], vf: [...]} (null: SB3's [64, 64])"),
    Key("activation_fn", "tanh", choice(tuple(ACTIVATIONS), lower=True),
        "the hidden layers' activation (torch.nn.Tanh or ReLU)"),
    Key("ortho_init", True, boolean(), "orthogonal initialisation"),
    Key("share_features_extractor", True, boolean(), "one features extractor for both nets"),
)  # fmt: skip
_DQN_POLICY = (
    Key("net_arch", None, optional(net_arch(split=False)),
        "hidden layers of the Q-network (null: SB3's [64, 64])"),
    Key("activation_fn", "relu", choice(tuple(ACTIVATIONS), lower=True),
        "the hidden layers' activation (torch.nn.ReLU or Tanh)"),
)  # fmt: skip
_DQN_RESERVED = {
    **SB3_RESERVED,
    "n_steps": "DQN's n-step returns exist from SB3 2.6 on only (the train extra allows 2.3)",
}
_NO_COORDINATOR_DQN = (
    "DQN needs a Discrete action space, but the coordinator's is MultiDiscrete (one move per "
    "UAV); use --mode shared or --algo ppo|a2c"
)

register_algorithm(Algorithm("ppo", "stable-baselines3's PPO", "stable_baselines3", _PPO_KWARGS,
                             _ACTOR_CRITIC_POLICY, SB3_RESERVED))  # fmt: skip
register_algorithm(Algorithm("a2c", "stable-baselines3's A2C", "stable_baselines3", _A2C_KWARGS,
                             _ACTOR_CRITIC_POLICY, SB3_RESERVED))  # fmt: skip
register_algorithm(Algorithm("dqn", "stable-baselines3's DQN", "stable_baselines3", _DQN_KWARGS,
                             _DQN_POLICY, _DQN_RESERVED, modes=("shared",),
                             modes_why=_NO_COORDINATOR_DQN, actor_critic=False,
                             on_policy=False))  # fmt: skip
register_algorithm(Algorithm("maskable_ppo", "sb3-contrib's MaskablePPO on the env's action masks",
                             "sb3_contrib", _PPO_KWARGS, _ACTOR_CRITIC_POLICY, SB3_RESERVED,
                             masked=True))  # fmt: skip


# --------------------------------------------------------------------------- run keys


def _mix_entries(value: Any) -> Any:
    if value is None:
        return []
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        return _INVALID
    if not all(isinstance(m, Mapping) for m in value):
        return _INVALID
    return [dict(m) for m in value]


RUN_KEYS: tuple[Key, ...] = (
    Key("env", "search", choice(ENVS), "``search`` or ``observation``."),
    Key("mode", "shared", choice(MODES),
        "``shared`` (parameter sharing over the vector env) or ``coordinator``."),
    Key("algo", "ppo", choice(lambda: list(ALGORITHMS), lower=True),
        "the algorithm (:data:`training.schema.ALGORITHMS`): ``ppo``, ``a2c``, ``dqn`` (shared "
        "mode only) or ``maskable_ppo`` (sb3-contrib's ``MaskablePPO`` with the env's action "
        "masks)."),
    Key("config", None, optional(text()),
        "YAML file the other values were read from (recorded, not re-read by ``main``)."),
    Key("total_timesteps", 100_000, integer(1),
        "SB3 timesteps: agent-steps in shared mode, env steps in coordinator mode."),
    Key("seed", 0, integer(0, MAX_SEED),
        "Seed of SB3/torch and base seed of the training episodes."),
    Key("n_envs", 16, integer(1, MAX_EPISODES),
        "Parallel episodes (shared mode: n_envs * A SB3 rows)."),
    Key("out", "runs/default", text(),
        "Output folder; it must be empty or new unless ``overwrite``."),
    Key("overwrite", False, boolean(), "Train into a non-empty ``out`` (its files are replaced)."),
    Key("env_kwargs", {}, mapping(),
        "Arguments of the ParallelEnv (``search_v0.parallel_env(**env_kwargs)``), checked by the "
        "env's PARAMS."),
    Key("algo_kwargs", {}, mapping(),
        "Arguments of the algorithm (``learning_rate``, ``n_steps`` ...; its table below)."),
    Key("policy_kwargs", {}, mapping(), "The policy's ``policy_kwargs`` (``net_arch`` ...)."),
    Key("obs_features", "flat", choice(FEATURES),
        "Shared mode: ``flat``, ``ego`` (search) or ``marginal`` (observation), see "
        ":mod:`training.features`."),
    Key("agent_id", True, Rule(f"one of {list(AGENT_IDS)}", _converted(check_agent_id)),
        "Shared mode: append the UAV's one-hot index to its input (``\"scalar\"``: one input "
        "``i / 8``, the same length for every team size)."),
    Key("ego_window", 0, Rule("0 or an odd integer >= 1", _converted(check_ego_window)),
        "``ego`` features: 0 for the ``(2L - 1) x (2W - 1)`` window, or an odd window side that "
        "makes the input independent of the grid."),
    Key("init_model", None, optional(text()),
        "Start from this model's weights (a ``model.zip`` of the same algorithm and input) "
        "instead of fresh ones: a run continued (its steps count from 0 again)."),
    Key("mix", [], Rule("a list of mappings (env_kwargs overrides and n_envs)", _mix_entries),
        "Shared mode: train on several env configurations at once, each ``env_kwargs`` overrides "
        "plus its ``n_envs`` (:mod:`training.mix`); needs size-free inputs."),
    Key("shaping", {}, mapping(),
        "Shared search mode: ``{entropy: w_H, confirm: w_C}`` potential-based shaping."),
    Key("critic", "local", choice(CRITICS),
        "Shared mode: ``local`` (SB3's critic on the UAV's own input) or ``central`` (a critic on "
        "the episode's global picture from ``state()``; :mod:`training.mappo`)."),
    Key("imitation", {}, mapping(),
        "Shared mode: behaviour cloning of a scripted expert before training and an optional "
        "fading imitation loss beside it (no ``expert``: off)."),
    Key("eval_freq", 50_000, integer(0),
        "Timesteps between periodic evaluations (0: only at the end)."),
    Key("eval_episodes", 100, integer(1, MAX_EPISODES),
        "Episodes per evaluation (seeds ``eval_seed ...``), played at once."),
    Key("eval_seed", 1_000_000_000, integer(0, MAX_EVAL_SEED),
        "First evaluation seed, far from the training seeds."),
    Key("eval_deterministic", True, boolean(),
        "Greedy actions in the periodic evaluations (false: sampled from the policy)."),
    Key("checkpoint_freq", 0, integer(0), "Timesteps between checkpoints (0: none)."),
    Key("time_limit_minutes", 0.0, real(0.0),
        "Minutes of training (0: none): wall-clock time from the end of behaviour cloning to "
        "the last update, periodic evaluations included; start-up, the cloning and the final "
        "evaluation come on top (``timing.json``'s ``run_wall_seconds`` is the whole run). "
        "The run is then saved and evaluated as if ``total_timesteps`` had been reached; the "
        "same for mappo/ippo."),
    Key("progress_bar", True, boolean(), "Show SB3's progress bar (needs tqdm and rich)."),
    Key("tensorboard", True, boolean(),
        "Write TensorBoard logs to ``out/tb`` when tensorboard is importable."),
    Key("device", "cpu",
        Rule("'cpu', 'auto', 'mps', 'cuda' or 'cuda:N'",
             lambda v: v if isinstance(v, str) and _DEVICE.fullmatch(v) else _INVALID),
        "Torch device."),
    Key("torch_threads", 1, integer(1, MAX_TORCH_THREADS), "``torch.set_num_threads``."),
    Key("verbose", 0, integer(0, 2), "SB3 verbosity."),
)  # fmt: skip
"""Every top-level key of a run, in the order of :class:`training.train.Args`."""

RUN_KEY = {k.name: k for k in RUN_KEYS}


def make_args_class(module: str) -> type:
    """The dataclass of :data:`RUN_KEYS` (``training.train.Args``): one field per key, in order,
    with its default (a fresh copy of a mutable one)."""
    fields = []
    for key in RUN_KEYS:
        if isinstance(key.default, (dict, list)):
            spec = dataclasses.field(default_factory=functools.partial(copy.deepcopy, key.default))
        else:
            spec = dataclasses.field(default=key.default)
        fields.append((key.name, Any, spec))
    cls = dataclasses.make_dataclass("Args", fields)
    cls.__module__ = module
    cls.__doc__ = (
        "Arguments of a training run: one field per key of :data:`training.schema.RUN_KEYS`.\n\n"
        + "\n".join(f"    {k.name}: {_plain(k.doc)}" for k in RUN_KEYS)
    )
    return cls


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
                                     "ego_window > 0 and agent_id 'scalar' or false "
                                     "(training/features.py)")  # fmt: skip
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


# --------------------------------------------------------------------------- command lines


def flag_type(name: str, rule: Rule, names: Sequence[str] = ()) -> Callable[[str], Any]:
    """An argparse ``type`` that applies ``rule``: a bad value is argparse's one error line
    (``argument --seed: '-1' is not allowed (must be an integer >= 0, ...)``).

    Args:
        name: the flag's key, for argparse's messages.
        rule: the value's rule.
        names: valid values for a "did you mean".
    """
    import argparse

    def parse(text: str) -> Any:
        out = rule.convert(text)
        if out is _INVALID:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed (must be {rule.text}){did_you_mean(text, names)}"
            )
        return out

    parse.__name__ = name
    return parse


# --------------------------------------------------------------------------- help


def _plain(doc: str) -> str:
    """A docstring line without reST markup."""
    doc = re.sub(r":(mod|data|func|class|attr):`~?([^`]+)`", r"\2", doc)
    return doc.replace("``", "")


def _default(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _table(keys: Sequence[Key], indent: str = "  ") -> list[str]:
    lines = []
    for k in keys:
        lines.append(f"{indent}{k.name} = {_default(k.default)}: {k.rule.text}")
        lines.append(f"{indent}    {_plain(k.doc)}")
    return lines


def help_text() -> str:
    """Every key of a run, its default, what it may be and its doc (``--help``'s epilog)."""
    lines = ["configuration keys (a config file's top level, --set KEY=VALUE; all checked "
             "before anything is built or written):"]  # fmt: skip
    lines += _table(RUN_KEYS)
    lines += ["", "shaping:", *_table(SHAPING_KEYS)]
    lines += ["", "imitation:", *_table(IMITATION_KEYS)]
    lines += [
        "",
        f"mix: a list of env_kwargs overrides, each with n_envs "
        f"({integer(1, MAX_EPISODES).text}; at most {MAX_EPISODES:,} in all)",
    ]
    lines += [
        "",
        "env_kwargs: the env's arguments, checked by its PARAMS "
        "(python -m pydoc uavsurv_envs.search_v0 / uavsurv_envs.observation_v0)",
    ]
    for algo in ALGORITHMS.values():
        lines += ["", f"algo_kwargs of {algo.name} ({algo.doc}):", *_table(algo.kwargs)]
        lines += [f"policy_kwargs of {algo.name}:", *_table(algo.policy_kwargs)]
    return "\n".join(lines)


def command_name(module: str, script: str | None = None) -> str:
    """How to run the toolkit module ``module`` (``"training.compare"``) where uavsurv is
    installed (:func:`baselines._alias.command_name`): for ``--help``'s usage line."""
    try:
        from ..baselines._alias import command_name as name
    except ImportError:  # a checkout's top-level ``training`` without an installation
        from baselines._alias import command_name as name
    return name(module, script)
