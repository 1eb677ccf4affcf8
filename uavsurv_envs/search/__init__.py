"""The cooperative search environment: config, batched core, renderer and the ParallelEnv."""

from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.core import SearchCore
from uavsurv_envs.search.env import CooperativeSearchEnv

__all__ = ["CooperativeSearchEnv", "SearchConfig", "SearchCore"]
