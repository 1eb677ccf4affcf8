"""The registry of ``algo`` values (:data:`ALGORITHMS`) and the stable-baselines3 algorithms in
it: each :class:`Algorithm` with its ``algo_kwargs`` and ``policy_kwargs`` tables (the library's
defaults), the arguments a config may not set and the modes it trains in. A new algorithm is one
:func:`register_algorithm` call (:mod:`training.batched_schema` adds ``mappo`` and ``ippo``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

from .config_rules import Key, boolean, choice, integer, net_arch, optional, real

MODES = ("shared", "coordinator")
MAX_N_STEPS = 2**20
"""``n_steps``: at most 2**20 steps per rollout and row (SB3's default is 2,048)."""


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
