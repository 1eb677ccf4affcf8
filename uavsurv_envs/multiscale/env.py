"""The ParallelEnv shell over :class:`ObservationCore` (a batch of one episode).

Documentation of the environment: :mod:`uavsurv_envs.observation_v0`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, TypedDict

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from uavsurv_envs._core.names import agent_names
from uavsurv_envs._core.params import DEFAULT_KERNEL
from uavsurv_envs._core.render import HumanWindow
from uavsurv_envs._core.shell import ShellCopies, validated_init
from uavsurv_envs._core.validation import check_action, check_action_dict, check_seed
from uavsurv_envs.multiscale.config import PARAMS, ObservationConfig
from uavsurv_envs.multiscale.core import ObservationCore
from uavsurv_envs.multiscale.quadtree import MOVE_STAY, N_MOVES, QuadTree
from uavsurv_envs.multiscale.views import observation_space, state_space

if TYPE_CHECKING:
    from uavsurv_envs.multiscale.renderer import ObservationRenderer

_MISSING = object()


class Measurements(NamedTuple):
    """What the ground station (or one UAV) knows about the targets.

    Attributes:
        positions: ``(B, 2)`` float64, last measured ``(x, y)`` of each target (Eq. 3.7), NaN if
            never measured; not clipped to the region.
        times: ``(B,)`` int64, step of that measurement, ``-1`` if never; equal to ``t`` for the
            targets observed in the current step.
        t: the current step (0 after reset).
    """

    positions: np.ndarray
    times: np.ndarray
    t: int


# <arguments observation>: from PARAMS by `python -m uavsurv_envs._core.stubs`
class ObservationArguments(TypedDict, total=False):
    """The keyword arguments of the observation env (types only; defaults and docs: ``PARAMS``),
    for ``**kwargs: Unpack[ObservationArguments]``."""

    scenario: str | None
    region_size: tuple[float, float]
    depth: int
    n_uavs: int
    n_targets: int
    alpha: float
    max_cycles: int
    start: str | list[tuple[int, int, int]]
    target_speed: float
    process_noise: float
    obs_noise: float
    p_detect: float
    false_alarm_rate: float
    comm_range: float
    action_mask_in_obs: bool
    info_format: str
    render_mode: str | None
    kernel: str


# </arguments>


class MultiScaleObservationEnv(ShellCopies, ParallelEnv, EzPickle):
    """Multi-UAV multi-scale observation of moving targets on a quad-tree (thesis chapter 6).

    See :mod:`uavsurv_envs.observation_v0` for arguments, spaces, rewards and infos.

    Documented accessors for policies: :attr:`config`, :attr:`tree`, :meth:`measurements`,
    :meth:`uav_nodes`, :meth:`state`.
    """

    not_copied = ("_window",)  # a copy opens its own window on render (ShellCopies)

    stay_action: ClassVar[int] = MOVE_STAY
    """The action that hovers at the same node."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "name": "observation_v0",
        "is_parallelizable": True,
        "render_fps": 10,
    }

    if TYPE_CHECKING:
        # <signature observation>: from PARAMS by `python -m uavsurv_envs._core.stubs`
        def __init__(
            self,
            *,
            scenario: str | None = None,
            region_size: tuple[float, float] = (4096.0, 4096.0),
            depth: int = 5,
            n_uavs: int = 3,
            n_targets: int = 8,
            alpha: float = 0.5,
            max_cycles: int = 1000,
            start: str | list[tuple[int, int, int]] = "root",
            target_speed: float = 5.0,
            process_noise: float = 0.1,
            obs_noise: float = 1.0,
            p_detect: float = 1.0,
            false_alarm_rate: float = 0.0,
            comm_range: float = math.inf,
            action_mask_in_obs: bool = False,
            info_format: str = "arrays",
            render_mode: str | None = None,
            kernel: str = DEFAULT_KERNEL,
        ) -> None:
            """Build the env; the arguments are documented in :mod:`uavsurv_envs.observation_v0`."""

        # </signature>
    else:
        __init__ = validated_init(
            ObservationConfig, PARAMS, "Build the env; the keyword arguments are :data:`~uavsurv_"
            "envs.multiscale.config.PARAMS` (documented in :mod:`uavsurv_envs.observation_v0`)."
        )  # fmt: skip

    def _build(self, config: ObservationConfig) -> None:
        """The constructor's work once the arguments are validated (``config``)."""
        self.config = config
        self.render_mode = self.config.render_mode
        self.core = ObservationCore(self.config, n_envs=1)
        self.tree: QuadTree = self.core.tree
        self.possible_agents = agent_names(self.config.n_uavs)
        self.agents: list[str] = []
        obs_space = observation_space(self.config)
        act_space: spaces.Discrete = spaces.Discrete(N_MOVES)
        self.observation_spaces = dict.fromkeys(self.possible_agents, obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, act_space)
        self.state_space = state_space(self.config)
        self._node_tuples = self.tree.node_tuples
        # Per node visited, what the infos give and never changes: the action mask row (a
        # read-only view of the tree's table) and, for info_format="arrays", the node as a
        # read-only array; built on first visit (a deep tree has 4**(ε-1) leaves).
        self._mask_rows: dict[int, np.ndarray] = {}
        self._node_arrays: dict[int, np.ndarray] = {}
        self._acts = np.zeros((1, self.config.n_uavs), dtype=np.int64)
        self._obs_shape = (self.config.n_uavs, self.core.obs_dim)
        self._rng: np.random.Generator | None = None
        self.last_episode: dict[str, Any] | None = None
        """The ``episode`` statistics of the last finished episode (with ``info_format=
        "arrays"`` the only place they are given)."""
        self._renderer: ObservationRenderer | None = None
        self._window: HumanWindow | None = None

    # -- spaces ---------------------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Space:
        """The (shared) observation space; see :mod:`uavsurv_envs.multiscale.views`."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(14)``, moves in the order of :mod:`uavsurv_envs.multiscale.quadtree`."""
        return self.action_spaces[agent]

    # -- API ------------------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` makes the episode's generator (``options`` is unused)."""
        seed = check_seed("seed", seed)
        if seed is not None or self._rng is None:
            self._rng, _ = seeding.np_random(seed)
        self.core.reset([0], [self._rng])
        self.agents = self.possible_agents[:]
        if self.render_mode is not None:
            self._get_renderer().reset(self.core.targets[0][:, ::2])
        obs, infos = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        """Move every UAV, move the targets, observe; see the module docs for the reward.

        Raises:
            ValueError: a live agent without an action, an unknown agent, or an action that is
                not an integer in ``[0, 13]``.
            RuntimeError: stepping before ``reset`` or after the episode's end.
        """
        if not self.agents:
            if self._rng is None:
                raise RuntimeError("step() called before reset(); call reset() first")
            raise RuntimeError("step() called after the episode ended; call reset() first")
        if type(actions) is not dict:
            check_action_dict(actions)
        acts = self._acts  # the core copies nothing from it
        row = acts[0]
        for i, agent in enumerate(self.possible_agents):
            value = actions.get(agent, _MISSING)
            if type(value) is int and 0 <= value < N_MOVES:  # the common case, checked
                row[i] = value
                continue
            if value is _MISSING:
                raise ValueError(f"no action given for {agent}")
            if isinstance(value, (str, bytes)):  # check_action would accept "3"
                raise ValueError(f"action of {agent} must be an integer in [0, 13], got {value!r}")
            row[i] = check_action(agent, value, N_MOVES)
        if len(actions) != len(self.possible_agents):
            unknown = sorted(set(actions) - set(self.possible_agents))
            raise ValueError(f"actions given for unknown agents {unknown}")
        obs_all = np.empty((1, *self._obs_shape), dtype=np.float32)
        # Actions checked above; one compiled call steps and observes.
        rewards, _terminated, truncated = self.core._advance(acts, obs_all)
        if self.render_mode is not None:
            self._get_renderer().record(self.core.targets[0][:, ::2])
        obs, infos = self._observe(obs_all[0])
        reward = float(rewards[0])
        done = bool(truncated[0])
        agents = self.agents
        rews = dict.fromkeys(agents, reward)
        terms = dict.fromkeys(agents, False)
        truncs = dict.fromkeys(agents, done)
        if done:
            self.last_episode = self.core.episode_stats(0)
            if self.config.info_format == "python":
                for agent in agents:
                    infos[agent]["episode"] = dict(self.last_episode)
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rews, terms, truncs, infos

    def _observe(
        self, obs_all: np.ndarray | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Observations (``obs_all``, ``(A, obs_dim)``, if already built) and infos of every
        agent. The infos' ``action_mask`` (and with ``info_format="arrays"`` ``node``) are
        read-only arrays shared between steps."""
        core = self.core
        if obs_all is None:
            obs_all = core.observations()[0]  # (A, obs_dim)
        nodes = core.uav_node[0].tolist()
        agents = self.possible_agents
        masks = self._mask_rows
        for k in nodes:
            if k not in masks:
                masks[k] = self.tree.masks[k]
        cfg = self.config
        if cfg.info_format == "arrays":
            t = np.int64(core.t[0])
            arrays = self._node_arrays
            for k in nodes:
                if k not in arrays:
                    arrays[k] = node = np.array(self._node_tuples[k], dtype=np.int64)
                    node.flags.writeable = False
            infos = {
                agent: {"action_mask": masks[k], "node": arrays[k], "t": t}
                for agent, k in zip(agents, nodes, strict=True)
            }
        else:
            t = int(core.t[0])
            tuples = self._node_tuples
            infos = {
                agent: {"action_mask": masks[k], "node": tuples[k], "t": t}
                for agent, k in zip(agents, nodes, strict=True)
            }
        if cfg.action_mask_in_obs:
            obs = {
                agent: {"observation": obs_all[i], "action_mask": masks[k].copy()}
                for i, (agent, k) in enumerate(zip(agents, nodes, strict=True))
            }
        else:
            obs = dict(zip(agents, obs_all, strict=True))
        return obs, infos

    def state(self) -> np.ndarray:
        """The global state (layout in :mod:`uavsurv_envs.multiscale.views`)."""
        return self.core.state([0])[0]

    # -- documented accessors for policies ------------------------------------------------------

    def measurements(self, agent: str | None = None) -> Measurements:
        """The ground station's picture of the targets (all UAVs' measurements, as in the thesis's
        centralized setting), or, with ``agent``, that UAV's own picture (with finite
        ``comm_range``: its own and in-range teammates' measurements). Arrays are copies.
        """
        core = self.core
        if agent is None:
            z, times = core.team_z[0], core.team_t[0]
        elif agent in self.possible_agents:
            i = self.possible_agents.index(agent)
            z, times = core.uav_z[0, i], core.uav_t[0, i]
        else:
            raise ValueError(f"agent must be one of {self.possible_agents}, got {agent!r}")
        positions = np.where((times >= 0)[:, None], z, np.nan)
        return Measurements(positions, times.copy(), int(core.t[0]))

    def uav_nodes(self) -> np.ndarray:
        """``(A,)`` int64 flat node index of each UAV (``env.tree.node(k)`` gives the triple)."""
        return self.core.uav_node[0].copy()

    # -- rendering ------------------------------------------------------------------------------

    def _get_renderer(self) -> ObservationRenderer:
        if self._renderer is None:
            from uavsurv_envs.multiscale.renderer import ObservationRenderer

            self._renderer = ObservationRenderer(self.tree)
        return self._renderer

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3) uint8`` frame for ``rgb_array``; shows it in a window for ``human``."""
        if self.render_mode is None:
            warnings.warn("render() called without render_mode; nothing to do", stacklevel=2)
            return None
        core = self.core
        frame = self._get_renderer().frame(
            core.uav_node[0], core.targets[0][:, ::2], core.observed[0], self.measurements()[0]
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow("uavsurv observation-v0")
        self._window.show(frame)
        return None

    def close(self) -> None:
        """Close the window, if any."""
        if self._window is not None:
            self._window.close()
            self._window = None
