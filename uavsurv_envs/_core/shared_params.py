"""The parameters both environments take, each defined once.

Both envs' ``PARAMS`` tables (``search/config.py``, ``multiscale/config.py``) list these
:class:`~uavsurv_envs._core.params.Param` among their own, where their signatures put them:

* :data:`SCENARIO`, a preset of :mod:`uavsurv_envs.scenarios` (first in both signatures);
* :data:`INFO_FORMAT`, infos as fixed-shape arrays or Python values;
* :data:`RENDER_MODE`, ``"rgb_array"`` or ``"human"``;
* :func:`action_mask_in_obs`, the Dict observation with the mask of the env's actions;
* :func:`kernel`, the compiled step or the numpy reference (each env says what its step is).

:func:`resolve_env` is both configs' ``create``: a scenario's preset expanded, then every
argument checked against the table (:func:`~uavsurv_envs._core.params.resolve`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from uavsurv_envs import scenarios as _scenarios
from uavsurv_envs._core.params import DEFAULT_KERNEL, Param, check_kernel, resolve
from uavsurv_envs._core.validation import boolean, choice, choice_scalar, render_mode

__all__ = [
    "INFO_FORMAT",
    "INFO_FORMATS",
    "RENDER_MODE",
    "RENDER_MODES",
    "SCENARIO",
    "action_mask_in_obs",
    "kernel",
    "resolve_env",
]

RENDER_MODES = ("human", "rgb_array")
"""Values of both envs' ``render_mode`` (besides None)."""

INFO_FORMATS = ("python", "arrays")
"""Values of both envs' ``info_format``."""

SCENARIO = Param(
    "scenario", None, "str | None",
    "a preset of uavsurv_envs.scenarios; the other arguments override its values.",
    lambda n, v, c: _scenarios.check(n, v, c),
)  # fmt: skip

INFO_FORMAT = Param(
    "info_format", "arrays", "str",
    'infos as fixed-shape arrays ("arrays", which TorchRL stacks) or Python values '
    '("python": names, tuples, the episode dict at the end).',
    choice(INFO_FORMATS),
)  # fmt: skip

RENDER_MODE = Param("render_mode", None, "str | None", '"rgb_array" or "human".',
                    render_mode(RENDER_MODES))  # fmt: skip


_check_bool = boolean()


def action_mask_in_obs(n_actions: int) -> Param:
    """``action_mask_in_obs`` of an env of ``n_actions`` discrete moves."""
    return Param(
        "action_mask_in_obs", False, "bool",
        f"observations become Dict(observation=Box, action_mask=Box(0, 1, ({n_actions},), int8)).",
        _check_bool,
    )  # fmt: skip


def kernel(doc: str) -> Param:
    """``kernel`` (:data:`~uavsurv_envs._core.params.KERNELS`, numba's where it is installed),
    with the env's own line of doc."""
    return Param("kernel", DEFAULT_KERNEL, "str", doc, check_kernel)


def resolve_env(
    env: str,
    params: Sequence[Param],
    kwargs: Mapping[str, Any],
    finish: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The values of env ``env``'s (``"search"``, ``"observation"``) ``params`` for the
    constructor's ``kwargs``: its ``scenario`` (a str or a numpy string) expanded into the
    preset's arguments, which the other keys override, then :func:`resolve` (``finish``
    checks the relations between values).

    Raises:
        TypeError: an unknown argument (with the closest valid ones).
        ValueError: an invalid value, naming the argument, the value and what is allowed.
    """
    if "scenario" in kwargs:  # a numpy string names the preset too
        kwargs = {**kwargs, "scenario": choice_scalar(kwargs["scenario"])}
    kwargs = _scenarios.apply(env, kwargs)
    return resolve(params, kwargs, f"the {env} env", finish)
