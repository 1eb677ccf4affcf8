"""What both environments share (no PettingZoo imports here).

* :mod:`~uavsurv_envs._core.params`: the parameter tables (``PARAMS``) that generate the
  envs' signatures, docs, CLI help and did-you-mean errors;
* :mod:`~uavsurv_envs._core.names`: the agents' and the ground station's names;
* :mod:`~uavsurv_envs._core.jit`: numba's ``njit`` with an on-disk cache where one can be
  written;
* :mod:`~uavsurv_envs._core.pcg64`: numpy's PCG64 generator drawn from compiled code, bit for
  bit (``Generator.random`` and ``Generator.integers``);
* :mod:`~uavsurv_envs._core.render`: the renderers' shared drawing helpers.
"""
