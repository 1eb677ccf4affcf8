"""What a configuration value may be, and the tables of keys checked against it.

:class:`Rule` is a value's check and its text ("KEY must be ..."); :func:`integer`, :func:`real`,
:func:`boolean`, :func:`choice`, :func:`optional`, :func:`text`, :func:`mapping` and
:func:`net_arch` build the rules of :mod:`training.schema`'s tables. A :class:`Key` is one
configuration key (name, default, rule, doc); :func:`check_table` checks a mapping against a
table of keys, :func:`with_defaults` completes it, :func:`flag_type` applies a rule to a
command-line flag. The first bad value raises :class:`ConfigError` with its dotted key.
"""

from __future__ import annotations

import copy
import difflib
import math
import numbers
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A configuration value that is not allowed.

    Attributes:
        key: its dotted path (``algo_kwargs.n_steps``, ``mix[1].n_envs``, ``config``).
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


# --------------------------------------------------------------------------- rules


_INVALID = object()
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


class Rule:
    """What a value may be: ``text`` completes "KEY must be ...", ``convert`` returns the value
    normalised (``"3e-4"``, which PyYAML reads as a string, becomes 0.0003) or ``_INVALID``."""

    def __init__(self, text: str | Callable[[], str], convert: Callable[[Any], Any],
                 choices: Callable[[], Sequence[Any]] | None = None) -> None:  # fmt: skip
        self._text, self.convert, self._choices = text, convert, choices

    @property
    def text(self) -> str:
        return self._text() if callable(self._text) else self._text

    def __call__(self, key: str, value: Any) -> Any:
        out = self.convert(value)
        if out is _INVALID:
            hint = did_you_mean(value, self._choices()) if self._choices else ""
            raise ConfigError(key, f"{key} must be {self.text}, got {value!r}{hint}")
        return out


def did_you_mean(value: Any, names: Iterable[Any]) -> str:
    """`` (did you mean 'x'?)`` for the name closest to ``value``, or ``""``."""
    strings = [str(n) for n in names if isinstance(n, str)]
    if not isinstance(value, str) or not strings:
        return ""
    lower = {s.lower(): s for s in strings}
    close = difflib.get_close_matches(value.lower(), list(lower), n=1)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
        return float(value)
    return None


def integer(low: int | None = None, high: int | None = None) -> Rule:
    """An integer in ``[low, high]`` (integral floats and numeric strings are converted)."""
    text = "an integer" + (f" >= {low}" if low is not None else "")
    text += f", at most {high:,}" if high is not None else ""

    def convert(value: Any) -> Any:
        if isinstance(value, bool):
            return _INVALID
        if isinstance(value, numbers.Integral):
            n = int(value)
        elif isinstance(value, str) and re.fullmatch(r"\s*[-+]?\d+\s*", value):
            n = int(value)
        else:
            x = _number(value)
            if x is None or not math.isfinite(x) or x != int(x):
                return _INVALID
            n = int(x)
        if (low is not None and n < low) or (high is not None and n > high):
            return _INVALID
        return n

    return Rule(text, convert)


def real(low: float | None = None, high: float | None = None, *, low_open: bool = False,
         high_open: bool = False) -> Rule:  # fmt: skip
    """A finite number within the bounds (numeric strings such as ``"3e-4"`` are converted)."""
    if low is not None and high is not None:
        text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    elif low is not None:
        text = f"a number {'>' if low_open else '>='} {low:g}"
    elif high is not None:
        text = f"a number {'<' if high_open else '<='} {high:g}"
    else:
        text = "a finite number"

    def convert(value: Any) -> Any:
        x = _number(value)
        if x is None or not math.isfinite(x):
            return _INVALID
        if low is not None and (x < low or (low_open and x == low)):
            return _INVALID
        if high is not None and (x > high or (high_open and x == high)):
            return _INVALID
        return x

    return Rule(text, convert)


def boolean() -> Rule:
    """``true`` or ``false`` (not 0, 1 or a string)."""
    return Rule("true or false", lambda v: bool(v) if type(v).__name__ in ("bool", "bool_")
                else _INVALID)  # fmt: skip


