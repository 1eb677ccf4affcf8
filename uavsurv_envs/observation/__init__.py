"""The multi-scale observation environment: config, batched core, spaces, renderer, env shell.

The public entry point is the versioned module :mod:`uavsurv_envs.observation_v0`.
"""

from uavsurv_envs.observation.config import ObservationConfig
from uavsurv_envs.observation.core import ObservationCore
from uavsurv_envs.observation.env import Measurements, MultiScaleObservationEnv

__all__ = ["Measurements", "MultiScaleObservationEnv", "ObservationConfig", "ObservationCore"]
