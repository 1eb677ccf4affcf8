"""Argument validation with messages that name the argument, the value and what is allowed.

All environment constructors and public functions validate through these helpers so that bad
input fails early with a ``ValueError`` instead of being clipped or crashing inside numpy.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any


def _fmt(value: Any) -> str:
    return repr(value)


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as ``int`` if it is an integer in ``[low, high]``, else raise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {_fmt(value)}")
    value = int(value)
    if low is not None and value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value}")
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
) -> float:
    """Return ``value`` as ``float`` if it is a real number within the given bounds.

    Args:
        name: argument name used in the error message.
        value: the value to check.
        low, high: bounds (``None`` for unbounded).
        low_open, high_open: whether the bound itself is excluded.
        allow_inf: accept ``float("inf")`` (checked against the bounds like any value).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {_fmt(value)}")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must not be NaN")
    if math.isinf(value) and not allow_inf:
        raise ValueError(f"{name} must be finite, got {value}")
    if low is not None:
        if low_open and not value > low:
            raise ValueError(f"{name} must be > {low}, got {value}")
        if not low_open and not value >= low:
            raise ValueError(f"{name} must be >= {low}, got {value}")
    if high is not None:
        if high_open and not value < high:
            raise ValueError(f"{name} must be < {high}, got {value}")
        if not high_open and not value <= high:
            raise ValueError(f"{name} must be <= {high}, got {value}")
    return value


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` listing them."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {_fmt(value)}")
    return value


def check_bool(name: str, value: Any) -> bool:
    """Return ``value`` if it is a ``bool``."""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be True or False, got {_fmt(value)}")
    return value


def check_shape2(name: str, value: Any, low: int = 1) -> tuple[int, int]:
    """Return a pair of integers ``(a, b)`` each ``>= low``."""
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise ValueError(f"{name} must be a pair of integers, got {_fmt(value)}")
    return (check_int(f"{name}[0]", value[0], low), check_int(f"{name}[1]", value[1], low))


def check_cell(name: str, value: Any, grid_shape: tuple[int, int]) -> tuple[int, int]:
    """Return ``(row, col)`` if ``value`` is a cell of a grid of ``grid_shape`` (0-based)."""
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise ValueError(f"{name} must be a (row, column) pair, got {_fmt(value)}")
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
    """Return a tuple of cells, optionally of a given length and pairwise distinct."""
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ValueError(f"{name} must be a sequence of (row, column) cells, got {_fmt(value)}")
    cells = tuple(check_cell(f"{name}[{i}]", v, grid_shape) for i, v in enumerate(value))
    if length is not None and len(cells) != length:
        raise ValueError(f"{name} must contain {length} cells, got {len(cells)}")
    if distinct and len(set(cells)) != len(cells):
        raise ValueError(f"{name} must not contain the same cell twice, got {cells}")
    return cells


def check_render_mode(render_mode: Any, modes: Sequence[str]) -> str | None:
    """Return ``render_mode`` if it is ``None`` or one of ``modes``."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be None or one of {tuple(modes)}, got {render_mode!r}")
    return render_mode


def check_action(agent: str, value: Any, n: int) -> int:
    """Return ``value`` as ``int`` if it is a valid action of ``Discrete(n)``."""
    if type(value) is int and 0 <= value < n:  # the common case, without the ABC check
        return value
    ok = (
        isinstance(value, numbers.Integral) and not isinstance(value, bool) and 0 <= value < n
    ) or (
        # a 0-d integer numpy array (as some RL libraries hand out)
        getattr(value, "shape", None) == ()
        and getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u")
        and 0 <= int(value) < n
    )
    if not ok:
        raise ValueError(f"action of {agent} must be an integer in [0, {n - 1}], got {value!r}")
    return int(value)
