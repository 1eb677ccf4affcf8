"""``mappo`` and ``ippo`` in the training schema (:mod:`training.schema`): their
``algo_kwargs`` (BenchMARL's names, defaults from :data:`training.batched_settings.PPO_KEYS`) and
``policy_kwargs``, registered with :func:`training.schema.register_algorithm` (unless already
registered). Importing this module registers them (``training.train`` does); the trainer's own
checks (:func:`training.batched_settings.check_args`) then check the relations between them."""

from __future__ import annotations

from .batched_settings import PPO_KEYS
from .schema import (
    ALGORITHMS,
    Algorithm,
    Key,
    boolean,
    choice,
    integer,
    net_arch,
    real,
    register_algorithm,
)

_RULES = {
    "lr": (real(0.0, low_open=True), "Adam's learning rate"),
    "gamma": (real(0.0, 1.0), "discount factor"),
    "lmbda": (real(0.0, 1.0), "GAE lambda"),
    "clip_epsilon": (real(0.0, low_open=True), "PPO clipping of the policy ratio"),
    "entropy_coef": (real(0.0), "entropy bonus weight"),
    "critic_coef": (real(0.0), "value loss weight"),
    "loss_critic_type": (choice(["l2", "smooth_l1", "l1"]), "value loss"),
    "num_epochs": (integer(1), "passes over each batch"),
    "minibatch_size": (integer(1), "frames (episode-steps, every UAV of each) per minibatch"),
    "frames_per_batch": (integer(1), "frames per iteration, a multiple of n_envs"),
    "share_param_critic": (boolean(), "one critic for every UAV"),
    "normalize_advantage": (boolean(), "normalise the advantages per minibatch"),
    "clip_grad_norm": (boolean(), "clip the gradient norm"),
    "clip_grad_val": (real(0.0, low_open=True), "the gradient norm's bound"),
    "anneal_lr": (boolean(), "learning rate linearly to 0 over total_timesteps"),
    "final_temperature": (
        real(0.0, 1.0, low_open=True),
        "the policy's temperature at the run's end, from 1 linearly (over the time limit when "
        "it comes first: then wall-clock dependent)",
    ),
}
KWARGS = tuple(Key(name, PPO_KEYS[name], *_RULES[name]) for name in PPO_KEYS)
POLICY_KWARGS = (
    Key("net_arch", [64, 64], net_arch(split=True),
        "hidden layers, shared widths or {pi: [...], vf: [...]}"),
    Key("activation_fn", "tanh", choice(["tanh", "relu"]), "hidden activation"),
)  # fmt: skip
_MODES_WHY = "mappo and ippo train the shared policy over the batched env: --mode shared"
_DOCS = {
    "mappo": "MAPPO on the batched TorchRL env (critic on the global picture)",
    "ippo": "IPPO on the batched TorchRL env (critic on the UAV's own input)",
}

for _name, _doc in _DOCS.items():
    if _name not in ALGORITHMS:
        register_algorithm(Algorithm(_name, _doc, "torchrl", KWARGS, POLICY_KWARGS, {},
                                     modes=("shared",), modes_why=_MODES_WHY,
                                     masked=True))  # fmt: skip
