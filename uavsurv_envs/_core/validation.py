"""Argument validation with messages that name the argument, the value and what is allowed.

All environment constructors and public functions validate through these helpers so that bad
input fails early with a ``ValueError`` instead of being clipped or crashing inside numpy.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

MAX_SEED = 2**62
"""Largest base seed of the vector envs, whose seed schedule ``s + k + i * N`` must stay within
int64 for any practical number of episodes."""

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxtuple, _REPR.maxlist, _REPR.maxdict = 3, 8, 8, 8
_REPR.maxstring, _REPR.maxother = 80, 200


def short_repr(value: Any) -> str:
    """``repr(value)`` for a message, shortened: a huge integer by its number of digits, a long
    sequence or string by its first items (the message stays short and cheap to build)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        value = int(value)
        if value.bit_length() > 200:
            digits = int(value.bit_length() * math.log10(2)) + 1
            return f"{'-' if value < 0 else ''}<an integer of about {digits} digits>"
        return repr(value)
    try:
        return _REPR.repr(value)
    except Exception:  # a value whose repr fails is still named by its type
        return f"<{type(value).__name__}>"


def _scalar(value: Any) -> Any:
    """A 0-d numpy array as its Python scalar (numpy scalars and other values unchanged)."""
    if isinstance(value, np.ndarray) and value.shape == ():
        return value.item()
    return value


def as_sequence(value: Any) -> Any:
    """A numpy array of one or more dimensions as a (nested) list, so that ``np.array([10,
    10])`` is read like ``(10, 10)``; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        return value.tolist()
    return value


def is_sequence(value: Any) -> bool:
    """A list, tuple or other non-string sequence, or a numpy array of one or more dims."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes))


def check_int(
    name: str, value: Any, low: int | None = None, high: int | None = None, *, why: str = ""
) -> int:
    """Return ``value`` as ``int`` if it is an integer in ``[low, high]``, else raise.

    Python and numpy integers (and 0-d integer arrays) are accepted; bools and floats are not.
    ``why``, the reason of the bounds, is added to the message.
    """
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {short_repr(value)}")
    value = int(value)
    reason = f" ({why})" if why else ""
    if low is not None and value < low:
        raise ValueError(f"{name} must be >= {low}{reason}, got {short_repr(value)}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}{reason}, got {short_repr(value)}")
    return value


