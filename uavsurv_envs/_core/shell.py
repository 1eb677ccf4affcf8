"""What the two ParallelEnv shells share: their construction from the parameter table and their
copies (no PettingZoo imports here)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, ClassVar

from gymnasium.utils import EzPickle

from uavsurv_envs._core.params import Param, signature


def validated_init(config_class: Any, params: Sequence[Param], doc: str) -> Callable[..., None]:
    """The run-time ``__init__(self, **kwargs)`` of an env shell: ``EzPickle`` keeps the given
    arguments, ``config_class.create`` validates them (unknown names are refused with a "did you
    mean"), and the env's ``_build(config)`` does the rest. Its ``__signature__`` is the table's
    (``help()`` and ``inspect.signature`` show it); type checkers read the typed stub that
    ``python -m uavsurv_envs._core.stubs`` writes beside it."""

    def __init__(self: Any, **kwargs: Any) -> None:
        EzPickle.__init__(self, **kwargs)
        self._build(config_class.create(**kwargs))

    __init__.__doc__ = doc
    __init__.__signature__ = signature(params)  # type: ignore[attr-defined]
    return __init__


class ShellCopies:
    """``pickle`` and ``copy.deepcopy`` of an env shell copy its whole state, mid-episode
    included: the copy continues exactly like the original (the episode, its generator, the
    agents). The constructor arguments stay available as ``_ezpickle_kwargs``; the attributes
    named in :attr:`not_copied` (a window) are ``None`` in the copy (a new one opens on render).
    Listed before ``EzPickle`` among the bases, whose copies would build a new env instead."""

    not_copied: ClassVar[tuple[str, ...]] = ()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in self.not_copied:
            state[name] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
