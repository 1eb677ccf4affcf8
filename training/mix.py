"""Training on a mix of env configurations (goal 4 of docs/training.md): grids and team sizes.

A run's ``mix`` is a list of components, each the overrides of the run's ``env_kwargs`` for one
configuration plus its ``n_envs`` (episodes)::

    env_kwargs: {p: 0.9, q: 0.2, n_targets: 1, merge: bu, comm_topology: uav, ...}
    mix:
      - {grid_shape: [8, 8], n_uavs: 2, n_envs: 16}
      - {grid_shape: [10, 10], n_uavs: 4, n_envs: 8}

Every component is a batched vector env of its own (:mod:`uavsurv_envs.vector`) whose rows go
through the run's features (:mod:`training.features`; they must be size-free so that every
component gives inputs of one length) and shaping; :class:`ConcatVecEnv` puts their rows one
after the other into one SB3 ``VecEnv``, so one PPO update sees every configuration. Component
``c`` plays the episode seeds ``seed + c * MIX_SEED_STRIDE, ...`` (training) and
``eval_seed + c * MIX_SEED_STRIDE, ...`` (periodic evaluation), so no two components share an
episode. The run's own ``env_kwargs`` (without a component's overrides) stay what
:mod:`training.policy` calls the training env: the shared settings and the defaults for an
evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

MIX_SEED_STRIDE = 10_000_000
"""Seed offset between the mix's components (far more episodes than any run plays)."""


def components(cfg: Mapping[str, Any]) -> list[tuple[dict[str, Any], int, int]]:
    """``(env_kwargs, n_envs, seed offset)`` of each component of a run: its ``mix`` or, without
    one, the run's own env and ``n_envs`` (offset 0)."""
    base = dict(cfg["env_kwargs"])
    mix = cfg.get("mix") or []
    if not mix:
        return [(base, int(cfg["n_envs"]), 0)]
    out = []
    for c, entry in enumerate(mix):
        entry = dict(entry)
        n_envs = entry.pop("n_envs")
        out.append(({**base, **entry}, int(n_envs), c * MIX_SEED_STRIDE))
    return out


def check_components(cfg: Mapping[str, Any]) -> list[tuple[Any, int]]:
    """Shared mode: build each component's input features once (the checks of
    :class:`~training.features.ObsFeatures`) on a probe vector env of one episode, before
    anything runs; the values themselves are checked by :func:`training.schema.check_run`.

    Returns:
        ``(features, n_envs)`` of each component (none in coordinator mode).

    Raises:
        ConfigError: the features' message, named ``mix[c]:`` in a mix.
    """
    from .policy import features_for
    from .schema import ConfigError

    if cfg["mode"] != "shared":
        return []
    mix = bool(cfg.get("mix"))
    out = []
    for c, (kwargs, n_envs, _) in enumerate(components(cfg)):
        try:
            out.append((features_for(component_cfg(cfg, kwargs)), n_envs))
        except ValueError as exc:
            key = f"mix[{c}]" if mix else "obs_features"
            raise ConfigError(key, f"mix[{c}]: {exc}" if mix else str(exc)) from None
    return out


def mean_summary(summaries: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """The periodic evaluation of a run from its components' summaries (one without a mix):
    the means over components, ``episodes`` their total."""
    out = {k: float(np.mean([s[k] for s in summaries])) for k in summaries[0]}
    out["episodes"] = float(sum(s["episodes"] for s in summaries))
    return out


def component_cfg(cfg: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """A run config on one component's env (no ``mix``)."""
    return {**cfg, "env_kwargs": dict(env_kwargs), "mix": []}


def make_concat_vec_env(venvs: Sequence[Any]) -> Any:
    """One SB3 ``VecEnv`` of the rows of ``venvs`` in order (:class:`ConcatVecEnv`)."""
    from stable_baselines3.common.vec_env import VecEnv

    class ConcatVecEnv(VecEnv):
        """The rows of several SB3 VecEnvs with one observation and action space, in order."""

        def __init__(self, parts: Sequence[Any]) -> None:
            first = parts[0]
            for part in parts[1:]:
                if part.observation_space.shape != first.observation_space.shape:
                    raise ValueError(
                        "the mix's components give inputs of different lengths "
                        f"({part.observation_space.shape} vs {first.observation_space.shape})"
                    )
            self.parts = list(parts)
            self._sizes = [p.num_envs for p in self.parts]
            self._bounds = np.cumsum([0, *self._sizes])
            super().__init__(sum(self._sizes), first.observation_space, first.action_space)

        def reset(self) -> np.ndarray:
            obs = [p.reset() for p in self.parts]
            self.reset_infos = [info for p in self.parts for info in p.reset_infos]
            return np.concatenate(obs)

        def step_async(self, actions: np.ndarray) -> None:
            acts = np.asarray(actions)
            for p, lo, hi in zip(self.parts, self._bounds[:-1], self._bounds[1:], strict=True):
                p.step_async(acts[lo:hi])

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
            outs = [p.step_wait() for p in self.parts]
            obs = np.concatenate([o[0] for o in outs])
            rewards = np.concatenate([o[1] for o in outs])
            dones = np.concatenate([o[2] for o in outs])
            infos = [info for o in outs for info in o[3]]
            return obs, rewards, dones, infos

        def action_masks(self) -> np.ndarray:
            return np.concatenate([p.action_masks() for p in self.parts])

        def close(self) -> None:
            for p in self.parts:
                p.close()

        def _split(self, indices: Any) -> list[tuple[Any, list[int]]]:
            idx = range(self.num_envs) if indices is None else np.atleast_1d(indices).tolist()
            out: dict[int, list[int]] = {}
            for i in idx:
                c = int(np.searchsorted(self._bounds, i, side="right") - 1)
                out.setdefault(c, []).append(int(i - self._bounds[c]))
            return [(self.parts[c], rows) for c, rows in sorted(out.items())]

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [v for p, rows in self._split(indices) for v in p.get_attr(attr_name, rows)]

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            for p, rows in self._split(indices):
                p.set_attr(attr_name, value, rows)

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                       **method_kwargs: Any) -> list[Any]:  # fmt: skip
            return [v for p, rows in self._split(indices)
                    for v in p.env_method(method_name, *method_args, indices=rows,
                                          **method_kwargs)]  # fmt: skip

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [v for p, rows in self._split(indices)
                    for v in p.env_is_wrapped(wrapper_class, rows)]  # fmt: skip

        def get_images(self) -> Sequence[np.ndarray | None]:
            return [None] * self.num_envs

    return ConcatVecEnv(venvs)