def check_float(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
    why: str = "",
) -> float:
    """Return ``value`` as ``float`` if it is a real number within the given bounds.

    Args:
        name: argument name used in the error message.
        value: the value to check.
        low, high: bounds (``None`` for unbounded).
        low_open, high_open: whether the bound itself is excluded.
        allow_inf: accept ``float("inf")`` (checked against the bounds like any value).
        why: the reason of the bounds, added to the message (``"informative sensor"``).
    """
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {short_repr(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise ValueError(f"{name} must be finite, got {short_repr(value)}") from None
    if math.isnan(value):
        raise ValueError(f"{name} must not be NaN")
    if math.isinf(value) and not allow_inf:
        raise ValueError(f"{name} must be finite, got {value}")
    reason = f" ({why})" if why else ""
    if low is not None and not (value > low if low_open else value >= low):
        raise ValueError(
            f"{name} must be {'>' if low_open else '>='} {_bound(low)}{reason}, got {value!r}"
        )
    if high is not None and not (value < high if high_open else value <= high):
        raise ValueError(
            f"{name} must be {'<' if high_open else '<='} {_bound(high)}{reason}, got {value!r}"
        )
    return value


def _bound(x: float) -> str:
    """A bound as the message writes it: ``0.5``, ``1e+12``."""
    return repr(x) if x == 0 or 1e-4 <= abs(x) < 1e6 else f"{x:g}"


def choice_scalar(value: Any) -> Any:
    """The Python value of an unambiguous numpy scalar: a 0-d array or a numpy scalar
    (``np.array("avg")``, ``np.str_("avg")``) as its ``str``/``int``/...; anything else
    unchanged (an array of one or more dimensions stays an array, and is no choice)."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str) and type(value) is not str:
        value = str(value)
    return value


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    """Return the entry of ``choices`` that ``value`` is, else raise ``ValueError`` listing them.

    A numpy string (``np.str_``, a 0-d array) is its string; an array of one or more
    dimensions, a list or any value of another type than the choice's is refused (no
    element-wise comparison, no ``True == 1``).
    """
    choices = tuple(choices)
    plain = choice_scalar(value)
    for option in choices:
        if type(plain) is type(option) and plain == option:
            return option
    raise ValueError(f"{name} must be one of {choices}, got {short_repr(value)}")


def check_bool(name: str, value: Any) -> bool:
    """Return ``value`` as ``bool`` if it is a Python or numpy bool (``np.True_`` included)."""
    value = _scalar(value)
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {short_repr(value)}")
    return bool(value)


def check_seed(name: str, value: Any, high: int | None = None) -> int | None:
    """Return ``value`` as ``int`` (or ``None``) if it is a non-negative integer seed."""
    if value is None:
        return None
    value = _scalar(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < 0:
        raise ValueError(f"{name} must be a non-negative integer or None, got {short_repr(value)}")
    if high is not None and int(value) > high:
        raise ValueError(f"{name} must be <= {high}, got {value}")
    return int(value)


def check_shape2(name: str, value: Any, low: int = 1, high: int | None = None) -> tuple[int, int]:
    """Return a pair of integers ``(a, b)`` each in ``[low, high]`` (a sequence or a numpy
    array)."""
    if not is_sequence(value) or len(value) != 2:
        raise ValueError(f"{name} must be a pair of integers, got {short_repr(value)}")
    value = as_sequence(value)
    return (check_int(f"{name}[0]", value[0], low, high),
            check_int(f"{name}[1]", value[1], low, high))  # fmt: skip


def check_cell(name: str, value: Any, grid_shape: tuple[int, int]) -> tuple[int, int]:
    """Return ``(row, col)`` if ``value`` is a cell of a grid of ``grid_shape`` (0-based); a
    pair or a length-2 integer numpy array."""
    if not is_sequence(value) or len(value) != 2:
        raise ValueError(f"{name} must be a (row, column) pair, got {short_repr(value)}")
    value = as_sequence(value)
    rows, cols = grid_shape
    r = check_int(f"{name} row", value[0], 0, rows - 1)
    c = check_int(f"{name} column", value[1], 0, cols - 1)
    return (r, c)


def check_cells(
    name: str,
    value: Any,
    grid_shape: tuple[int, int],
    *,
    length: int | None = None,
    distinct: bool = False,
) -> tuple[tuple[int, int], ...]:
    """Return a tuple of cells, optionally of a given length and pairwise distinct (a sequence
    of pairs or an ``(n, 2)`` integer numpy array)."""
    if not is_sequence(value):
        raise ValueError(
            f"{name} must be a sequence of (row, column) cells, got {short_repr(value)}"
        )
    value = as_sequence(value)
    cells = tuple(check_cell(f"{name}[{i}]", v, grid_shape) for i, v in enumerate(value))
    if length is not None and len(cells) != length:
        raise ValueError(f"{name} must contain {length} cells, got {len(cells)}")
    if distinct and len(set(cells)) != len(cells):
        raise ValueError(f"{name} must not contain the same cell twice, got {cells}")
    return cells


def check_render_mode(render_mode: Any, modes: Sequence[str]) -> str | None:
    """Return ``render_mode`` if it is ``None`` or one of ``modes`` (a numpy string as ``str``)."""
    if render_mode is None:
        return None
    try:
        return check_choice("render_mode", render_mode, modes)
    except ValueError:
        raise ValueError(f"render_mode must be None or one of {tuple(modes)}, got "
                         f"{short_repr(render_mode)}") from None  # fmt: skip


def check_action(agent: str, value: Any, n: int) -> int:
    """Return ``value`` as ``int`` if it is a valid action of ``Discrete(n)``: a Python or
    numpy integer, or a 0-d or shape-``(1,)`` integer numpy array (as RL libraries hand out)."""
    if type(value) is int and 0 <= value < n:  # the common case, without the ABC check
        return value
    ok = (
        isinstance(value, numbers.Integral) and not isinstance(value, bool) and 0 <= int(value) < n
    ) or (
        getattr(value, "shape", None) in ((), (1,))
        and getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u")
        and 0 <= int(value.reshape(-1)[0]) < n
    )
    if not ok:
        raise ValueError(f"action of {agent} must be an integer in [0, {n - 1}], got {value!r}")
    return int(np.asarray(value).reshape(-1)[0])


def check_action_array(
    actions: Any, shape: tuple[int, int], n: int, rows: Any = None
) -> np.ndarray:
    """Return ``actions`` as an array if it is an integer array of ``shape`` (episodes, UAVs)
    whose entries (those of ``rows`` only, if given) are in ``[0, n)``, else raise."""
    acts = np.asarray(actions)
    if acts.shape != tuple(shape) or acts.dtype.kind not in "iu":
        raise ValueError(
            f"actions must be an integer array of shape {tuple(shape)}, "
            f"got {acts.dtype} {acts.shape}"
        )
    checked = acts if rows is None else acts[rows]
    if checked.size:
        lo, hi = checked.min(), checked.max()
        if lo < 0 or hi >= n:
            raise ValueError(f"actions must be in [0, {n - 1}], got {lo}..{hi}")
    return acts


def check_action_dict(actions: Any) -> Mapping[str, Any]:
    """Return ``actions`` if it is a mapping (agent name -> action), else raise."""
    if not isinstance(actions, Mapping):
        raise ValueError(
            f"actions must be a dict mapping agent names to actions, got {short_repr(actions)}"
        )
    return actions


# -- checks for parameter tables (uavsurv_envs._core.params) -------------------------------------
# Each factory returns ``check(name, value, ctx) -> value``.


def integer(low: int | None = None, high: int | None = None) -> Any:
    """An integer in ``[low, high]``."""
    return lambda name, value, ctx: check_int(name, value, low, high)


def real(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> Any:
    """A real number within the bounds (see :func:`check_float`)."""
    return lambda name, value, ctx: check_float(
        name, value, low, high, low_open=low_open, high_open=high_open, allow_inf=allow_inf
    )


def choice(options: Sequence[Any]) -> Any:
    """One of ``options`` (returned as given in ``options``, e.g. a numpy string as ``str``)."""
    return lambda name, value, ctx: check_choice(name, value, options)


def boolean() -> Any:
    """``True`` or ``False`` (numpy bools included)."""
    return lambda name, value, ctx: check_bool(name, value)


def optional(check: Any) -> Any:
    """``None`` or what ``check`` accepts."""
    return lambda name, value, ctx: None if value is None else check(name, value, ctx)


def render_mode(modes: Sequence[str]) -> Any:
    """``None`` or one of the render ``modes``."""
    return lambda name, value, ctx: check_render_mode(value, modes)
