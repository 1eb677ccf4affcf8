"""The multi-scale observation env (``uavsurv/observation-v0``): config (its parameters),
quad-tree geometry and moves, target motion and measurements, the batched core, the RL
observation and state layout (``views``), the renderer and the ParallelEnv."""

from uavsurv_envs.multiscale.config import PARAMS, ObservationConfig
from uavsurv_envs.multiscale.core import ObservationCore
from uavsurv_envs.multiscale.env import Measurements, MultiScaleObservationEnv
from uavsurv_envs.multiscale.quadtree import MOVE_STAY, N_MOVES, QuadTree

__all__ = [
    "MOVE_STAY",
    "N_MOVES",
    "PARAMS",
    "Measurements",
    "MultiScaleObservationEnv",
    "ObservationConfig",
    "ObservationCore",
    "QuadTree",
]
