"""The networks of the batched MAPPO / IPPO trainer (:mod:`training.batched_ppo`), their saved
form, and a saved run as a policy of the baselines' interface (``--algos mappo:DIR``).

Networks (parameter sharing: one actor for every UAV)
    * actor: an MLP on the UAV's own input (:class:`training.features.ObsFeatures`, as the SB3
      path's shared policy) to ``n_actions`` logits; actions are drawn from TorchRL's
      ``MaskedCategorical`` on the env's action mask (a forbidden move has probability 0).
    * critic, ``mappo``: an MLP on the episode's global picture (the coordinator's observation,
      the layout of :func:`training.mappo.critic_inputs`: the env's ``state()`` without the
      true targets, for search) giving one value shared by the UAVs (``share_param_critic``)
      or one per UAV; ``ippo``: an MLP on each UAV's own input (shared or, with
      ``share_param_critic: false``, one per UAV through TorchRL's ``MultiAgentMLP``).

    Hidden layers ``policy_kwargs.net_arch`` (a list, or ``{pi: [...], vf: [...]}``, as SB3's),
    activation ``policy_kwargs.activation_fn`` (``tanh``, SB3's default, or ``relu``);
    orthogonal initialisation with SB3's gains (``sqrt 2`` hidden, 0.01 policy head, 1 value
    head).

Saved model (``model.pt``, ``best_model.pt``, ``checkpoints/model_<steps>_steps.pt``)
    ``torch.save`` of ``{"format": 1, "algo", "dims": {...}, "net": {...}, "state_dict"}``: the
    network settings beside the weights, so :func:`load_policy` rebuilds it without the trainer;
    the run's ``config.yaml`` beside it gives the env and the input features.

Policy (:class:`BatchedPPOPolicy`, ``make_policy("mappo:runs/x")``)
    Acts from the ParallelEnv's observations exactly as in training (the actor only: execution
    is decentralised), masked by ``infos[agent]["action_mask"]``; greedy by default,
    ``deterministic=False`` samples with the policy's own generator (Gumbel-max, seeded by the
    episode seed). :func:`evaluate_model` plays many episodes at once on the vector env (the
    trainer's periodic evaluation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..baselines.base import Policy
from .features import ObsFeatures
from .policy import TrainedPolicy, features_for, load_trained, play_batched, summarize
from .tokens import episode_tokens

BATCHED_ALGOS = ("mappo", "ippo")
"""``algo`` values trained by :mod:`training.batched_ppo`: MAPPO (central critic on the
global picture) and IPPO (critic on the UAV's own input)."""
MODEL_FILE = "model.pt"
FORMAT = 1
ACTIVATIONS = ("tanh", "relu")


def net_settings(policy_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``{"pi": [...], "vf": [...], "activation": ...}`` of a run's ``policy_kwargs``.

    Raises:
        ValueError: unknown key, or widths that are not positive integers.
    """
    kwargs = dict(policy_kwargs or {})
    bad = sorted(set(kwargs) - {"net_arch", "activation_fn"})
    if bad:
        raise ValueError(f"unknown policy_kwargs {bad} for mappo/ippo; allowed: "
                         "['activation_fn', 'net_arch']")  # fmt: skip
    arch = kwargs.get("net_arch", [64, 64])
    if isinstance(arch, Mapping):
        unknown = sorted(set(arch) - {"pi", "vf"})
        if unknown:
            raise ValueError(f"policy_kwargs.net_arch takes pi and vf, got {unknown}")
        pi, vf = list(arch.get("pi", [])), list(arch.get("vf", []))
    else:
        pi = vf = list(arch or [])
    for width in (*pi, *vf):
        if isinstance(width, bool) or not isinstance(width, int) or width < 1:
            raise ValueError(f"policy_kwargs.net_arch widths must be integers >= 1, got {arch!r}")
    activation = str(kwargs.get("activation_fn", "tanh")).lower()
    if activation not in ACTIVATIONS:
        raise ValueError(
            f"policy_kwargs.activation_fn must be one of {list(ACTIVATIONS)}, got {activation!r}"
        )
    return {"pi": pi, "vf": vf, "activation": activation}


def critic_picture(env: str, state: np.ndarray, masks: np.ndarray, config: Any) -> np.ndarray:
    """``(N, S)`` float32 the MAPPO critic's input of ``N`` episodes from their states and action
    masks: the coordinator's observation (:mod:`uavsurv_envs.coordinator`), flattened."""
    from uavsurv_envs import coordinator

    n = state.shape[0]
    if env == "search":
        picture = coordinator.search_coordinator_batch(state, config.state_targets)
    else:
        picture = coordinator.observation_coordinator_batch(
            state, masks, config.n_uavs, config.n_targets
        )
    return picture.reshape(n, -1)


CRITIC_KINDS = ("central", "set", "local")
"""The batched critics: ``central`` (mappo: the global picture), ``set`` (mappo: the team's
inputs as a set, any grid and team size) and ``local`` (ippo: the UAV's own input)."""


def critic_kind(algo: str, net: Mapping[str, Any]) -> str:
    """The critic of a run's networks: ``net["critic"]`` where set (``critic: set``), else
    ``central`` for mappo and ``local`` for ippo (models saved before the set critic)."""
    kind = str(net.get("critic") or ("central" if algo == "mappo" else "local"))
    if kind not in CRITIC_KINDS:
        raise ValueError(f"critic must be one of {list(CRITIC_KINDS)}, got {kind!r}")
    return kind


def _mlp(n_in: int, widths: list[int], n_out: int, activation: str, head_gain: float) -> Any:
    from torch import nn

    act = nn.Tanh if activation == "tanh" else nn.ReLU
    layers: list[nn.Module] = []
    for width in widths:
        linear = nn.Linear(n_in, width)
        nn.init.orthogonal_(linear.weight, math.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers += [linear, act()]
        n_in = width
    head = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(head.weight, head_gain)
    nn.init.zeros_(head.bias)
    return nn.Sequential(*layers, head)


def temperature_layer() -> Any:
    """The actor's last layer with ``algo_kwargs.final_temperature < 1``: the logits divided by
    a temperature ``tau`` (a buffer, so a saved model keeps its last value;
    :meth:`training.batched_trainer.Trainer.anneal` sets it). Dividing by ``tau > 0`` keeps
    every logit's order: the greedy move is the same at any ``tau``; sampling at ``tau < 1``
    is sharper, nearer the greedy policy."""
    import torch
    from torch import nn

    class Temperature(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("tau", torch.ones(()))

        def forward(self, logits: torch.Tensor) -> torch.Tensor:
            return logits / self.tau

    return Temperature()


def build_networks(algo: str, dims: Mapping[str, int], net: Mapping[str, Any],
                   share_param_critic: bool = True) -> tuple[Any, Any]:  # fmt: skip
    """``(actor, critic)`` torch modules of :data:`BATCHED_ALGOS` ``algo`` (module docstring).

    ``net["temperature"]`` (true for runs with ``algo_kwargs.final_temperature < 1``): the
    actor ends with :func:`temperature_layer`.

    ``actor``: ``(..., A, actor_dim)`` -> ``(..., A, n_actions)`` logits. ``critic``: mappo
    ``(..., critic_dim)`` -> ``(..., A, 1)``; mappo with ``net["critic"] == "set"`` and ippo
    ``(..., A, actor_dim)`` -> ``(..., A, 1)``.
    """
    import torch
    from torch import nn

    a, n_actions = int(dims["n_agents"]), int(dims["n_actions"])
    actor = _mlp(int(dims["actor_dim"]), list(net["pi"]), n_actions, net["activation"], 0.01)
    if net.get("temperature"):
        actor.append(temperature_layer())

    class CentralCritic(nn.Module):
        """The global picture to one value per UAV (a shared one, expanded, by default)."""

        def __init__(self) -> None:
            super().__init__()
            self.n_out = 1 if share_param_critic else a
            self.net = _mlp(int(dims["critic_dim"]), list(net["vf"]), self.n_out,
                            net["activation"], 1.0)  # fmt: skip

        def forward(self, picture: torch.Tensor) -> torch.Tensor:
            value = self.net(picture).unsqueeze(-1)  # (..., n_out, 1)
            return value.expand(*value.shape[:-2], a, 1)

    class SetCritic(nn.Module):
        """Any team size, any UAV order (DeepSets, Zaheer et al. 2017): each UAV's input
        embedded, then its value from its own embedding beside the mean of the team's:
        ``V_i = rho(phi(x_i), mean_j phi(x_j))``. Relabelling the UAVs relabels the values; a
        team of any size gives one value per UAV."""

        def __init__(self) -> None:
            super().__init__()
            widths = list(net["vf"]) or [64]
            self.embed = _mlp(int(dims["actor_dim"]), [], widths[0], net["activation"],
                              math.sqrt(2))  # fmt: skip
            self.act = nn.Tanh() if net["activation"] == "tanh" else nn.ReLU()
            self.head = _mlp(2 * widths[0], widths[1:], 1, net["activation"], 1.0)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            e = self.act(self.embed(x))  # (..., A, H)
            pooled = e.mean(dim=-2, keepdim=True).expand_as(e)
            return self.head(torch.cat([e, pooled], dim=-1))

    kind = critic_kind(algo, net)
    if kind == "central":
        critic: nn.Module = CentralCritic()
    elif kind == "set":
        critic = SetCritic()
    elif share_param_critic:
        critic = _mlp(int(dims["actor_dim"]), list(net["vf"]), 1, net["activation"], 1.0)
    else:
        from torchrl.modules import MultiAgentMLP

        act = nn.Tanh if net["activation"] == "tanh" else nn.ReLU
        critic = MultiAgentMLP(
            n_agent_inputs=int(dims["actor_dim"]), n_agent_outputs=1, n_agents=a,
            centralized=False, share_params=False, num_cells=list(net["vf"]),
            activation_class=act,
        )  # fmt: skip
    return actor, critic


def save_model(path: str | Path, algo: str, dims: Mapping[str, int], net: Mapping[str, Any],
               share_param_critic: bool, actor: Any, critic: Any) -> None:  # fmt: skip
    """Write the networks and their settings to ``path`` atomically (temporary file, rename)."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT,
        "algo": algo,
        "dims": dict(dims),
        "net": dict(net),
        "share_param_critic": bool(share_param_critic),
        "actor": {k: v.cpu() for k, v in actor.state_dict().items()},  # loads on any machine
        "critic": {k: v.cpu() for k, v in critic.state_dict().items()},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def load_model(path: str | Path) -> tuple[dict[str, Any], Any, Any]:
    """``(blob, actor, critic)`` of a :func:`save_model` file, the networks in eval mode.

    Raises:
        ValueError: not a model of this trainer.
    """
    import torch

    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path} is not a mappo/ippo model of training.batched_ppo")
    actor, critic = build_networks(blob["algo"], blob["dims"], blob["net"],
                                   blob["share_param_critic"])  # fmt: skip
    actor.load_state_dict(blob["actor"])
    critic.load_state_dict(blob["critic"])
    actor.eval()
    critic.eval()
    return blob, actor, critic


def read_run(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(model path, run config)`` of a run folder or of a ``.pt`` model inside one.

    Raises:
        FileNotFoundError: no model or no ``config.yaml`` beside it.
        ValueError: the config is not a mappo/ippo run's.
    """
    import yaml

    path = Path(path)
    model = path / MODEL_FILE if path.is_dir() else path
    if not model.exists():
        raise FileNotFoundError(f"no model at {model} (a run folder of algo mappo or ippo)")
    config = model.parent / "config.yaml"
    if not config.exists():
        raise FileNotFoundError(f"no config.yaml beside {model} (written by training.train)")
    with open(config) as fh:
        cfg = yaml.safe_load(fh)
    if not isinstance(cfg, dict) or str(cfg.get("algo", "")).lower() not in BATCHED_ALGOS:
        raise ValueError(f"{config} is not the config of a mappo/ippo run")
    return model, cfg


def resolve_device(device: str) -> Any:
    """The ``torch.device`` of a run's ``device`` setting: ``"cpu"``, ``"cuda"``, ``"cuda:N"``,
    ``"mps"``, or ``"auto"`` (CUDA when available, else the CPU, as SB3's ``"auto"``).

    Raises:
        ValueError: a CUDA or MPS device this machine's torch cannot use (named).
    """
    import torch

    name = str(device)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda"):
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(name.partition(":")[2] or 0)
        if index >= count:
            raise ValueError(f"device {name!r}: this torch ({torch.__version__}) sees "
                             f"{count} CUDA device(s); use 'cpu' or 'auto'")  # fmt: skip
    if name == "mps" and not torch.backends.mps.is_available():
        raise ValueError("device 'mps': torch.backends.mps.is_available() is False; use 'cpu'")
    return torch.device(name)


def masked_actions(logits: Any, masks: Any, deterministic: bool, generator: Any = None) -> Any:
    """Actions ``(...)`` int64 from logits ``(..., n)`` and bool masks ``(..., n)``: the argmax,
    or a sample (Gumbel-max, from ``generator``) of the masked categorical."""
    import torch

    masked = logits.masked_fill(~masks, -math.inf)
    if not deterministic:
        u = torch.rand(masked.shape, generator=generator, dtype=masked.dtype,
                       device=masked.device)  # fmt: skip
        masked = masked - torch.log(-torch.log(u.clamp_min(1e-20)))
    return masked.argmax(dim=-1)


class BatchedPPOPolicy(TrainedPolicy):
    """A mappo/ippo run's actor acting through the baselines' interface (module docstring).

    Args:
        actor: the loaded actor network.
        cfg: the run config (``config.yaml``).
        deterministic: greedy actions (default) or samples from the policy.
    """

    def __init__(self, actor: Any, cfg: Mapping[str, Any], deterministic: bool = True) -> None:
        super().__init__(cfg)
        self.actor = actor
        self.deterministic = bool(deterministic)
        self.features: ObsFeatures = features_for(cfg)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """:meth:`TrainedPolicy.reset`; with ``agent_id: token`` the episode's tokens
        (:func:`training.tokens.episode_tokens` of ``seed``, as in training and on the vector
        env; without a seed, from the policy's own generator)."""
        super().reset(env, seed)
        a = len(self._agents)
        self._ids: np.ndarray = np.arange(a)
        if self.features.token_id:
            ranked = self.features.ranked_tokens
            if seed is not None:
                self._ids = episode_tokens(seed, a, ranked)
            else:
                drawn = self._rng.random(a)
                self._ids = (np.sort(drawn) if ranked else drawn).astype(np.float32)

    def _moves(
        self, live: list[str], observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:  # fmt: skip
        """Every live UAV's move from the actor, never one its mask forbids."""
        import torch

        raw, masks = [], []
        for agent in self._agents:
            ob = observations.get(agent)
            if ob is None:
                ob = np.zeros(self.features.obs_shape, np.float32)
            raw.append(ob["observation"] if isinstance(ob, Mapping) else ob)
            full = np.ones(self._env.action_space(agent).n, dtype=np.int8)
            masks.append(np.asarray(infos.get(agent, {}).get("action_mask", full)))
        x = self.features(np.stack(raw), self._ids)
        with torch.no_grad():
            logits = self.actor(torch.from_numpy(x)).double().numpy()
        logits = np.where(np.stack(masks) > 0, logits, -np.inf)
        if not self.deterministic:
            logits = logits + self._rng.gumbel(size=logits.shape)
        actions = logits.argmax(axis=1)
        index = {a: i for i, a in enumerate(self._agents)}
        return {a: int(actions[index[a]]) for a in live}


def load_policy(
    path: str | Path, algo: str = "mappo", deterministic: bool = True, **kwargs: Any
) -> Policy:
    """Load a mappo/ippo run folder (or its ``model.pt``) as a :class:`BatchedPPOPolicy`.

    Args:
        path: the run folder or a ``.pt`` model in it (``config.yaml`` beside it).
        algo: ``"mappo"`` or ``"ippo"``; must be the run's.
        deterministic: greedy actions.
        **kwargs: ``torch_threads`` (default 1; None leaves torch's setting alone).

    Raises:
        ValueError: unknown keyword, or ``algo`` differs from the run's.
    """
    threads = kwargs.pop("torch_threads", 1)
    if kwargs:
        raise ValueError(f"unknown arguments for a {algo} policy: {sorted(kwargs)}")

    def build(model_path: Path, cfg: dict[str, Any]) -> BatchedPPOPolicy:
        return BatchedPPOPolicy(load_model(model_path)[1], cfg, deterministic)

    return load_trained(path, algo, read_run, build, threads)


def evaluate_model(
    actor: Any,
    cfg: Mapping[str, Any],
    n_episodes: int,
    seed: int,
    deterministic: bool = True,
    max_slots: int = 500,
) -> list[dict[str, Any]]:
    """The episodes with seeds ``seed .. seed + n_episodes - 1`` of ``actor`` on the vector env
    (:func:`training.policy.play_batched`; sampling, when not deterministic, from a generator
    seeded with ``seed``)."""
    import torch

    device = next(actor.parameters()).device  # the logits come back to the CPU for sampling
    generator = torch.Generator().manual_seed(int(seed))

    def act(venv: Any, x: np.ndarray | None, infos: Mapping[str, Any]) -> np.ndarray:
        masks = torch.from_numpy(infos["action_mask"].reshape(x.shape[0], -1).view(np.bool_))
        with torch.no_grad():
            logits = actor(torch.from_numpy(x).to(device)).cpu()
        return masked_actions(logits, masks, deterministic, generator).numpy()

    return play_batched(cfg, n_episodes, seed, max_slots, act)


def evaluate_summary(actor: Any, cfg: Mapping[str, Any], n_episodes: int, seed: int,
                     deterministic: bool = True) -> dict[str, float]:  # fmt: skip
    """:func:`training.policy.summarize` of :func:`evaluate_model`; a mix (:mod:`training.mix`):
    ``n_episodes`` on each component (seeds ``seed + offset ...``), the means over components
    (as the SB3 path's periodic evaluation), ``episodes`` their total."""
    from .mix import component_cfg, components, mean_summary

    return mean_summary([
        summarize(cfg["env"], evaluate_model(actor, component_cfg(cfg, kwargs), n_episodes,
                                             seed + offset, deterministic))
        for kwargs, _, offset in components(cfg)
    ])  # fmt: skip
