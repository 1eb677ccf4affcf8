"""The state and the steps of one MAPPO / IPPO run (:class:`Trainer`), which
:func:`training.batched_ppo.main` drives.

Each iteration plays ``frames_per_batch`` team frames (episode-steps; ``n_envs`` episodes of
``frames_per_batch / n_envs`` steps) on :class:`uavsurv_envs.torchrl_env.VectorTorchRLEnv`
(one numpy call per step for every episode, same-step auto-reset handed over through TorchRL's
partial ``_reset``), then runs ``num_epochs`` passes of TorchRL's ``ClipPPOLoss`` over
minibatches of ``minibatch_size`` frames (every UAV of a frame together), with advantages
from TorchRL's ``GAE`` on values computed during the rollout. The actor is shared by the UAVs
(parameter sharing) and samples from TorchRL's ``MaskedCategorical`` on the env's masks; the
critic reads the global picture (``mappo``) or each UAV's own input (``ippo``), see
:mod:`training.batched_policy`. The inputs and the optional potential-based shaping are the
SB3 path's (:mod:`training.features`), so a run evaluates exactly as it trained.

Behaviour cloning (``imitation:``, the SB3 path's keys, :mod:`training.imitation`): the same
demonstrations (:func:`training.imitation.collect`), cross-entropy of the masked actor and
``value_coef`` x MSE of the critic on the expert's returns before training, then the fading
imitation loss, ``steps_per_rollout`` minibatch steps after each rollout.

Device (``device``: ``cpu``, ``cuda``, ``cuda:N``, ``mps`` or ``auto``): the learner — the
networks, the rollout buffers, ClipPPOLoss, GAE and the cloning data — lives there; the vector
env, the input features and the shaping stay numpy on the CPU, and each step's inputs are
copied to the device and the actions back (one transfer of ``N x A`` rows each way). The
rollout's samples are drawn on the device; saved models hold CPU tensors, and the periodic
evaluation samples on the CPU. A device this torch cannot use is refused before anything is
written. (This machine has no GPU: only ``cpu`` is measured and tested here.)

Randomness: torch's initialisation from ``seed``; the rollout's samples and the minibatch
order from their own ``torch.Generator`` streams (seeded from ``seed``); the env's episodes
from the vector env's per-slot seeds ``seed, seed + 1, ...``. The same seed on the same
machine (and ``torch_threads``) gives the same run.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .batched_policy import build_networks, critic_kind, critic_picture, net_settings, save_model
from .batched_settings import ppo_settings
from .tokens import EpisodeTokens


class Trainer:
    """State of one run: env, networks, TorchRL loss and GAE, buffers (module docstring).

    Args:
        cfg: :func:`_run_cfg` of the run's arguments.
    """

    def __init__(self, cfg: dict[str, Any], shared: Trainer | None = None,
                 steps: int | None = None) -> None:  # fmt: skip
        """``shared``: a mix's first component (:class:`training.batched_mix.MixTrainer`): this
        one plays its own env (``cfg``'s ``env_kwargs``, ``n_envs`` and ``seed``) through the
        first one's networks, loss, optimiser and generators; ``steps`` per rollout (default
        ``frames_per_batch / n_envs``)."""
        import torch
        from tensordict.nn import TensorDictModule
        from torchrl.modules import MaskedCategorical, ProbabilisticActor
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        from uavsurv_envs.torchrl_env import GROUP, make_torchrl_env

        from .batched_policy import resolve_device
        from .policy import _tuples, features_for
        from .shaping import search_potential

        self.cfg = cfg
        self.algo = cfg["algo"]
        self.ppo = ppo_settings(cfg["algo_kwargs"], cfg["n_envs"] if steps is None else 1)
        self.net = {**net_settings(cfg["policy_kwargs"]),
                    "critic": "set" if cfg.get("critic") == "set" else None}  # fmt: skip
        if self.ppo["final_temperature"] < 1.0:  # (old runs' models have no such layer)
            self.net["temperature"] = True
        if shared is None:
            torch.manual_seed(int(cfg["seed"]))
        env_kwargs = {k: _tuples(v) for k, v in cfg["env_kwargs"].items()}
        self.env = make_torchrl_env(cfg["env"], cfg["n_envs"], int(cfg["seed"]), **env_kwargs)
        venv = self.env.vector_env
        self.config = venv.config
        self.n, self.a = self.env.n_envs, self.env.n_agents
        self.steps = self.ppo["frames_per_batch"] // self.n if steps is None else int(steps)
        self.features = features_for(cfg)
        self.agent_index = np.tile(np.arange(self.a), self.n)
        self.tokens = (EpisodeTokens(self.n, self.a, self.features.ranked_tokens)
                       if self.features.token_id else None)  # fmt: skip
        self.critic_kind = critic_kind(self.algo, self.net)
        self.central = self.critic_kind == "central"
        self.agent_steps = 0
        self.episodes: list[dict[str, Any]] = []  # finished in the current iteration
        self._inputs_cache: tuple[Any, Any, Any] | None = None
        probe = np.zeros((1, 0))  # the set critic reads the UAVs' inputs, not a picture
        if self.critic_kind != "set":
            probe = critic_picture(cfg["env"], venv.state(), venv.action_masks(), self.config)
        self.dims = {"n_agents": self.a, "n_actions": self.env.n_actions,
                     "actor_dim": self.features.dim, "critic_dim": int(probe.shape[1])}  # fmt: skip
        shaping = dict(cfg.get("shaping") or {})
        self.w_h, self.w_c = float(shaping.get("entropy", 0.0)), float(shaping.get("confirm", 0.0))
        self.theta_plus = float(getattr(self.config, "theta_plus", 0.99))
        self._potential = search_potential
        if shared is not None:
            if shared.dims["actor_dim"] != self.dims["actor_dim"]:
                raise ValueError("a mix's components need inputs of one length: "
                                 f"{self.dims['actor_dim']} vs "
                                 f"{shared.dims['actor_dim']}")  # fmt: skip
            for name in ("device", "actor", "critic", "policy_module", "value_module", "loss",
                         "gae", "params", "optimizer", "sample_gen", "batch_gen"):  # fmt: skip
                setattr(self, name, getattr(shared, name))
            self._make_buffers()
            return
        self.device = resolve_device(cfg.get("device", "cpu"))
        self.actor, self.critic = build_networks(self.algo, self.dims, self.net,
                                                 self.ppo["share_param_critic"])  # fmt: skip
        self.actor.to(self.device)
        self.critic.to(self.device)

        critic_key = "picture" if self.central else (GROUP, "x")
        actor_module = TensorDictModule(self.actor, in_keys=[(GROUP, "x")],
                                        out_keys=[(GROUP, "logits")])  # fmt: skip
        self.policy_module = ProbabilisticActor(
            actor_module,
            in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")},
            out_keys=[(GROUP, "action")],
            distribution_class=MaskedCategorical,
            return_log_prob=True,
            log_prob_key=(GROUP, "action_log_prob"),
        )
        self.value_module = TensorDictModule(self.critic, in_keys=[critic_key],
                                             out_keys=[(GROUP, "state_value")])  # fmt: skip
        p = self.ppo
        self.loss = ClipPPOLoss(
            actor_network=self.policy_module,
            critic_network=self.value_module,
            clip_epsilon=p["clip_epsilon"],
            entropy_coeff=p["entropy_coef"],
            critic_coeff=p["critic_coef"],
            loss_critic_type=p["loss_critic_type"],
            normalize_advantage=p["normalize_advantage"],
            normalize_advantage_exclude_dims=(-2,),  # statistics per UAV (TorchRL multi-agent)
            functional=False,
        )
        # the keys the loss and GAE share: the agents' group's entries of the rollout
        value_keys = {"value": (GROUP, "state_value"), "advantage": (GROUP, "advantage"),
                      "value_target": (GROUP, "value_target"), "reward": (GROUP, "reward"),
                      "done": (GROUP, "done"), "terminated": (GROUP, "terminated")}  # fmt: skip
        self.loss.set_keys(
            action=(GROUP, "action"), sample_log_prob=(GROUP, "action_log_prob"), **value_keys
        )
        self.gae = GAE(gamma=p["gamma"], lmbda=p["lmbda"], value_network=None, time_dim=0)
        self.gae.set_keys(**value_keys)
        self.loss.to(self.device)
        self.params = [*self.actor.parameters(), *self.critic.parameters()]
        self.optimizer = torch.optim.Adam(self.params, lr=p["lr"], eps=1e-5)
        seed = int(cfg["seed"])
        # samples on the learner's device; minibatch orders on the CPU (the same on any device)
        self.sample_gen = torch.Generator(device=self.device).manual_seed(seed * 2 + 1)
        self.batch_gen = torch.Generator().manual_seed(seed * 2 + 2)
        self._make_buffers()
        self.demo: Any = None
        self.imitation: dict[str, Any] = {}

    def _make_buffers(self) -> None:
        """The rollout's buffers on the learner's device, then the first reset."""
        import torch

        t, n, a = self.steps, self.n, self.a
        dev = self.device
        self.buf = {
            "x": torch.zeros(t, n, a, self.dims["actor_dim"], device=dev),
            "mask": torch.zeros(t, n, a, self.env.n_actions, dtype=torch.bool, device=dev),
            "action": torch.zeros(t, n, a, dtype=torch.int64, device=dev),
            "log_prob": torch.zeros(t, n, a, device=dev),
            "value": torch.zeros(t, n, a, 1, device=dev),
            "next_value": torch.zeros(t, n, a, 1, device=dev),
            "reward": torch.zeros(t, n, a, 1, device=dev),
            "done": torch.zeros(t, n, a, 1, dtype=torch.bool, device=dev),
            "terminated": torch.zeros(t, n, a, 1, dtype=torch.bool, device=dev),
        }
        if self.central:
            self.buf["picture"] = torch.zeros(t, n, self.dims["critic_dim"], device=dev)
        self.td = self.env.reset()
        self._phi = self._phi_of(self.td)

    # -- inputs -------------------------------------------------------------------------------
    def inputs(self, td: Any) -> tuple[Any, Any, Any]:
        """``(x (N, A, D), masks (N, A, n), critic input)`` of a root tensordict."""
        import torch

        from uavsurv_envs.torchrl_env import GROUP

        raw = td.get((GROUP, "observation")).numpy()
        masks = td.get((GROUP, "action_mask"))
        ids = (self.agent_index if self.tokens is None
               else self.tokens(td.get("episode_seed").numpy()))  # fmt: skip
        x = torch.from_numpy(self.features(raw.reshape(self.n * self.a, -1), ids))
        x = x.view(self.n, self.a, -1).to(self.device)
        if not self.central:
            return x, masks.to(self.device), x
        state = td.get("state").numpy()
        picture = critic_picture(self.cfg["env"], state, masks.numpy().view(np.int8), self.config)
        return x, masks.to(self.device), torch.from_numpy(picture).to(self.device)

    def _phi_of(self, td: Any) -> np.ndarray | None:
        """``(N,)`` shaping potentials of the UAVs' maps (None without shaping)."""
        if not (self.w_h or self.w_c):
            return None
        from uavsurv_envs.torchrl_env import GROUP

        raw = td.get((GROUP, "observation")).numpy()
        cells = self.features.raw_dim // self.features.obs_shape[0]
        prob = raw.reshape(self.n, self.a, -1)[:, :, :cells]
        return self._potential(prob, self.w_h, self.w_c, self.theta_plus)

    # -- rollout ------------------------------------------------------------------------------
    def rollout(self) -> None:
        """Play ``steps`` steps of every episode into the buffers (module docstring)."""
        import torch

        from uavsurv_envs.torchrl_env import GROUP

        from .batched_policy import masked_actions

        b, env = self.buf, self.env
        gamma = float(self.ppo["gamma"])
        td = self.td
        cached = self._inputs_cache
        x, masks, critic_in = cached if cached is not None else self.inputs(td)
        with torch.no_grad():
            value = self.critic(critic_in)
            for t in range(self.steps):
                logits = self.actor(x)
                action = masked_actions(logits, masks, False, self.sample_gen)
                log_prob = torch.log_softmax(logits.masked_fill(~masks, -math.inf), -1)
                b["x"][t] = x
                b["mask"][t] = masks
                b["action"][t] = action
                b["log_prob"][t] = log_prob.gather(-1, action.unsqueeze(-1)).squeeze(-1)
                b["value"][t] = value
                if self.central:
                    b["picture"][t] = critic_in
                td.set((GROUP, "action"), action.cpu())
                stepped, td = env.step_and_maybe_reset(td)
                nxt = stepped.get("next")
                reward = nxt.get((GROUP, "reward"))[:, 0, 0].numpy().astype(np.float64)
                done = nxt.get("done")[:, 0].numpy()
                if self._phi is not None:
                    phi_next = self._phi_of(td)  # the next root: new episodes where done
                    reward = reward + np.where(done, 0.0, gamma * phi_next) - self._phi
                    self._phi = phi_next
                b["reward"][t] = torch.from_numpy(reward.astype(np.float32)).view(-1, 1, 1)
                b["done"][t] = nxt.get((GROUP, "done")).to(self.device)
                b["terminated"][t] = nxt.get((GROUP, "terminated")).to(self.device)
                x, masks, critic_in = self.inputs(td)
                value = self.critic(critic_in)
                next_value = value
                cut = done & ~nxt.get("terminated")[:, 0].numpy()
                if cut.any():  # a time limit: bootstrap from the episode's final observation
                    final = self.inputs(nxt)[2]
                    next_value = value.clone()
                    rows = torch.from_numpy(np.flatnonzero(cut)).to(self.device)
                    next_value[rows] = self.critic(final[rows])
                b["next_value"][t] = next_value
                self._collect_episodes()
        self.td = td
        self._inputs_cache = (x, masks, critic_in)
        self.agent_steps += self.steps * self.n * self.a

    def _collect_episodes(self) -> None:
        venv_done = self.env.last_finished
        if venv_done:
            self.episodes.extend(venv_done)

    # -- update -------------------------------------------------------------------------------
    def batch(self) -> Any:
        """The rollout as a ``[T, N]`` tensordict with GAE's advantages and value targets."""
        from tensordict import TensorDict

        from uavsurv_envs.torchrl_env import GROUP

        b, t, n, a = self.buf, self.steps, self.n, self.a
        data = TensorDict(
            {
                GROUP: TensorDict(
                    {"x": b["x"], "action_mask": b["mask"], "action": b["action"],
                     "action_log_prob": b["log_prob"], "state_value": b["value"]},
                    batch_size=(t, n, a),
                ),
                "next": TensorDict(
                    {GROUP: TensorDict(
                        {"reward": b["reward"], "done": b["done"],
                         "terminated": b["terminated"], "state_value": b["next_value"]},
                        batch_size=(t, n, a))},
                    batch_size=(t, n),
                ),
            },
            batch_size=(t, n),
        )  # fmt: skip
        if self.central:
            data.set("picture", b["picture"])
        self.gae(data)
        return data

    def anneal(self, progress: float) -> float:
        """Set the policy's temperature for the next rollout and update: linearly from 1 at
        ``progress`` 0 to ``algo_kwargs.final_temperature`` at 1 (the run's share done: of its
        timesteps or of its time limit, whichever is further); returns it (1 without the
        layer). Set between iterations only, so a rollout's log-probabilities and its update's
        are of one distribution. With a time limit the schedule follows the wall clock, so two
        runs of one seed on a machine under another load get other temperatures (as the time
        limit's stop already gives them other lengths); a run without one is reproducible."""
        final = float(self.ppo["final_temperature"])
        if final >= 1.0:
            return 1.0
        tau = 1.0 - (1.0 - final) * min(max(float(progress), 0.0), 1.0)
        self.actor[-1].tau.fill_(tau)
        return tau

    def update(self, data: Any, progress: float) -> dict[str, float]:
        """``num_epochs`` passes of ClipPPOLoss over minibatches; the last pass's means."""
        return self.update_parts([data], [self.ppo["minibatch_size"]], [1.0], progress)

    def update_parts(self, datas: list[Any], sizes: list[int], weights: list[float],
                     progress: float) -> dict[str, float]:  # fmt: skip
        """:meth:`update` over the rollouts of several envs (a mix's components, each with its
        own team size): every optimiser step takes ``sizes[k]`` frames of each rollout ``k``
        (a permutation of its frames per epoch) and the sum of their losses, rollout ``k``'s
        weighted by ``weights[k]`` (its share of the UAV rows)."""
        import torch

        p = self.ppo
        if p["anneal_lr"]:
            for group in self.optimizer.param_groups:
                group["lr"] = p["lr"] * max(1.0 - progress, 0.0)
        flats = [data.exclude("next").reshape(-1) for data in datas]
        n_steps = min(flat.batch_size[0] // size for flat, size in zip(flats, sizes, strict=True))
        sums: dict[str, float] = {}
        count = 0
        for _ in range(p["num_epochs"]):
            orders = [torch.randperm(flat.batch_size[0], generator=self.batch_gen).to(self.device)
                      for flat in flats]  # fmt: skip
            sums, count = {}, 0
            for step in range(n_steps):
                total, outs = None, []
                for flat, order, size, w in zip(flats, orders, sizes, weights, strict=True):
                    out = self.loss(flat[order[step * size : (step + 1) * size]])
                    part = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                    part = part if w == 1.0 else w * part
                    total = part if total is None else total + part
                    outs.append((w, out))
                self.optimizer.zero_grad(set_to_none=True)
                total.backward()
                if p["clip_grad_norm"]:
                    torch.nn.utils.clip_grad_norm_(self.params, p["clip_grad_val"])
                self.optimizer.step()
                for key in ("loss_objective", "loss_critic", "loss_entropy", "entropy",
                            "kl_approx", "clip_fraction"):  # fmt: skip
                    sums[key] = sums.get(key, 0.0) + sum(w * float(out[key].detach())
                                                         for w, out in outs)  # fmt: skip
                count += 1
        return {k: v / max(count, 1) for k, v in sums.items()}

    # -- behaviour cloning --------------------------------------------------------------------
    def pretrain(self, settings: Mapping[str, Any], out: Path,
                 cfg: Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
        """Behaviour cloning of the expert's demonstrations (module docstring) on ``cfg``'s
        env (default the trainer's; a mix's whole config plays every component)."""
        import torch

        from .imitation import collect

        start = time.perf_counter()
        demo_cfg = {**(cfg or self.cfg), "critic": "central" if self.central else "local"}
        demo = collect(demo_cfg, settings)
        d = self.dims["actor_dim"]
        parts = {
            "x": torch.from_numpy(demo.x[:, :d]),
            "critic": torch.from_numpy(demo.x[:, d:] if self.central else demo.x),
            "action": torch.from_numpy(demo.actions),
            "mask": torch.from_numpy(demo.masks > 0),
            "return": torch.from_numpy(demo.returns),
        }
        self.demo = {k: v.to(self.device) for k, v in parts.items()}
        weights = None
        if settings.get("class_weights", "none") == "balanced":
            weights = torch.as_tensor(demo.class_weights(self.env.n_actions), dtype=torch.float32,
                                      device=self.device)  # fmt: skip
        self.imitation = {**dict(settings), "weights": weights}
        stats: dict[str, Any] = {"expert": settings["expert"],
                                 "collect_seconds": time.perf_counter() - start}  # fmt: skip
        params = self.params
        optimizer = torch.optim.Adam(params, lr=float(settings["learning_rate"]))
        gen = torch.Generator().manual_seed(int(self.cfg["seed"]))
        m = len(demo.actions)
        size = min(int(settings["batch_size"]), m)
        loss_mean = acc_mean = math.nan
        t0 = time.perf_counter()
        for _ in range(int(settings["epochs"])):
            order = torch.randperm(m, generator=gen).to(self.device)
            losses, accs = [], []
            for lo in range(0, m - size + 1, size):
                idx = order[lo : lo + size]
                loss, acc = self._imitation_loss(idx, float(settings["value_coef"]))
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(params, 0.5)
                optimizer.step()
                losses.append(float(loss.detach()))
                accs.append(float(acc))
            loss_mean, acc_mean = float(np.mean(losses)), float(np.mean(accs))
        stats.update(pairs=float(m), episodes=float(demo.episodes),
                     epochs=float(settings["epochs"]), seconds=time.perf_counter() - t0,
                     loss=loss_mean, accuracy=acc_mean)  # fmt: skip
        with open(out / "imitation.json", "w") as fh:
            json.dump(stats, fh, indent=2)
        return stats

    def _imitation_loss(self, idx: Any, value_coef: float) -> tuple[Any, Any]:
        import torch

        demo = self.demo
        logits = self.actor(demo["x"][idx]).masked_fill(~demo["mask"][idx], -1e8)
        target = demo["action"][idx]
        loss = torch.nn.functional.cross_entropy(logits, target,
                                                 weight=self.imitation.get("weights"))  # fmt: skip
        if value_coef > 0 and self.critic_kind != "set":  # the set critic needs whole teams
            value = self.critic(demo["critic"][idx])
            value = value[..., 0, 0] if self.central else value[..., 0]
            loss = loss + value_coef * torch.nn.functional.mse_loss(value, demo["return"][idx])
        accuracy = (logits.argmax(dim=-1) == target).float().mean()
        return loss, accuracy

    def imitation_step(self, agent_steps: int | None = None) -> float:
        """The fading imitation loss after a rollout (0 when off or faded), faded over the
        run's ``agent_steps`` (default this trainer's)."""
        import torch

        s = self.imitation
        if self.demo is None or float(s.get("loss_coef", 0.0)) <= 0:
            return 0.0
        steps = self.agent_steps if agent_steps is None else agent_steps
        coef = float(s["loss_coef"]) * max(0.0, 1.0 - steps / float(s["fade_timesteps"]))
        if coef <= 0:
            return 0.0
        m = len(self.demo["action"])
        size = min(int(s["batch_size"]), m)
        for _ in range(int(s["steps_per_rollout"])):
            idx = torch.randint(0, m, (size,), generator=self.batch_gen).to(self.device)
            loss, _ = self._imitation_loss(idx, 0.0)
            self.optimizer.zero_grad(set_to_none=True)
            (coef * loss).backward()
            torch.nn.utils.clip_grad_norm_(self.params, 0.5)
            self.optimizer.step()
        return coef

    @property
    def rows_per_rollout(self) -> int:
        """Agent-steps one :meth:`rollout` plays."""
        return self.steps * self.n * self.a

    @property
    def step_seconds(self) -> float:
        """Seconds the env has spent stepping so far."""
        return float(self.env.step_seconds)

    def close(self) -> None:
        self.env.close()

    def save(self, path: Path) -> None:
        save_model(path, self.algo, self.dims, self.net, self.ppo["share_param_critic"],
                   self.actor, self.critic)  # fmt: skip
