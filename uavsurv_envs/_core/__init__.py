"""What both environments and both packages share (no PettingZoo imports here).

* :mod:`~uavsurv_envs._core.params`: the parameter tables (``PARAMS``) that generate the
  envs' signatures, docs, CLI help and did-you-mean errors; :mod:`~uavsurv_envs._core.shared_params`
  the arguments both envs take, defined once;
* :mod:`~uavsurv_envs._core.stubs`: writes the envs' typed signatures from ``PARAMS``
  (``python -m uavsurv_envs._core.stubs``); :mod:`~uavsurv_envs._core.signature` and
  :mod:`~uavsurv_envs._core.shell`: the entry points' signatures and the env constructors;
* :mod:`~uavsurv_envs._core.validation`: the argument checks every package uses
  (``uavsurv_envs.validation`` is their public name);
* :mod:`~uavsurv_envs._core.names`: the agents' and the ground station's names;
* :mod:`~uavsurv_envs._core.jit`: numba's ``njit`` with an on-disk cache where one can be
  written (stamped with the compiled modules it may inline);
* :mod:`~uavsurv_envs._core.pcg64`: numpy's PCG64 generator drawn from compiled code, bit for
  bit (``Generator.random`` and ``Generator.integers``);
* :mod:`~uavsurv_envs._core.reflection`: the reflection at the region's border (Eq. 3.2), numpy
  and its compiled twin;
* :mod:`~uavsurv_envs._core.render`: the renderers' shared drawing helpers.
"""
