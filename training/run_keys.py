"""The keys of a training run: :data:`RUN_KEYS` (the top level of a config file, of
``--set KEY=VALUE`` and the fields of :class:`training.train.Args`, built by
:func:`make_args_class`), the nested tables :data:`SHAPING_KEYS` and :data:`IMITATION_KEYS`, and
:func:`help_text`, which writes them and every algorithm's tables (:mod:`training.algorithms`)
for ``--help``.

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
    * ``n_steps``: at most 2**20 steps per rollout and row (SB3's default is 2,048;
      :data:`training.algorithms.MAX_N_STEPS`).
    * ``seed``: at most 2**32 - 1 (SB3 seeds numpy's legacy generator, which refuses more);
      ``eval_seed``: at most 2**61 (the vector env's seeds stay below 2**62 with the mix's
      offsets and the episodes played).
    * ``torch_threads``: at most 256.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import re
from collections.abc import Mapping, Sequence
from typing import Any

from .algorithms import ALGORITHMS
from .config_rules import (
    _INVALID,
    Key,
    Rule,
    _converted,
    boolean,
    choice,
    integer,
    mapping,
    optional,
    real,
    text,
)
from .features import (
    AGENT_IDS,
    BELIEFS,
    FEATURES,
    check_agent_id,
    check_blind,
    check_ego_window,
    check_global_pool,
)
from .mappo import CRITICS

ENVS = ("search", "observation")
MODES = ("shared", "coordinator")
SECTIONS = ("algos", "modes")
"""Sections of a config file applied by the chosen algorithm / mode, in this order."""
DICT_KEYS = ("env_kwargs", "algo_kwargs", "policy_kwargs", "shaping", "imitation")
"""Top-level keys that are mappings, merged key by key (``--set env_kwargs.n_uavs=3``)."""
MAX_EPISODES = 65_536
MAX_SEED = 2**32 - 1
MAX_EVAL_SEED = 2**61
MAX_TORCH_THREADS = 256

_DEVICE = re.compile(r"(cpu|auto|mps|cuda(:\d+)?)")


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
        "``i / 8``, the same length for every team size; ``\"token\"``, mappo/ippo: the UAV's "
        "episode token, no index at all; ``\"ranked_token\"``: the same tokens sorted in the "
        "UAVs' index order, :mod:`training.features`)."),
    Key("ego_window", 0, Rule("0 or an odd integer >= 1", _converted(check_ego_window)),
        "``ego`` features: 0 for the ``(2L - 1) x (2W - 1)`` window, or an odd window side that "
        "makes the input independent of the grid."),
    Key("global_pool", 0, Rule("an integer in 0..16", _converted(check_global_pool)),
        "``ego`` features: 0, or the side ``k`` of a coarse ``k x k`` picture of the whole grid "
        "(the means of belief, staleness and teammates) appended after the window."),
    Key("cell_rank", False, boolean(),
        "Search, mappo/ippo with a token ``agent_id``: append each UAV's rank by token among the "
        "linked teammates in its cell and their number (:mod:`training.tokens`)."),
    Key("blind", [], Rule("a list of the search env's channels but position",
                          _converted(lambda v: list(check_blind(v)))),
        "Shared search mode: observation channels the policy reads as all ones (trained "
        "without them, e.g. ``[staleness]``: a policy without that memory; "
        ":mod:`training.features`)."),
    Key("belief", "probability", choice(BELIEFS),
        "Shared search mode: the belief channel as the env's P (``probability``) or as "
        "``evidence``, the log-odds over the declaration threshold's, clipped to [-1, 1] "
        "(:mod:`training.features`)."),
    Key("init_model", None, optional(text()),
        "Start from this model's weights (a ``model.zip`` of the same algorithm and input) "
        "instead of fresh ones: a run continued (its steps count from 0 again)."),
    Key("mix", [], Rule("a list of mappings (env_kwargs overrides and n_envs)", _mix_entries),
        "Shared mode: train on several env configurations at once, each ``env_kwargs`` overrides "
        "plus its ``n_envs`` (:mod:`training.mix`); needs size-free inputs."),
    Key("shaping", {}, mapping(),
        "Shared search mode: ``{entropy: w_H, confirm: w_C}`` potential-based shaping."),
    Key("critic", "local", choice(CRITICS),
        "Shared mode: ``local`` (SB3's critic on the UAV's own input), ``central`` (a critic on "
        "the episode's global picture from ``state()``; :mod:`training.mappo`) or ``set`` (algo "
        "mappo: the team's inputs as a set, any grid and team size)."),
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
