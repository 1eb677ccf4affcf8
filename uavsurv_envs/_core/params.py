"""Environment parameters defined once: name, type, default, check and one line of doc.

An environment lists its parameters as a tuple of :class:`Param` (``search/config.py``,
``multiscale/config.py``; the parameters both take are defined once, in
:mod:`~uavsurv_envs._core.shared_params`). Everything else derives from that tuple:

* :func:`resolve` validates keyword arguments (unknown names are refused with a "did you
  mean"), runs each parameter's check and returns the values, in declaration order;
* :func:`make_config` builds the frozen dataclass of the values (the env's ``config``);
* :func:`signature` gives the keyword-only signature of the env constructor (``help()`` and
  ``inspect.signature`` show it);
* :func:`doc_table` writes the "Arguments" table of the env's documentation page.

Checks validate one value (type, bounds) and may read the values resolved before it (given as
``ctx``); relations between parameters that come later in the signature are checked by the
config's own ``finish`` step (see :func:`resolve`).

Limits (shared by both envs; each env's table says which of its parameters they bound)
    Every size has an upper bound, and the arrays an env (or a vector env of ``n_envs``
    episodes) would allocate are estimated from the arguments before anything is allocated
    (``config.memory_parts(n_envs)``) and refused above :func:`memory_budget`, 8 GiB unless
    the environment variable ``UAVSURV_MEMORY_BUDGET_GIB`` says otherwise: bad input fails at
    construction with a ``ValueError`` that names the argument, never by exhausting memory.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.util
import inspect
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from uavsurv_envs._core.validation import check_choice

Check = Callable[[str, Any, Mapping[str, Any]], Any]

KERNELS = ("numba", "numpy")
"""Values of both envs' ``kernel`` parameter: the compiled step or the numpy reference."""

MAX_STEPS = 2**31 - 1
"""Largest ``max_cycles`` (and ``flight_time``, ``recharge_steps``) of both envs: time stamps and
step counters stay far inside int64, and the observation env's sums over an episode (B E
observations at most, B <= 2**16) stay exact in float64 (below 2**53)."""

MAX_ENVS = 2**20
"""Largest ``n_envs`` of a vector env (their memory is checked too; the seed schedule
``s + k + i * n_envs`` stays within int64 for 2**42 episodes per slot)."""

MAX_REWARD = 1e9
"""Largest reward or penalty per event of the search env: rewards and returns stay finite (and
far from float64's limits) over any episode."""

MEMORY_BUDGET_GIB = 8.0
"""Default memory budget of one env or vector env, in GiB (2**30 bytes)."""

MEMORY_BUDGET_VARIABLE = "UAVSURV_MEMORY_BUDGET_GIB"
"""Environment variable that sets another budget (a positive number of GiB), for a machine with
the memory for larger set-ups."""


def memory_budget() -> int:
    """The memory budget in bytes: :data:`MEMORY_BUDGET_GIB`, or the GiB of the environment
    variable :data:`MEMORY_BUDGET_VARIABLE` if it is set.

    Raises:
        ValueError: the variable is not a positive finite number.
    """
    text = os.environ.get(MEMORY_BUDGET_VARIABLE)
    if text is None:
        return int(MEMORY_BUDGET_GIB * 2**30)
    try:
        gib = float(text)
    except ValueError:
        gib = math.nan
    if not (math.isfinite(gib) and gib > 0):
        raise ValueError(
            f"the environment variable {MEMORY_BUDGET_VARIABLE} must be a positive number of GiB, "
            f"got {text!r}"
        )
    return int(gib * 2**30)


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB" if n_bytes >= 2**27 else f"{n_bytes / 2**20:.3g} MiB"


def check_memory(what: str, parts: Mapping[str, int]) -> None:
    """Refuse a set-up whose estimated arrays exceed :func:`memory_budget`.

    Args:
        what: the arguments the estimate depends on, for the message (``"grid_shape=(10, 10),
            n_uavs=2"``).
        parts: bytes per named part of the estimate (the largest ones are named).

    Raises:
        ValueError: the sum exceeds the budget (the message gives the estimate, its largest
            parts, the budget and how to raise it).
    """
    total = sum(parts.values())
    budget = memory_budget()
    if total <= budget:
        return
    largest = sorted(((v, k) for k, v in parts.items() if v > 0), reverse=True)[:3]
    detail = ", ".join(f"{k} {_gib(v)}" for v, k in largest)
    raise ValueError(
        f"{what} would need about {_gib(total)} of memory ({detail}), more than the budget of "
        f"{_gib(budget)}; use smaller values, or set the environment variable "
        f"{MEMORY_BUDGET_VARIABLE} to a larger number of GiB on a machine that has them"
    )


