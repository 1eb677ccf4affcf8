"""A model saved by :mod:`training.train` as a policy of the baselines' interface.

::

    from ..baselines.base import make_policy

    policy = make_policy("ppo:runs/search_ppo/model.zip")      # or load_policy(path, "ppo")
    env = search_v0.parallel_env(**policy.env_kwargs())        # the env the model was trained on
    obs, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(policy.act(obs, infos))

The run's ``config.yaml`` beside ``model.zip`` says which env, mode, observation features and
env settings the model was trained with; the policy builds its inputs from the ParallelEnv's
observations (shared mode, :class:`training.features.ObsFeatures`) or from the env's ``state()``
and infos (coordinator mode, :mod:`uavsurv_envs.coordinator`), exactly as in training. Its
:attr:`~baselines.base.Policy.required_env_kwargs` are the training env settings, so an
evaluation with a conflicting setting fails instead of scoring the model out of distribution.

:func:`evaluate_batched` plays many episodes of a model at once on the vector env (the seeds
``seed, ..., seed + n - 1``, the same episodes as the ParallelEnv's ``reset(seed=...)``); the
training's periodic evaluation uses it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..baselines.base import EnvShiftWarning, Policy
from .features import ObsFeatures, coordinator_batch_obs, critic_inputs, size_free
from .tokens import EpisodeTokens

ALGOS = {"ppo": "PPO", "a2c": "A2C", "dqn": "DQN", "maskable_ppo": "MaskablePPO"}
"""Algorithm names of the configs and of ``--algos NAME:PATH``; ``maskable_ppo`` is sb3-contrib's
``MaskablePPO`` (the env's ``action_masks()`` in training, the infos' masks in evaluation)."""
MASKED_ALGOS = ("maskable_ppo",)

SHAPE_KEYS = {
    "search": ("grid_shape", "n_uavs", "ground_station"),
    "observation": ("n_uavs", "n_targets"),
}
"""The env arguments that fix a learned policy's input shape (per env); a coordinator on the
search env also needs ``state_targets`` (it adds an input channel)."""


def _tuples(value: Any) -> Any:
    """Lists (from YAML) back to the tuples the env configs hold."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def algo_class(algo: str) -> type:
    """The stable-baselines3 class of ``algo`` (``"ppo"``, ``"a2c"``, ``"dqn"``, or sb3-contrib's
    ``"maskable_ppo"``).

    Raises:
        ValueError: unknown algorithm, or sb3-contrib missing for ``maskable_ppo``.
    """
    key = algo.lower()
    if key not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; available: {sorted(ALGOS)}")
    if key in MASKED_ALGOS:
        try:
            import sb3_contrib
        except ImportError:
            raise ValueError(
                f"algorithm {algo!r} needs sb3-contrib (pip install 'uavsurv[train]')"
            ) from None
        return getattr(sb3_contrib, ALGOS[key])
    import stable_baselines3

    return getattr(stable_baselines3, ALGOS[key])


