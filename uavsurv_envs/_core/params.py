"""Environment parameters defined once: name, type, default, check and one line of doc.

An environment lists its parameters as a tuple of :class:`Param` (``search/config.py``,
``multiscale/config.py``). Everything else derives from that tuple:

* :func:`resolve` validates keyword arguments (unknown names are refused with a "did you
  mean"), runs each parameter's check and returns the values, in declaration order;
* :func:`make_config` builds the frozen dataclass of the values (the env's ``config``);
* :func:`signature` gives the keyword-only signature of the env constructor (``help()`` and
  ``inspect.signature`` show it);
* :func:`doc_table` writes the "Arguments" table of the env's documentation page.

Checks validate one value (type, bounds) and may read the values resolved before it (given as
``ctx``); relations between parameters that come later in the signature are checked by the
config's own ``finish`` step (see :func:`resolve`).
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.util
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

Check = Callable[[str, Any, Mapping[str, Any]], Any]

KERNELS = ("numba", "numpy")
"""Values of both envs' ``kernel`` parameter: the compiled step or the numpy reference."""


def numba_available() -> bool:
    """numba is installed (found without importing it)."""
    return importlib.util.find_spec("numba") is not None


DEFAULT_KERNEL = "numba" if numba_available() else "numpy"
"""``kernel`` default: the compiled step where numba is installed (a core dependency)."""


def check_kernel(name: str, value: Any, ctx: Mapping[str, Any] | None = None) -> str:
    """Validate ``kernel`` (both envs): one of :data:`KERNELS`; ``"numba"`` needs numba."""
    if value not in KERNELS:
        raise ValueError(f"{name} must be one of {KERNELS}, got {value!r}")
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
        raise TypeError(
            f"{owner} got unexpected keyword argument(s) {', '.join(hints)}; "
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
