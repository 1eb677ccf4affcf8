"""The action-masking PPO RLModule of :mod:`training.rllib` (RLlib's new API stack, torch).

RLlib ships action masking only as an example (``ray.rllib.examples``), built on a deprecated
alias of its PPO module, so every training and every load logged a ``DeprecationWarning``. This
module is the project's own, on RLlib's public classes:

* :class:`MaskedPPOCatalog`, a ``PPOCatalog`` that builds the encoder, the policy head and the
  value head for ``observation_space["observations"]``: the networks never see the mask.
* :class:`MaskedPPOTorchRLModule`, RLlib's default PPO torch module
  (``DefaultPPOTorchRLModule``) with that catalog. Every forward pass (inference, exploration,
  training) reads ``batch["obs"] = {"observations": x, "action_mask": m}`` and returns the
  logits of the default module where ``m > 0`` and the most negative float elsewhere
  (:func:`masked_logits`): a softmax gives a masked action probability exactly 0, with finite
  log-probabilities and entropy (no ``-inf * 0``). The value function reads the observation
  alone. The input batch is never changed.

The observation space is the one :class:`training.rllib.RLlibObservations` gives and RLlib's
example module read: ``Dict(observations=Box, action_mask=Box(0, 1, (n_actions,), float32))``.

Run folders written with RLlib's example module (``ActionMaskingTorchRLModule``) have the same
networks and parameter names: :func:`load_module` builds this module from such a checkpoint
(the class named in it is replaced while it is read, so the example is never imported) and
loads its weights.

:func:`quiet_rlmodule_config_deprecation` drops RLlib's one false deprecation message of any
RLModule (``RLModule(config=[RLModuleConfig object])``, logged by ``RLModule.__init__`` itself;
ray-project/ray#51630) while a block of code runs.
"""

from __future__ import annotations

import contextlib
import logging
import pickle
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.annotations import override

__all__ = [
    "MASK",
    "OBSERVATIONS",
    "MaskedPPOCatalog",
    "MaskedPPOTorchRLModule",
    "load_module",
    "masked_logits",
    "quiet_rlmodule_config_deprecation",
]

OBSERVATIONS = "observations"
"""The key of the observation in the module's ``Dict`` observation."""
MASK = "action_mask"
"""The key of the action mask (1.0 allowed, 0.0 masked; one entry per action)."""

LEGACY_CLASSES = frozenset({
    ("ray.rllib.examples.rl_modules.classes.action_masking_rlm", "ActionMaskingTorchRLModule"),
})  # fmt: skip
"""``(module, name)`` of the masking classes earlier run folders name in their checkpoints."""

