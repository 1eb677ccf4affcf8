"""``mappo`` and ``ippo`` in the training schema (:mod:`training.schema`): their
``algo_kwargs`` (BenchMARL's names, defaults from :data:`training.batched_settings.PPO_KEYS`) and
``policy_kwargs``, registered with :func:`training.schema.register_algorithm` (unless already
registered). Importing this module registers them (``training.train`` does); the trainer's own
checks (:func:`training.batched_settings.check_args`) then check the relations between them."""

from __future__ import annotations

from .batched_settings import PPO_KEYS, PPO_RULES
from .schema import (
    ALGORITHMS,
    Algorithm,
    Key,
    choice,
    net_arch,
    register_algorithm,
)

KWARGS = tuple(Key(name, PPO_KEYS[name], *PPO_RULES[name]) for name in PPO_KEYS)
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
