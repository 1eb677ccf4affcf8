"""The PettingZoo ``ParallelEnv`` shell of the cooperative search (documentation: search_v0)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, TypedDict

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from uavsurv_envs._core.names import agent_names
from uavsurv_envs._core.params import DEFAULT_KERNEL
from uavsurv_envs._core.shell import ShellCopies, validated_init
from uavsurv_envs._core.validation import (
    check_action,
    check_action_dict,
    check_int,
    check_seed,
    choice_scalar,
    short_repr,
)
from uavsurv_envs.search.config import GROUND_STATION, PARAMS, SearchConfig
from uavsurv_envs.search.core import N_ACTIONS, SearchCore
from uavsurv_envs.search.occupancy import prob_from_logodds
from uavsurv_envs.search.views import channels

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from uavsurv_envs.search.renderer import SearchRenderer

_NEIGHBOUR_CACHE_SIZE = 4096
_WHOLE_LINKS_MAX = 16  # see CooperativeSearchEnv._neighbour_names


# <arguments search>: from PARAMS by `python -m uavsurv_envs._core.stubs`
class SearchArguments(TypedDict, total=False):
    """The keyword arguments of the search env (types only; defaults and docs: ``PARAMS``),
    for ``**kwargs: Unpack[SearchArguments]``."""

    scenario: str | None
    grid_shape: tuple[int, int]
    n_uavs: int
    n_targets: int
    target_cells: list[tuple[int, int]] | None
    start: str | list[tuple[int, int]]
    ground_station: tuple[int, int] | None
    p: float
    q: float
    sensors: list[tuple[float, float]] | None
    theta_plus: float
    max_cycles: int | None
    comm_range: float
    zero_range: str
    relay: str
    merge: str
    wiog_weight: float
    avg_unvisited: str
    merge_receivers: str
    merge_simultaneous: str
    comm_topology: str
    packet_loss: float
    comm_delay: int
    uav_failure_prob: float
    flight_time: int | None
    recharge_steps: int
    region_mask: ArrayLike | None
    no_fly_cells: list[tuple[int, int]] | None
    occluded_cells: list[tuple[int, int]] | None
    occluded_p: float
    occluded_q: float
    termination: str
    reward_correct: float
    penalty_false: float
    penalty_time: float
    state_targets: bool
    action_mask_in_obs: bool
    info_format: str
    kernel: str
    render_mode: str | None
    render_map: str


# </arguments>


class CooperativeSearchEnv(ShellCopies, ParallelEnv, EzPickle):
    """Cooperative search of stationary targets by A UAVs with Bayesian search maps.

    See :mod:`uavsurv_envs.search_v0` for the full documentation of arguments, spaces, rewards
    and infos.

    Observation of each UAV: ``Box(0, 1, (5, L, W), float32)``, the channels of
    :data:`uavsurv_envs.search.views.CHANNELS`.

    Read access for scripted planners (documented, public): :meth:`belief`, :meth:`timestamps`,
    :meth:`observation_counts`, :attr:`config`, :attr:`t`.
    """

    not_copied = ("_renderer",)  # a copy opens its own window (ShellCopies)

    stay_action: ClassVar[int] = 0
    """The action that hovers and observes the same cell again."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "uavsurv_search_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 5,
    }

    if TYPE_CHECKING:
        # <signature search>: from PARAMS by `python -m uavsurv_envs._core.stubs`
        def __init__(
            self,
            *,
            scenario: str | None = None,
            grid_shape: tuple[int, int] = (10, 10),
            n_uavs: int = 2,
            n_targets: int = 1,
            target_cells: list[tuple[int, int]] | None = None,
            start: str | list[tuple[int, int]] = "random",
            ground_station: tuple[int, int] | None = (0, 0),
            p: float = 0.9,
            q: float = 0.2,
            sensors: list[tuple[float, float]] | None = None,
            theta_plus: float = 0.99,
            max_cycles: int | None = None,
            comm_range: float = math.inf,
            zero_range: str = "none",
            relay: str = "none",
            merge: str = "bu",
            wiog_weight: float = 0.7,
            avg_unvisited: str = "literal",
            merge_receivers: str = "all",
            merge_simultaneous: str = "fuse",
            comm_topology: str = "uav",
            packet_loss: float = 0.0,
            comm_delay: int = 0,
            uav_failure_prob: float = 0.0,
            flight_time: int | None = None,
            recharge_steps: int = 1,
            region_mask: ArrayLike | None = None,
            no_fly_cells: list[tuple[int, int]] | None = None,
            occluded_cells: list[tuple[int, int]] | None = None,
            occluded_p: float = 0.7,
            occluded_q: float = 0.3,
            termination: str = "any_holder",
            reward_correct: float = 1.0,
            penalty_false: float = 1.0,
            penalty_time: float = 0.01,
            state_targets: bool = False,
            action_mask_in_obs: bool = False,
            info_format: str = "arrays",
            kernel: str = DEFAULT_KERNEL,
            render_mode: str | None = None,
            render_map: str = "uav_0",
        ) -> None:
            """Build the env; the arguments are documented in :mod:`uavsurv_envs.search_v0`."""

        # </signature>
    else:
        __init__ = validated_init(
            SearchConfig, PARAMS, "Build the env; the keyword arguments are :data:`~uavsurv_envs."
            "search.config.PARAMS` (documented in :mod:`uavsurv_envs.search_v0`)."
        )  # fmt: skip

    def _build(self, config: SearchConfig) -> None:
        """The constructor's work once the arguments are validated (``config``)."""
        self.config = config
        self.render_mode = self.config.render_mode
        self.core = SearchCore(self.config, n_envs=1)
        self._slot = 0  # this episode's index in the core (see SearchEpisodeBatch)
        self._batch: Any = None
        a = self.config.n_uavs
        self.possible_agents = agent_names(a)
        self.agents: list[str] = []
        self._index = {name: i for i, name in enumerate(self.possible_agents)}
        self._holder_index = dict(self._index)
        if self.config.ground_station is not None:
            self._holder_index[GROUND_STATION] = a
        rows, cols = self.config.grid_shape
        box = spaces.Box(0.0, 1.0, (len(channels(self.config)), rows, cols), np.float32)
        if self.config.action_mask_in_obs:
            mask_space = spaces.Box(0, 1, (N_ACTIONS,), np.int8)
            self._observation_space: spaces.Box | spaces.Dict = spaces.Dict(
                {"observation": box, "action_mask": mask_space}
            )
        else:
            self._observation_space = box
        self._action_space: spaces.Discrete = spaces.Discrete(N_ACTIONS)
        self.state_space = spaces.Box(
            0.0, 1.0, (self.core.state_channels(), rows, cols), np.float32
        )
        self._holders = [*self.possible_agents, GROUND_STATION][: self.config.n_holders]
        # Neighbour sets are looked up by a bit code of their row while the code fits in an
        # int64 (up to 62 holders); the cache is bounded (it is cleared when full).
        n_h = self.config.n_holders
        self._bits = (1 << np.arange(n_h)).astype(np.int64) if n_h <= 62 else None
        self._neighbour_cache: dict[Any, Any] = {}
        # Reused between steps: the (row, col) of every cell, and the neighbour names of a
        # graph that is complete in every step (links then never change).
        self._cells = [divmod(c, cols) for c in range(rows * cols)]
        const = self.core.comm.constant_links
        self._const_names = None if const is None else self._neighbour_names(const[0, :a])
        self._rng: np.random.Generator | None = None
        self.last_episode: dict[str, Any] | None = None
        """The ``episode`` statistics of the last finished episode (with ``info_format=
        "arrays"`` the only place they are given)."""
        self._renderer: SearchRenderer | None = None

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box | spaces.Dict:
        """The observation space (one object, shared by every agent)."""
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(5)`` (one object, shared by every agent)."""
        return self._action_space

    # ------------------------------------------------------------------ properties
    @property
    def grid_shape(self) -> tuple[int, int]:
        return self.config.grid_shape

    @property
    def n_targets(self) -> int:
        return self.config.n_targets

    @property
    def ground_station(self) -> tuple[int, int] | None:
        return self.config.ground_station

    @property
    def t(self) -> int:
        """Steps taken in the current episode."""
        return int(self.core.t[self._slot])

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode. ``options={"failures": {"uav_1": 40}}`` schedules losses: uav_1 is
        lost at step 40, a step of the episode (1 to ``max_cycles``; see UAV loss on
        :mod:`uavsurv_envs.search_v0`); other option keys are ignored."""
        seed = check_seed("seed", seed)
        failures = self._failures(options)
        if seed is not None or self._rng is None:
            self._rng, _ = seeding.np_random(seed)
        self.core.reset([self._slot], [self._rng], [failures])
        self.agents = list(self.possible_agents)
        obs = self._observations()
        infos = self._infos(detection=False)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _failures(self, options: dict | None) -> dict[int, int]:
        """The scheduled failures of ``reset(options=...)`` as ``{UAV index: step}``."""
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        # Other keys are ignored (PettingZoo's API test passes arbitrary options).
        plan = options.get("failures")
        if plan is None or (isinstance(plan, (dict, list, tuple)) and len(plan) == 0):
            return {}
        if not isinstance(plan, dict):
            raise ValueError(
                f"options['failures'] must map UAV names to steps, got {short_repr(plan)}"
            )
        out = {}
        max_cycles = self.config.max_cycles
        agents = self.possible_agents
        for name, step in plan.items():
            name = choice_scalar(name)
            index = self._index.get(name) if isinstance(name, str) else None
            if index is None:
                known = agents if len(agents) <= 8 else f"'uav_0' ... 'uav_{len(agents) - 1}'"
                raise ValueError(f"options['failures']: unknown UAV {short_repr(name)}; UAVs are "
                                 f"{known}")  # fmt: skip
            out[index] = check_int(f"options['failures'][{name!r}]", step, 1, max_cycles,
                                   why="a step of the episode, 1 to max_cycles")  # fmt: skip
        return out

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if self._batch is not None:
            raise RuntimeError("this env is a slot of a SearchEpisodeBatch: step the batch")
        act = self._action_array(actions)
        rewards, terminated, truncated = self.core.step(act[None])
        return self._finish_step(
            float(rewards[0]), bool(terminated[0]), bool(truncated[0]), self.core.observations()[0]
        )

    def _action_array(self, actions: Mapping[str, Any]) -> np.ndarray:
        """The validated ``(A,)`` int64 actions of a step."""
        if type(actions) is dict and len(actions) == len(self.agents) == len(self._index):
            # the common case: a plain dict of Python ints for every UAV (checked as below)
            try:
                values = [actions[a] for a in self.possible_agents]
            except KeyError:
                values = None
            if values is not None and all(type(v) is int and 0 <= v < N_ACTIONS for v in values):
                return np.array(values, dtype=np.int64)
        if not self.agents:
            if self._rng is None:
                raise RuntimeError("step() called before reset(); call reset() first")
            raise RuntimeError("step() called after the episode ended; call reset() first")
        check_action_dict(actions)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions is missing live agents {missing}")
        extra = [a for a in actions if a not in self._index]
        if extra:
            raise ValueError(
                f"actions has unknown agents {extra}; agents are {self.possible_agents}"
            )
        if len(self.agents) < len(self.possible_agents):
            lost = [a for a in actions if a not in self.agents]
            if lost:
                at = self.core.lost_at[self._slot]
                when = ", ".join(f"{a} at step {int(at[self._index[a]])}" for a in lost)
                raise ValueError(f"actions for lost UAVs ({when}): a lost UAV takes no actions")
        return np.array(
            [check_action(a, actions[a], N_ACTIONS) if a in actions else 0
             for a in self.possible_agents], dtype=np.int64,
        )  # fmt: skip

    def _finish_step(
        self, reward: float, term: bool, trunc: bool, obs_array: np.ndarray
    ) -> tuple[dict, dict, dict, dict, dict]:
        """The ParallelEnv step's return once the core has stepped (``obs_array``: this slot's
        ``(A, 5, L, W)`` observations)."""
        obs = self._observations(obs_array)
        infos = self._infos(detection=True)
        if term or trunc:
            self.last_episode = self.core.episode_stats(self._slot)
            if self.config.info_format == "python":
                for a in self.agents:
                    infos[a]["episode"] = dict(self.last_episode)
        rewards = {a: reward for a in self.agents}
        terminations = {a: term for a in self.agents}
        truncations = {a: trunc for a in self.agents}
        if term or trunc:
            self.agents = []
        elif len(self.agents) and self.core.losses_possible:
            alive = self.core.alive[self._slot]
            lost = [a for a in self.agents if not alive[self._index[a]]]
            for a in lost:  # lost in this step: terminated now, gone from now on
                terminations[a] = True
            self.agents = [a for a in self.agents if alive[self._index[a]]]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _observations(self, obs: np.ndarray | None = None) -> dict[str, Any]:
        """The observations of the agents of this step (those alive at its start)."""
        if obs is None:
            obs = self.core.observations([self._slot])[0]
        agents = self.agents
        if self.config.action_mask_in_obs:
            masks = self.core.action_masks(self._slot)
            return {
                a: {"observation": obs[self._index[a]], "action_mask": masks[self._index[a]]}
                for a in agents
            }
        return {a: obs[self._index[a]] for a in agents}

    def _infos(self, detection: bool) -> dict[str, dict]:
        core = self.core
        b = self._slot
        masks = core.action_masks(b)
        if self.config.info_format == "arrays":
            return self._array_infos(masks, detection)
        # -1 at reset (no reading yet), as in the "arrays" format: an int at every step
        det = core.detection[b].tolist() if detection else [-1] * core.n_uavs
        t = int(core.t[b])
        if self._const_names is not None and not core.losses_possible:
            neighbours = self._const_names  # complete graph: the same sets every step
        else:
            neighbours = self._neighbour_names(core.links[b, : core.n_uavs])
        battery = None if core.battery is None else core.battery[b].tolist()
        cells = [self._cells[p] for p in core.pos[b].tolist()]
        return self._agent_infos(masks, cells, det, neighbours, t, battery)

    def _array_infos(self, masks: np.ndarray, detection: bool) -> dict[str, dict]:
        """``info_format="arrays"`` (the default): the same infos, each a numpy array of a fixed
        dtype and shape at every step (``detection`` -1 at reset, ``neighbours`` a 0/1 row per
        holder). Each step's values are rows of arrays made for that step (nothing is shared
        with the env or with another step)."""
        core, b = self.core, self._slot
        a = core.n_uavs
        det = core.detection[b].copy() if detection else np.full(a, -1, dtype=np.int8)
        links = core.links[b, :a].astype(np.int8)  # (A, H)
        cells = np.empty((a, 2), dtype=np.int64)
        np.divmod(core.pos[b], core.cols, out=(cells[:, 0], cells[:, 1]))
        step = np.int64(core.t[b])
        battery = None if core.battery is None else core.battery[b].astype(np.float64)
        return self._agent_infos(masks, cells, det, links, step, battery)

    def _agent_infos(
        self, masks: Any, cells: Any, det: Any, neighbours: Any, step: Any, battery: Any
    ) -> dict[str, dict]:
        """The infos of the agents of this step from rows per UAV (index ``i`` of each)."""
        infos = {}
        for agent in self.agents:
            i = self._index[agent]
            infos[agent] = {
                "action_mask": masks[i],
                "cell": cells[i],
                "detection": det[i],
                "neighbours": neighbours[i],
                "step": step,
            }
            if battery is not None:
                infos[agent]["battery"] = battery[i]
        return infos

    def _neighbour_names(self, links: np.ndarray) -> list[tuple[str, ...]]:
        """Each UAV's directly linked holders, as name tuples, from its ``(A, H)`` link rows.

        Memoised in a bounded cache (cleared when full): small teams (up to
        ``_WHOLE_LINKS_MAX`` UAVs) on the bytes of the whole link matrix (a team has few link
        patterns: one lookup a step), larger ones row by row on each row's bit code while it
        fits in an int64 (up to 62 holders)."""
        cache = self._neighbour_cache
        if len(cache) > _NEIGHBOUR_CACHE_SIZE:
            cache.clear()
        holders = self._holders
        if len(links) <= _WHOLE_LINKS_MAX:
            key = links.tobytes()
            names = cache.get(key)
            if names is None:
                names = [tuple(holders[j] for j in np.flatnonzero(row)) for row in links]
                cache[key] = names
            return names
        if self._bits is None:
            return [tuple(holders[j] for j in np.flatnonzero(row)) for row in links]
        out = []
        for code in (links @ self._bits).tolist():
            names = cache.get(code)
            if names is None:
                names = tuple(h for j, h in enumerate(holders) if code >> j & 1)
                cache[code] = names
            out.append(names)
        return out

    def state(self) -> np.ndarray:
        """Global view for centralized critics: ``state_space``-shaped float32 array (one
        position channel per UAV, the map and staleness of every holder, the ground-station
        cell, and the true targets if ``state_targets=True``)."""
        return self.core.state([self._slot])[0]

    # ------------------------------------------------------------------ accessors for planners
    def _holder(self, name: str) -> int:
        if name not in self._holder_index:
            raise ValueError(f"unknown map holder {name!r}; holders are {list(self._holder_index)}")
        return self._holder_index[name]

    def belief(self, name: str) -> np.ndarray:
        """``(L, W)`` float64 occupancy probabilities of a UAV's map or the ground station's."""
        h = self._holder(name)
        return prob_from_logodds(self.core.logodds[self._slot, h]).reshape(self.config.grid_shape)

    def logodds(self, name: str) -> np.ndarray:
        """``(L, W)`` float64 log-odds of a holder's map (copy)."""
        return (
            self.core.logodds[self._slot, self._holder(name)].reshape(self.config.grid_shape).copy()
        )

    def timestamps(self, name: str) -> np.ndarray:
        """``(L, W)`` int64 time stamps of a holder's map: the step of the newest information in
        each cell, 0 if never updated (section 4.3)."""
        return (
            self.core.stamps[self._slot, self._holder(name)].reshape(self.config.grid_shape).copy()
        )

    def observation_counts(self, name: str, kind: str = "all") -> np.ndarray:
        """``(L, W)`` int64 number of observations of each cell known to a holder (its own and
        those it received through merging; the ground station only what it received).

        Args:
            name: ``"uav_i"`` or ``"ground_station"``.
            kind: ``"all"``, ``"positive"`` or ``"negative"``.
        """
        h = self._holder(name)
        if kind == "positive":
            counts = self.core.cnt_pos[self._slot, h].sum(axis=0)
        elif kind == "negative":
            counts = self.core.cnt_neg[self._slot, h].sum(axis=0)
        elif kind == "all":
            counts = self.core.cnt_pos[self._slot, h].sum(axis=0) + self.core.cnt_neg[
                self._slot, h
            ].sum(axis=0)
        else:
            raise ValueError(f"kind must be one of ('all', 'positive', 'negative'), got {kind!r}")
        return counts.astype(np.int64).reshape(self.config.grid_shape)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            import warnings

            warnings.warn("render() called without a render_mode; nothing is drawn", stacklevel=2)
            return None
        if self._renderer is None:
            from uavsurv_envs.search.renderer import SearchRenderer

            self._renderer = SearchRenderer(self.core, self.config.render_map)
        if self.render_mode == "rgb_array":
            return self._renderer.frame()
        self._renderer.show()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
