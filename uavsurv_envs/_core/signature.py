"""Typing help for functions that forward their keyword arguments to an env's constructor."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


def same_signature(source: Callable[P, Any]) -> Callable[[Callable[..., R]], Callable[P, R]]:
    """Give the decorated function the parameters of ``source`` (a class: its constructor's),
    for type checkers and IDEs; its return type stays its own.

    At run time the function is returned unchanged (it still takes ``**kwargs`` and forwards
    them, so the env's checks and did-you-mean errors apply)::

        @same_signature(CooperativeSearchEnv)
        def parallel_env(**kwargs: Any) -> CooperativeSearchEnv:
            return CooperativeSearchEnv(**kwargs)
    """

    def apply(function: Callable[..., R]) -> Callable[P, R]:
        return function

    return apply
