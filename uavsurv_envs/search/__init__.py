"""The cooperative search environment: config, batched core, renderer, the ParallelEnv and
the batch of ParallelEnvs on one core."""

from uavsurv_envs.search.batch import SearchEpisodeBatch
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.core import SearchCore
from uavsurv_envs.search.env import CooperativeSearchEnv

__all__ = ["CooperativeSearchEnv", "SearchConfig", "SearchCore", "SearchEpisodeBatch"]