def numba_available() -> bool:
    """numba is installed (found without importing it)."""
    return importlib.util.find_spec("numba") is not None


DEFAULT_KERNEL = "numba" if numba_available() else "numpy"
"""``kernel`` default: the compiled step where numba is installed (a core dependency)."""


def check_kernel(name: str, value: Any, ctx: Mapping[str, Any] | None = None) -> str:
    """Validate ``kernel`` (both envs): one of :data:`KERNELS`; ``"numba"`` needs numba."""
    value = check_choice(name, value, KERNELS)
    if value == "numba" and not numba_available():
        raise ValueError(
            f'{name}="numba" needs the numba package (pip install numba), which is not '
            'installed; install it or pass kernel="numpy" (the slower reference)'
        )
    return str(value)


@dataclass(frozen=True)
class Param:
    """One keyword argument of an environment.

    Attributes:
        name: the keyword.
        default: its default value.
        type: the annotation, as text (``"tuple[int, int]"``), for the signature and the docs.
        doc: one line of documentation (the Arguments table of the env's page).
        check: ``check(name, value, ctx) -> value``: validates and normalises the value,
            raising ``ValueError`` that names the argument, the value and what is allowed;
            ``ctx`` holds the values resolved so far.
    """

    name: str
    default: Any
    type: str
    doc: str
    check: Check


def _default_text(value: Any) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return repr(value)


def resolve(
    params: Sequence[Param],
    kwargs: Mapping[str, Any],
    owner: str,
    finish: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Validate ``kwargs`` against ``params``: the values of every parameter, in order.

    Args:
        params: the parameter table.
        kwargs: the given keyword arguments (missing ones take their defaults).
        owner: the callable's name, for the error message.
        finish: optional step that checks relations between values and resolves defaults
            that depend on several of them; it receives and returns the dict.

    Raises:
        TypeError: an unknown keyword (with the closest valid ones).
        ValueError: an invalid value (from the checks).
    """
    names = [p.name for p in params]
    unknown = [k for k in kwargs if k not in names]
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(str(k), names, n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        # Python's own wording for the first one ("got an unexpected keyword argument 'x'"),
        # which callers match to drop an optional argument (TorchRL's GymEnv retries without
        # ``frameskip`` on it); the rest and the valid arguments follow.
        more = f", and {', '.join(hints[1:])}" if len(hints) > 1 else ""
        raise TypeError(
            f"{owner} got an unexpected keyword argument {hints[0]}{more}; "
            f"valid arguments: {', '.join(names)}"
        )
    values: dict[str, Any] = {}
    for p in params:
        values[p.name] = p.check(p.name, kwargs.get(p.name, p.default), values)
    return finish(values) if finish is not None else values


def make_config(name: str, params: Sequence[Param], base: type, doc: str) -> type:
    """A frozen dataclass with one field per parameter (in order), derived from ``base``."""
    fields = [(p.name, Any) for p in params]
    cls = dataclasses.make_dataclass(name, fields, bases=(base,), frozen=True)
    cls.__doc__ = doc
    cls.__module__ = base.__module__
    return cls


def signature(params: Sequence[Param], self_param: bool = True) -> inspect.Signature:
    """The keyword-only signature ``(self, *, name: type = default, ...)``."""
    out = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)] if self_param else []
    out += [
        inspect.Parameter(
            p.name, inspect.Parameter.KEYWORD_ONLY, default=p.default, annotation=p.type
        )
        for p in params
    ]
    return inspect.Signature(out, return_annotation=None)


def doc_table(params: Sequence[Param], indent: int = 4, width: int = 27) -> str:
    """The Arguments table of an env's documentation page: ``name=default  doc`` lines."""
    pad = " " * indent
    lines = []
    for p in params:
        head = f"{p.name}={_default_text(p.default)}"
        if len(head) >= width:
            lines.append(f"{pad}{head}")
            lines.append(f"{pad}{'':<{width}}{p.doc}")
        else:
            lines.append(f"{pad}{head:<{width}}{p.doc}")
    return "\n".join(lines)
