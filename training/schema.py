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

Where each part lives (this module gathers them: every name stays importable from here):
:mod:`training.config_rules` (:class:`ConfigError`, the rules, :class:`Key`,
:func:`check_table`, :func:`flag_type`), :mod:`training.algorithms` (:data:`ALGORITHMS`),
:mod:`training.run_keys` (:data:`RUN_KEYS`, the nested tables, the bounds, :func:`help_text`),
:mod:`training.run_checks` (:func:`check_run`, :func:`check_env_kwargs`,
:func:`check_buffer_memory`).

The bounds chosen here, not by the libraries (:data:`MAX_EPISODES`, :data:`MAX_N_STEPS`,
:data:`MAX_SEED`, :data:`MAX_EVAL_SEED`, :data:`MAX_TORCH_THREADS`), and why: the
docstring of :mod:`training.run_keys`.
"""

from __future__ import annotations

from .algorithms import (
    ACTIVATIONS,
    ALGORITHMS,
    MAX_N_STEPS,
    MODES,
    SB3_RESERVED,
    Algorithm,
    register_algorithm,
)
from .config_rules import (
    ConfigError,
    Key,
    Rule,
    boolean,
    check_table,
    choice,
    did_you_mean,
    flag_type,
    integer,
    mapping,
    net_arch,
    optional,
    real,
    text,
    with_defaults,
)
from .run_checks import (
    algo_kwargs_of,
    as_tuples,
    check_buffer_memory,
    check_env_kwargs,
    check_run,
    env_arguments,
    env_params,
    physical_memory,
    rows,
)
from .run_keys import (
    DICT_KEYS,
    ENVS,
    IMITATION_KEYS,
    MAX_EPISODES,
    MAX_EVAL_SEED,
    MAX_SEED,
    MAX_TORCH_THREADS,
    RUN_KEY,
    RUN_KEYS,
    SECTIONS,
    SHAPING_KEYS,
    help_text,
    make_args_class,
)

__all__ = [
    "ACTIVATIONS", "ALGORITHMS", "DICT_KEYS", "ENVS", "IMITATION_KEYS", "MAX_EPISODES",
    "MAX_EVAL_SEED", "MAX_N_STEPS", "MAX_SEED", "MAX_TORCH_THREADS", "MODES", "RUN_KEY",
    "RUN_KEYS", "SB3_RESERVED", "SECTIONS", "SHAPING_KEYS", "Algorithm", "ConfigError", "Key",
    "Rule", "algo_kwargs_of", "as_tuples", "boolean", "check_buffer_memory", "check_env_kwargs",
    "check_run", "check_table", "choice", "command_name", "did_you_mean", "env_arguments",
    "env_params", "flag_type", "help_text", "integer", "make_args_class", "mapping", "net_arch",
    "optional", "physical_memory", "real", "register_algorithm", "rows", "text", "with_defaults",
]  # fmt: skip


# --------------------------------------------------------------------------- command lines


def command_name(module: str, script: str | None = None) -> str:
    """How to run the toolkit module ``module`` (``"training.compare"``) where uavsurv is
    installed (:func:`baselines._alias.command_name`): for ``--help``'s usage line."""
    try:
        from ..baselines._alias import command_name as name
    except ImportError:  # a checkout's top-level ``training`` without an installation
        from baselines._alias import command_name as name
    return name(module, script)
