"""The cooperative search env (``uavsurv/search-v0``): config (its parameters), grid moves,
the occupancy maps (Eq. 4.1), communication graphs, merging rules, sensor logs, the world as a
state (``SearchState``, ``SearchTables``) and pure stages, the core that orchestrates them and
its compiled twin, the RL observation and state (``views``), rewards, the renderer, the
ParallelEnv and the batch of ParallelEnvs on one core."""

from uavsurv_envs.search.batch import SearchEpisodeBatch
from uavsurv_envs.search.config import PARAMS, SearchConfig
from uavsurv_envs.search.core import SearchCore
from uavsurv_envs.search.env import CooperativeSearchEnv
from uavsurv_envs.search.state import SearchState, SearchTables

__all__ = ["PARAMS", "CooperativeSearchEnv", "SearchConfig", "SearchCore", "SearchEpisodeBatch",
           "SearchState", "SearchTables"]  # fmt: skip