RLMODULE_CONFIG_DEPRECATION = "`RLModule(config=[RLModuleConfig object])` has been deprecated"
"""The start of the deprecation message RLlib logs for every RLModule it builds (ray 2.60)."""


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``logits`` where ``mask > 0``, the dtype's most negative finite value elsewhere.

    Args:
        logits: ``(batch, n_actions)`` action logits.
        mask: ``(batch, n_actions)``, 1.0 for an allowed action and 0.0 for a masked one.
    """
    return torch.where(mask > 0, logits, torch.finfo(logits.dtype).min)


def _observation_space(space: Any) -> gym.Space:
    """``space["observations"]`` of a ``Dict(observations=..., action_mask=...)``."""
    if not isinstance(space, gym.spaces.Dict) or set(space.spaces) != {OBSERVATIONS, MASK}:
        raise ValueError(
            f"the masking RLModule needs a Dict observation space with the keys "
            f"{OBSERVATIONS!r} and {MASK!r} (training.rllib.RLlibObservations), got {space!r}"
        )
    return space[OBSERVATIONS]


class MaskedPPOCatalog(PPOCatalog):
    """``PPOCatalog`` of ``observation_space["observations"]``: RLlib's default encoder (a CNN
    for a 3-D ``Box``, channels last; an MLP for a flat one), policy and value heads, built for
    the observation without the mask."""

    def __init__(
        self, observation_space: gym.Space, action_space: gym.Space, model_config_dict: dict
    ) -> None:
        super().__init__(
            observation_space=_observation_space(observation_space),
            action_space=action_space,
            model_config_dict=model_config_dict,
        )


class MaskedPPOTorchRLModule(DefaultPPOTorchRLModule):
    """RLlib's default PPO torch module on ``Dict(observations, action_mask)`` observations
    (module docstring): masked logits in every forward pass, the value function on the
    observation alone. The catalog is :class:`MaskedPPOCatalog` unless another subclass of it
    is given."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        _observation_space(kwargs.get("observation_space"))  # a clear error before RLlib's
        if kwargs.get("catalog_class") is None:
            kwargs["catalog_class"] = MaskedPPOCatalog
        elif not issubclass(kwargs["catalog_class"], MaskedPPOCatalog):
            raise ValueError(
                f"catalog_class must be MaskedPPOCatalog or a subclass, got "
                f"{kwargs['catalog_class'].__name__}"
            )
        super().__init__(*args, **kwargs)

    @staticmethod
    def _split(batch: Mapping[str, Any]) -> tuple[dict[str, Any], torch.Tensor]:
        """A copy of ``batch`` whose observation is ``observations``, and the mask."""
        obs = batch[Columns.OBS]
        if not isinstance(obs, Mapping) or OBSERVATIONS not in obs or MASK not in obs:
            raise ValueError(
                f"the masking RLModule reads batch[{Columns.OBS!r}] = {{{OBSERVATIONS!r}: ..., "
                f"{MASK!r}: ...}}, got {type(obs).__name__}"
                + (f" with keys {sorted(obs)}" if isinstance(obs, Mapping) else "")
            )
        return {**batch, Columns.OBS: obs[OBSERVATIONS]}, obs[MASK]

    def _masked(self, forward: Any, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """``forward`` (the default module's pass) on the observations, its logits masked."""
        inner, mask = self._split(batch)
        out = forward(inner, **kwargs)
        out[Columns.ACTION_DIST_INPUTS] = masked_logits(out[Columns.ACTION_DIST_INPUTS], mask)
        return out

    @override(DefaultPPOTorchRLModule)
    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return self._masked(super()._forward, batch, **kwargs)

    @override(DefaultPPOTorchRLModule)
    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return self._masked(super()._forward_train, batch, **kwargs)

    @override(ValueFunctionAPI)
    def compute_values(self, batch: dict[str, Any], embeddings: Any | None = None) -> Any:
        # PPO's loss passes the embeddings of forward_train; GAE passes the batch alone
        if embeddings is None:
            batch, _ = self._split(batch)
        return super().compute_values(batch, embeddings)


class _CheckpointUnpickler(pickle.Unpickler):
    """Reads a checkpoint's ``class_and_ctor_args.pkl`` with this module's class for RLlib's
    example masking class (never imported) and for this module under either of its names
    (``training.rllib_masking`` in a checkout, ``uavsurv.training.rllib_masking`` installed)."""

    def find_class(self, module: str, name: str) -> Any:
        ours = module.split(".")[-1] == __name__.split(".")[-1]
        if (module, name) in LEGACY_CLASSES or (ours and name == MaskedPPOTorchRLModule.__name__):
            return MaskedPPOTorchRLModule
        if ours and name == MaskedPPOCatalog.__name__:
            return MaskedPPOCatalog
        return super().find_class(module, name)


def load_module(path: str | Path) -> MaskedPPOTorchRLModule:
    """The masking module of the RLModule checkpoint ``path`` (a folder with
    ``class_and_ctor_args.pkl`` and ``module_state.*``), also one that RLlib's example module
    (:data:`LEGACY_CLASSES`) wrote.

    Raises:
        FileNotFoundError: no RLModule checkpoint at ``path``.
        ValueError: the checkpoint holds another kind of RLModule.
    """
    path = Path(path)
    file = path / RLModule.CLASS_AND_CTOR_ARGS_FILE_NAME
    if not file.is_file():
        raise FileNotFoundError(f"no RLModule checkpoint at {path} (no {file.name})")
    with file.open("rb") as handle:
        info = _CheckpointUnpickler(handle).load()
    cls = info["class"]
    if cls is not MaskedPPOTorchRLModule:
        raise ValueError(
            f"{path} holds a {cls.__module__}.{cls.__qualname__}, not the action-masking PPO "
            f"module of uavsurv-rllib (or RLlib's example one); retrain with uavsurv-rllib"
        )
    args, kwargs = info["ctor_args_and_kwargs"]
    kwargs = dict(kwargs)
    if kwargs.get("catalog_class") in (None, PPOCatalog):  # the example's catalog: the same nets
        kwargs["catalog_class"] = MaskedPPOCatalog
    module = MaskedPPOTorchRLModule(*args, **kwargs)
    module.restore_from_path(str(path.resolve()))
    return module


@contextlib.contextmanager
def quiet_rlmodule_config_deprecation() -> Iterator[None]:
    """Drop RLlib's deprecation message of ``RLModuleConfig`` (:data:`RLMODULE_CONFIG_DEPRECATION`)
    while the block runs: ``RLModule.__init__`` builds that deprecated object for every module,
    whatever its caller passes (ray-project/ray#51630), and logs once per process. Every other
    message of RLlib's deprecation logger passes."""
    logger = logging.getLogger("ray._common.deprecation")

    def keep(record: logging.LogRecord) -> bool:
        return RLMODULE_CONFIG_DEPRECATION not in record.getMessage()

    logger.addFilter(keep)
    try:
        yield
    finally:
        logger.removeFilter(keep)