def read_run(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(model path, run config)`` of a run folder or of a ``model.zip`` inside one.

    Raises:
        FileNotFoundError: no model or no ``config.yaml`` beside it.
    """
    import yaml

    path = Path(path)
    model = path / "model.zip" if path.is_dir() else path
    if not model.exists() and model.with_suffix(".zip").exists():
        model = model.with_suffix(".zip")
    if not model.exists():
        raise FileNotFoundError(f"no model at {model}")
    config = model.parent / "config.yaml"
    if not config.exists():
        raise FileNotFoundError(f"no config.yaml beside {model} (written by training.train)")
    try:
        with open(config) as fh:
            cfg = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{config} is not valid YAML: {first}") from None
    keys = ("env", "mode", "env_kwargs")
    missing = [k for k in keys if not isinstance(cfg, dict) or k not in cfg]
    if missing:
        raise ValueError(f"{config} is not a training config: no {', '.join(missing)}")
    return model, cfg


def training_env_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The run's env arguments, every one resolved by the env's config (defaults filled in)."""
    import dataclasses

    if cfg["env"] == "search":
        from uavsurv_envs.search.config import SearchConfig as config
    else:
        from uavsurv_envs.multiscale.config import ObservationConfig as config
    kwargs = {k: _tuples(v) for k, v in cfg["env_kwargs"].items()}
    resolved = dataclasses.asdict(config.create(**kwargs))
    resolved.pop("render_mode", None)
    return {k: _tuples(v) for k, v in resolved.items()}


def training_arguments(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The run's env arguments as its config gives them, its ``scenario`` preset expanded (and
    the preset's name dropped: what it sets is compared key by key)."""
    from uavsurv_envs import scenarios

    given = scenarios.apply(cfg["env"], {k: _tuples(v) for k, v in cfg["env_kwargs"].items()})
    return {k: _tuples(v) for k, v in given.items() if k != "scenario"}


def preferred_env_kwargs(cfg: Mapping[str, Any], required: Mapping[str, Any]) -> dict[str, Any]:
    """Every env argument of the run but ``required``: its :func:`training_arguments`, the others
    at the env's defaults (``max_cycles=None`` stays None: the env derives it from the grid)."""
    if cfg["env"] == "search":
        from uavsurv_envs.search.config import PARAMS
    else:
        from uavsurv_envs.multiscale.config import PARAMS
    given = training_arguments(cfg)
    skip = {"scenario", "render_mode", *required}
    return {p.name: given.get(p.name, _tuples(p.default)) for p in PARAMS if p.name not in skip}


def shape_keys(cfg: Mapping[str, Any]) -> tuple[str, ...]:
    """:data:`SHAPE_KEYS` of the run's env (with ``state_targets`` for a search coordinator);
    none for size-free inputs (:func:`training.features.size_free`)."""
    if size_free(cfg):
        return ()
    keys = SHAPE_KEYS[cfg["env"]]
    if cfg["env"] == "search" and cfg["mode"] == "coordinator":
        keys = (*keys, "state_targets")
    return keys


def features_for(cfg: Mapping[str, Any]) -> ObsFeatures | None:
    """The shared-mode input features of a run on its ``env_kwargs`` (None in coordinator
    mode)."""
    if cfg["mode"] != "shared":
        return None
    from uavsurv_envs.vector import make_vector_env

    kwargs = {k: _tuples(v) for k, v in cfg["env_kwargs"].items()}
    probe = make_vector_env(cfg["env"], 1, 0, **kwargs)
    return _features(cfg, probe.single_observation_space.shape, probe.n_uavs, probe.config)


def _features(cfg: Mapping[str, Any], obs_shape: Any, n_uavs: int, config: Any) -> ObsFeatures:
    """A run's :class:`ObsFeatures` for observations of ``obs_shape`` of ``n_uavs`` UAVs."""
    return ObsFeatures(
        cfg["env"],
        tuple(obs_shape),
        n_uavs,
        cfg["obs_features"],
        cfg.get("agent_id", True),
        config=config,
        ego_window=cfg.get("ego_window", 0),
        global_pool=cfg.get("global_pool", 0),
        cell_rank=cfg.get("cell_rank", False),
        blind=cfg.get("blind", ()),
        belief=cfg.get("belief", "probability"),
    )


class TrainedPolicy(Policy):
    """A policy trained on one env configuration (``cfg``: ``env``, ``mode``, ``env_kwargs``):
    it requires only its shape keys (:func:`shape_keys`) and takes its training values as the
    defaults of every other env argument (:attr:`preferred_env_kwargs`, which a comparison
    applies to every row); different values are allowed, with an
    :class:`~baselines.base.EnvShiftWarning` (module docstring)."""

    name = "learned"

    def __init__(self, cfg: Mapping[str, Any]) -> None:
        self.cfg = dict(cfg)
        self.env_name = cfg["env"]  # type: ignore[misc]  # per instance, not per class
        self.centralized = cfg["mode"] == "coordinator"  # type: ignore[misc]
        self.training_env_kwargs = training_env_kwargs(cfg)
        self.required_env_kwargs = {  # type: ignore[misc]
            k: self.training_env_kwargs[k] for k in shape_keys(cfg)
        }
        self.preferred_env_kwargs = preferred_env_kwargs(  # type: ignore[misc]
            cfg, self.required_env_kwargs
        )
        self.solver = None
        self._env: Any = None
        self._rng = np.random.default_rng()

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode on ``env``; ``seed`` seeds the policy's own generator (used to sample
        actions when not deterministic; torch's global generator is never used).

        Raises:
            ValueError: the env's settings differ from the training env's.
        """
        self.check_env(env)
        self._env = env
        self._agents = list(env.possible_agents)
        self._rng = self.make_rng(seed)
        features = getattr(self, "features", None)
        if features is not None and size_free(self.cfg):
            self._size_free_features(env)

    def _size_free_features(self, env: Any) -> None:
        """Size-free inputs built for ``env``'s grid and team (the model's input length is the
        same on every grid and team, not its number of channels: checked here)."""
        space = env.observation_space(env.possible_agents[0])
        space = space["observation"] if hasattr(space, "spaces") else space
        feats = self.features
        if feats.obs_shape == tuple(space.shape) and feats.n_uavs == len(env.possible_agents):
            return
        new = _features(self.cfg, space.shape, len(env.possible_agents), env.config)
        if new.dim != feats.dim:
            raise ValueError(
                f"{self.name}: this env's observations have {space.shape[0]} channels, the model "
                f"was trained with {feats.obs_shape[0]} (an env feature that adds a channel, "
                "such as UAV loss or flight time, differs from training)"
            )
        self.features = new

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Every live UAV's move (:meth:`_moves`; none when no UAV is live)."""
        if self._env is None:
            raise RuntimeError("call reset(env, seed) before act()")
        live = [a for a in self._agents if a in observations]
        if not live:
            return {}
        return self._moves(live, observations, infos)

    def _moves(
        self, live: list[str], observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:  # fmt: skip
        """The moves of the ``live`` UAVs (every trained policy's own)."""
        raise NotImplementedError

    def env_kwargs(self, user_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The training env's arguments, overridden by ``user_kwargs``.

        Warns:
            EnvShiftWarning: arguments that differ from training (besides the shape keys).

        Raises:
            ValueError: a shape key (:data:`SHAPE_KEYS`) differs from training.
        """
        from uavsurv_envs import scenarios

        kwargs = super().env_kwargs(user_kwargs)
        preset = scenarios.get(kwargs["scenario"]) if kwargs.get("scenario") else {}
        given = training_arguments(self.cfg)  # the user's values, and their preset's, win
        final = {**{k: v for k, v in given.items() if k not in kwargs and k not in preset},
                 **kwargs}  # fmt: skip
        # compare what the env will run with (training values where the user gave none)
        trained = self.training_env_kwargs
        resolved = training_env_kwargs({**self.cfg, "env_kwargs": final})
        unshifted = ("info_format", "scenario")  # a preset's name: its values are compared
        shifted = {k: (trained[k], v) for k, v in resolved.items()
                   if k in trained and v != trained[k] and k not in unshifted}  # fmt: skip
        if shifted:
            text = ", ".join(f"{k}={new!r} (trained with {old!r})"
                             for k, (old, new) in shifted.items())  # fmt: skip
            warnings.warn(f"{self.name} evaluated off its training env: {text}", EnvShiftWarning,
                          stacklevel=2)  # fmt: skip
        return final


class LearnedPolicy(TrainedPolicy):
    """A trained SB3 model acting through the baselines' interface.

    Args:
        model: the loaded SB3 model.
        cfg: the run config (``config.yaml``).
        deterministic: greedy actions (default) or samples from the policy.

    A model of a masked algorithm (:data:`MASKED_ALGOS`) never picks a move its UAV's
    ``infos[agent]["action_mask"]`` forbids (as in training); other models act unmasked.
    """

    def __init__(self, model: Any, cfg: Mapping[str, Any], deterministic: bool = True) -> None:
        from gymnasium import spaces

        super().__init__(cfg)
        self.model = model
        self.deterministic = bool(deterministic)
        self.features = features_for(cfg)
        space = model.action_space
        self._n_dims = len(space.nvec) if isinstance(space, spaces.MultiDiscrete) else 1
        self._n_actions = int(space.nvec[0]) if self._n_dims > 1 else int(getattr(space, "n", 0))
        self.masked = str(cfg.get("algo", "")).lower() in MASKED_ALGOS

    def _actions(self, x: np.ndarray, masks: np.ndarray | None = None) -> np.ndarray:
        """Actions ``(M, n_dims)`` for inputs ``(M, ...)``: an actor-critic policy's logits are
        computed directly (argmax, or a Gumbel-max sample with the policy's generator; moves
        with ``masks`` 0 excluded, for a masked algorithm); other policies (DQN) go through
        ``model.predict``."""
        policy = self.model.policy
        if not hasattr(policy, "action_net"):
            actions, _ = self.model.predict(x, deterministic=self.deterministic)
            return np.asarray(actions).reshape(x.shape[0], -1)
        logits = actor_logits(policy, x).reshape(x.shape[0], self._n_dims, -1)
        if self.masked and masks is not None:
            logits = np.where(masks.reshape(logits.shape) > 0, logits, -np.inf)
        if not self.deterministic:
            logits = logits + self._rng.gumbel(size=logits.shape)
        return logits.argmax(axis=-1)

    def _moves(
        self, live: list[str], observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:  # fmt: skip
        """Every live UAV's move from the model."""
        masks = None
        if self.masked:
            full = np.ones(self._n_actions, dtype=np.int8)
            masks = np.stack([np.asarray(infos.get(a, {}).get("action_mask", full), dtype=np.int8)
                              for a in self._agents])  # fmt: skip
        if self.features is not None:
            raw = []
            for agent in self._agents:
                ob = observations[agent]
                raw.append(ob["observation"] if isinstance(ob, Mapping) else ob)
            x = self.features(np.stack(raw), np.arange(len(self._agents)))
            actions = self._actions(x, masks).reshape(-1)
        else:
            from uavsurv_envs.coordinator import (
                observation_coordinator_obs,
                search_coordinator_obs,
            )

            if self.env_name == "search":
                x = search_coordinator_obs(self._env)
            else:
                x = observation_coordinator_obs(self._env, dict(infos))
            actions = self._actions(x[None], masks).reshape(-1)
        index = {a: i for i, a in enumerate(self._agents)}
        return {a: int(actions[index[a]]) for a in live}


def actor_logits(policy: Any, x: np.ndarray) -> np.ndarray:
    """The unmasked action logits ``(M, n)`` float64 of an SB3 actor-critic policy (PPO's,
    A2C's or MaskablePPO's) for inputs ``x`` ``(M, D)``, computed without gradients."""
    import torch

    with torch.no_grad():
        obs = torch.as_tensor(x, dtype=torch.float32, device=policy.device)
        features = policy.extract_features(obs, policy.pi_features_extractor)
        logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
    return logits.cpu().numpy().astype(np.float64)


def load_trained(
    path: str | Path,
    algo: str,
    read: Callable[[str | Path], tuple[Path, dict[str, Any]]],
    build: Callable[[Path, dict[str, Any]], TrainedPolicy],
    threads: int | None,
) -> Any:
    """The policy ``build(model path, run config)`` of the run ``read(path)`` finds, named
    ``algo:path``: the run checked to be one of ``algo``, torch set to ``threads`` threads first
    (None: left alone). Every trainer's ``load_policy`` loads its run with it.

    Raises:
        ValueError: ``algo`` differs from the run's.
    """
    model_path, cfg = read(path)
    if str(cfg.get("algo", algo)).lower() != str(algo).lower():
        raise ValueError(f"{model_path} was trained with {cfg['algo']!r}, not {algo!r}")
    if threads is not None:
        import torch

        torch.set_num_threads(int(threads))
    policy = build(model_path, cfg)
    policy.name = f"{str(algo).lower()}:{path}"  # type: ignore[misc]  # per instance
    return policy


def evaluation_env(
    cfg: Mapping[str, Any], n_episodes: int, seed: int, max_slots: int
) -> tuple[Any, int, ObsFeatures | None, np.ndarray]:
    """``(vector env, slots, input features, agent index)`` of an evaluation of ``n_episodes``
    episodes from ``seed`` on the training env, at most ``max_slots`` at once."""
    from uavsurv_envs.vector import make_vector_env

    slots = min(n_episodes, max_slots)
    venv = make_vector_env(
        cfg["env"], slots, seed, **{k: _tuples(v) for k, v in cfg["env_kwargs"].items()}
    )
    features = features_for(cfg)
    agent_index = np.tile(np.arange(venv.n_uavs), slots)
    return venv, slots, features, agent_index


def record_finished(
    results: dict[int, dict[str, Any]], infos: Mapping[str, Any], seeds: np.ndarray, seed: int,
    n_episodes: int,
) -> None:  # fmt: skip
    """Add the episodes the vector env's step finished (``infos["done_slots"]``, their slots'
    ``seeds`` before the step) to ``results`` by seed, those of ``seed .. seed + n_episodes - 1``
    only: ``seed``, ``return``, ``length`` and the env's episode statistics."""
    if "done_slots" in infos:
        for j, k in enumerate(infos["done_slots"].tolist()):
            s = int(seeds[k])
            if s < seed + n_episodes:
                row = {
                    "seed": s,
                    "return": float(infos["final_return"][j]),
                    "length": int(infos["final_length"][j]),
                }
                row.update(infos["final_info"][j])
                results[s] = row


def load_policy(
    path: str | Path, algo: str = "ppo", deterministic: bool = True, **kwargs: Any
) -> LearnedPolicy:
    """Load ``path`` (a ``model.zip`` or its run folder) as a :class:`LearnedPolicy`.

    Args:
        path: the model (``config.yaml`` must be beside it).
        algo: its algorithm (``"ppo"``, ``"a2c"``, ``"dqn"``, ``"maskable_ppo"``).
        deterministic: greedy actions.
        **kwargs: ``device`` (default ``"cpu"``), ``torch_threads`` (default 1: a small MLP
            evaluated one step at a time is fastest on one thread, and evaluation workers do not
            oversubscribe the cores; set None to leave torch's setting alone).

    Raises:
        ValueError: unknown algorithm or keyword, or ``algo`` differs from the run's.
    """
    device = kwargs.pop("device", "cpu")
    threads = kwargs.pop("torch_threads", 1)
    if kwargs:
        raise ValueError(f"unknown arguments for a learned policy: {sorted(kwargs)}")
    cls = algo_class(algo)

    def build(model_path: Path, cfg: dict[str, Any]) -> LearnedPolicy:
        return LearnedPolicy(cls.load(model_path, device=device), cfg, deterministic)

    return load_trained(path, algo, read_run, build, threads)


def play_batched(
    cfg: Mapping[str, Any],
    n_episodes: int,
    seed: int,
    max_slots: int,
    act: Callable[[Any, np.ndarray | None, Mapping[str, Any]], np.ndarray],
) -> list[dict[str, Any]]:
    """Play the episodes with seeds ``seed .. seed + n_episodes - 1`` on the vector env of the
    run's training env, ``act(venv, x, infos)`` giving every slot's moves ``(slots, A)`` from
    the run's input rows ``x`` (``(slots * A, dim)``; None in coordinator mode; with
    ``agent_id: token`` the episodes' tokens, :func:`training.tokens.episode_tokens`).

    Returns:
        One dict per episode, in seed order: ``seed``, ``return``, ``length`` and the env's
        episode statistics (``search_time``, ``error`` ... or ``g`` ...).
    """
    venv, slots, features, agent_index = evaluation_env(cfg, n_episodes, seed, max_slots)
    a = venv.n_uavs
    tokens = (EpisodeTokens(slots, a, features.ranked_tokens)
              if features is not None and features.token_id else None)  # fmt: skip
    obs, infos = venv.reset()
    results: dict[int, dict[str, Any]] = {}
    while len(results) < n_episodes:
        x = None
        if features is not None:
            ids = agent_index if tokens is None else tokens(infos["episode_seed"])
            x = features(obs.reshape(slots * a, -1), ids)
        actions = np.asarray(act(venv, x, infos)).reshape(slots, a)
        seeds = infos["episode_seed"]
        obs, _, _, _, infos = venv.step(actions.astype(np.int64))
        record_finished(results, infos, seeds, seed, n_episodes)
    return [results[s] for s in sorted(results)]


def evaluate_batched(
    model: Any,
    cfg: Mapping[str, Any],
    n_episodes: int,
    seed: int,
    deterministic: bool = True,
    max_slots: int = 500,
) -> list[dict[str, Any]]:
    """An SB3 model's episodes (:func:`play_batched`) with seeds ``seed ...``."""
    env = cfg["env"]
    masked = str(cfg.get("algo", "")).lower() in MASKED_ALGOS

    def act(venv: Any, x: np.ndarray | None, infos: Mapping[str, Any]) -> np.ndarray:
        if x is None:
            x = coordinator_batch_obs(venv, env)
        elif cfg.get("critic", "local") == "central":  # the critic's part, as in training
            x = np.concatenate([x, critic_inputs(venv, env)], axis=1)
        extra = {}
        if masked:
            extra["action_masks"] = venv.action_masks().reshape(x.shape[0], -1).astype(bool)
        actions, _ = model.predict(x, deterministic=deterministic, **extra)
        return np.asarray(actions)

    return play_batched(cfg, n_episodes, seed, max_slots, act)


def summarize(env: str, rows: list[dict[str, Any]]) -> dict[str, float]:
    """Means of the episode rows: return, and search time / error rate or g / cost."""
    out = {"episodes": float(len(rows)), "mean_return": float(np.mean([r["return"] for r in rows]))}
    if env == "search":
        out["search_time"] = float(np.mean([r["search_time"] for r in rows]))
        out["error_rate"] = float(np.mean([r["error"] for r in rows]))
        out["truncated_rate"] = float(np.mean([r["truncated"] for r in rows]))
    else:
        out["g"] = float(np.mean([r["g"] for r in rows]))
        out["cost_per_uav_step"] = float(np.mean([r["cost_per_uav_step"] for r in rows]))
    return out
