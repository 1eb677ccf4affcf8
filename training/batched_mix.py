"""The batched MAPPO / IPPO trainer on a mix of env configurations (:mod:`training.mix`):
several grids, team sizes, ranges and packet losses in every update.

Each component of the run's ``mix`` is a :class:`training.batched_trainer.Trainer` of its own
(its own batched TorchRL env of ``n_envs`` episodes with seeds ``seed + c * MIX_SEED_STRIDE
...``, its buffers, its input features), and all of them act through the first one's networks,
``ClipPPOLoss``, optimiser and generators. One iteration plays ``frames_per_batch / n`` steps
of every component (``n`` the components' episodes together), computes GAE per component, then
runs ``num_epochs`` passes in which every optimiser step takes, from each component, a share of
its frames proportional to its episodes (``minibatch_size`` frames in all, at least 2 per
component) and the sum of their losses, each weighted by its share of the minibatch's UAV
rows: a component of 8 UAVs counts four times one of 2 per frame. ``ClipPPOLoss`` standardises
the advantages within each component's share (per UAV slot, as on one env), not over the
whole minibatch: the components' returns differ in scale (their grids and teams differ), and
each is centred on its own.

The inputs must have one length on every component (size-free: ``obs_features: ego`` with an
``ego_window``, ``agent_id`` ``"token"``, ``"ranked_token"``, ``"scalar"`` or false) and the
critic must take any team and grid: ``critic: set`` (mappo;
:func:`training.batched_policy.build_networks`) or the UAV's own input (ippo). Behaviour cloning
plays the expert on every component (:func:`training.imitation.collect`); with the set critic
the cloning trains the actor only (the demonstrations are rows of single UAVs, not teams)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .batched_trainer import Trainer


class MixTrainer:
    """One run over the components of ``cfg["mix"]`` (module docstring).

    Args:
        cfg: :func:`training.batched_settings._run_cfg` of the run's arguments, with a ``mix``.
    """

    def __init__(self, cfg: dict[str, Any]) -> None:
        from .batched_settings import ppo_settings
        from .mix import component_cfg, components

        self.cfg = cfg
        parts = components(cfg)
        total = sum(n_envs for _, n_envs, _ in parts)
        # every component plays frames_per_batch / (all its episodes) steps per rollout
        steps = ppo_settings(cfg["algo_kwargs"], total)["frames_per_batch"] // total
        self.parts: list[Trainer] = []
        first: Trainer | None = None
        for kwargs, n_envs, offset in parts:
            # the first component (offset 0) also seeds torch and the generators
            part_cfg = {**component_cfg(cfg, kwargs), "n_envs": n_envs,
                        "seed": int(cfg["seed"]) + offset}  # fmt: skip
            trainer = Trainer(part_cfg, shared=first, steps=steps)
            first = first or trainer
            self.parts.append(trainer)
        self.first = first
        self.steps = self.first.steps
        self.actor, self.critic = self.first.actor, self.first.critic
        self.dims = self.first.dims
        self.n_envs = total
        size = int(self.first.ppo["minibatch_size"])
        self.sizes = [round(size * p.n / total) for p in self.parts]
        if min(self.sizes) < 2:  # one frame has no spread to standardise its advantages by
            raise ValueError(
                f"algo_kwargs.minibatch_size ({size}) gives a component of the mix "
                f"{min(self.sizes)} frame(s) per minibatch (its share of the episodes); each "
                "needs at least 2: raise minibatch_size or that component's n_envs"
            )
        rows = [s * p.a for s, p in zip(self.sizes, self.parts, strict=True)]
        self.weights = [r / sum(rows) for r in rows]
        self.episodes: list[dict[str, Any]] = []

    @property
    def agent_steps(self) -> int:
        return sum(p.agent_steps for p in self.parts)

    @property
    def rows_per_rollout(self) -> int:
        return sum(p.rows_per_rollout for p in self.parts)

    @property
    def step_seconds(self) -> float:
        return sum(p.step_seconds for p in self.parts)

    def rollout(self) -> None:
        """:meth:`Trainer.rollout` of every component; their finished episodes together."""
        for part in self.parts:
            part.rollout()
            self.episodes.extend(part.episodes)
            part.episodes = []

    def batch(self) -> list[Any]:
        return [part.batch() for part in self.parts]

    def anneal(self, progress: float) -> float:
        return self.first.anneal(progress)  # one actor for every component

    def update(self, datas: list[Any], progress: float) -> dict[str, float]:
        return self.first.update_parts(datas, self.sizes, self.weights, progress)

    def pretrain(self, settings: Mapping[str, Any], out: Path) -> dict[str, Any]:
        return self.first.pretrain(settings, out, cfg=self.cfg)

    def imitation_step(self) -> float:
        return self.first.imitation_step(self.agent_steps)

    def save(self, path: Path) -> None:
        self.first.save(path)

    def close(self) -> None:
        for part in self.parts:
            part.close()
