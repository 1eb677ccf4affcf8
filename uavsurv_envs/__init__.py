"""uavsurv: multi-UAV surveillance environments from the thesis *Coordinated Unmanned Aerial
Vehicles for Surveillance of Targets*, as PettingZoo ``ParallelEnv``s.

Importing the package registers:

* PettingZoo ids (``pettingzoo.make("parallel" | "aec", id, **kwargs)``):
  ``uavsurv/search-v0`` (cooperative search of stationary targets, chapters 3-5) and
  ``uavsurv/observation-v0`` (multi-scale observation of moving targets, chapters 3 and 6).
* Gymnasium ids for single-agent centralized coordinators (``gymnasium.make(id, **kwargs)``):
  ``uavsurv/SearchCoordinator-v0`` and ``uavsurv/ObservationCoordinator-v0`` (aliases:
  ``uavsurv_envs/SearchCoordinator-v0``, ``uavsurv_envs/ObservationCoordinator-v0``);
  ``gymnasium.make_vec(id, num_envs)`` steps them batched (same-step autoreset;
  :class:`uavsurv_envs.coordinator.SearchCoordinatorVectorEnv`).

No environment module is imported here; entry points are strings resolved on ``make``.
"""

from __future__ import annotations

__version__ = "0.3.0"

__all__ = ["__version__"]


def _register() -> None:
    import gymnasium
    import pettingzoo

    envs = {
        "uavsurv/search-v0": "uavsurv_envs.search_v0",
        "uavsurv/observation-v0": "uavsurv_envs.observation_v0",
    }
    for env_id, module in envs.items():
        if env_id not in pettingzoo.parallel_registry:
            pettingzoo.register("parallel", env_id, entry_point=f"{module}:parallel_env")
        if env_id not in pettingzoo.aec_registry:
            pettingzoo.register("aec", env_id, entry_point=f"{module}:env")

    # The coordinators and their batched vector envs (gymnasium.make_vec's vector_entry_point).
    coordinators = {
        "SearchCoordinator-v0": "uavsurv_envs.coordinator:SearchCoordinator",
        "ObservationCoordinator-v0": "uavsurv_envs.coordinator:ObservationCoordinator",
    }
    # One namespace, "uavsurv", for every id; the first Gymnasium ids stay as aliases.
    for name, entry_point in coordinators.items():
        for namespace in ("uavsurv", "uavsurv_envs"):
            if f"{namespace}/{name}" not in gymnasium.registry:
                gymnasium.register(
                    id=f"{namespace}/{name}",
                    entry_point=f"{entry_point}Env",
                    vector_entry_point=f"{entry_point}VectorEnv",
                )


_register()
