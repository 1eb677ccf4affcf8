"""Scripted baselines for the uavsurv environments (the thesis's algorithms), the evaluation
script and the reproduction of the thesis's experiments.

Run from the repository root: ``python -m baselines.evaluate``, ``python -m baselines.reproduce``.
Policies are built by name with :func:`make_policy`; see :mod:`baselines.base` for the interface.
"""

if __name__ == "baselines":  # imported from a checkout's root: be the installed package
    from baselines._alias import alias_to_installed

    alias_to_installed("baselines", "uavsurv.baselines")


from .base import (
    EnvShiftWarning,
    Policy,
    available_policies,
    make_policy,
    policy_rng,
    register_policy,
)

__all__ = [
    "EnvShiftWarning",
    "Policy",
    "available_policies",
    "make_policy",
    "policy_rng",
    "register_policy",
]
