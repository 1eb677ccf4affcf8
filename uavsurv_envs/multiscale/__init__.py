"""The multi-scale observation env (``uavsurv/observation-v0``): config (its parameters),
quad-tree geometry and moves, target motion and measurements, the world as data (``state``:
:class:`MultiScaleState` and :class:`MultiScaleTables`) and its stages (``stages``, ``reward``,
``features``), the random draws, the batched core and its compiled path, the RL observation
and state layout (``views``), the renderer and the ParallelEnv.

``ObservationConfig`` and ``ObservationCore`` are the names :class:`MultiScaleConfig` and
:class:`MultiScaleCore` had up to uavsurv 0.3.0, kept as aliases.
"""

from uavsurv_envs.multiscale.config import PARAMS, MultiScaleConfig, ObservationConfig
from uavsurv_envs.multiscale.core import MultiScaleCore, ObservationCore
from uavsurv_envs.multiscale.env import Measurements, MultiScaleObservationEnv
from uavsurv_envs.multiscale.quadtree import MOVE_STAY, N_MOVES, QuadTree
from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables

__all__ = [
    "MOVE_STAY",
    "N_MOVES",
    "PARAMS",
    "Measurements",
    "MultiScaleConfig",
    "MultiScaleCore",
    "MultiScaleObservationEnv",
    "MultiScaleState",
    "MultiScaleTables",
    "ObservationConfig",
    "ObservationCore",
    "QuadTree",
]