def choice(values: Sequence[Any] | Callable[[], Sequence[Any]], text: str | None = None,
           lower: bool = False) -> Rule:  # fmt: skip
    """One of ``values`` (a callable: read at each check, for a registry that grows)."""
    get = values if callable(values) else (lambda: values)

    def convert(value: Any) -> Any:
        if lower and isinstance(value, str):
            value = value.lower()
        for v in get():
            if value == v and type(value) is type(v):
                return v
        return _INVALID

    return Rule(text or (lambda: f"one of {list(get())}"), convert, get)


def optional(rule: Rule) -> Rule:
    """``null`` or ``rule``."""
    return Rule(lambda: f"null or {rule.text}", lambda v: None if v is None else rule.convert(v))


def text() -> Rule:
    """A non-empty string."""
    return Rule("a non-empty string", lambda v: v if isinstance(v, str) and v.strip() else _INVALID)


def mapping() -> Rule:
    """A mapping (``null`` is an empty one)."""
    return Rule("a mapping", lambda v: {} if v is None else dict(v) if isinstance(v, Mapping)
                else _INVALID)  # fmt: skip


def _widths(value: Any) -> Any:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        return _INVALID
    out = [integer(1).convert(v) for v in value]
    return _INVALID if any(w is _INVALID for w in out) else out


def net_arch(split: bool) -> Rule:
    """Hidden layer widths: a list, or (``split``) ``{pi: [...], vf: [...]}`` per network."""
    text = "a list of layer widths (integers >= 1)"

    def convert(value: Any) -> Any:
        if split and isinstance(value, Mapping):
            if not set(value) <= {"pi", "vf"}:
                return _INVALID
            out = {k: _widths(v) for k, v in value.items()}
            return _INVALID if any(v is _INVALID for v in out.values()) else out
        return _widths(value)

    return Rule(text + (" or {pi: [...], vf: [...]}" if split else ""), convert)


def _converted(check: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def convert(value: Any) -> Any:
        try:
            return check(value)
        except ValueError:
            return _INVALID

    return convert


# --------------------------------------------------------------------------- keys


@dataclass(frozen=True)
class Key:
    """One configuration key: its name, default, what it may be and one line of doc."""

    name: str
    default: Any
    rule: Rule
    doc: str


def check_table(keys: Sequence[Key], values: Mapping[str, Any], where: str, what: str,
                reserved: Mapping[str, str] | None = None,
                place: str = "") -> dict[str, Any]:  # fmt: skip
    """``values`` checked against ``keys`` (the given keys only, normalised).

    Args:
        keys: the table.
        values: the mapping to check.
        where: its dotted path (``"imitation"``; ``""`` at the top level).
        what: its name in the unknown-key message (``"imitation keys"``).
        reserved: names that exist but may not be set, with the reason.
        place: said after the unknown keys (``" for ppo"``).

    Raises:
        ConfigError: an unknown or reserved key (with the closest valid one), or a bad value.
    """
    by_name = {k.name: k for k in keys}
    for name in values:
        if name in by_name:
            continue
        path = f"{where}.{name}" if where else str(name)
        if reserved and name in reserved:
            raise ConfigError(path, f"{path} cannot be set here: {reserved[name]}")
        unknown = sorted(str(n) for n in values if n not in by_name)
        hint = did_you_mean(unknown[0], by_name)
        raise ConfigError(path, f"unknown {what} {unknown}{place}{hint}; allowed: "
                               f"{sorted(by_name)}")  # fmt: skip
    return {
        name: by_name[name].rule(f"{where}.{name}" if where else name, value)
        for name, value in values.items()
    }


def with_defaults(keys: Sequence[Key], values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` completed with the defaults of ``keys``."""
    return {**{k.name: copy.deepcopy(k.default) for k in keys}, **values}


# --------------------------------------------------------------------------- command lines


def flag_type(name: str, rule: Rule, names: Sequence[str] = ()) -> Callable[[str], Any]:
    """An argparse ``type`` that applies ``rule``: a bad value is argparse's one error line
    (``argument --seed: '-1' is not allowed (must be an integer >= 0, ...)``).

    Args:
        name: the flag's key, for argparse's messages.
        rule: the value's rule.
        names: valid values for a "did you mean".
    """
    import argparse

    def parse(text: str) -> Any:
        out = rule.convert(text)
        if out is _INVALID:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed (must be {rule.text}){did_you_mean(text, names)}"
            )
        return out

    parse.__name__ = name
    return parse
