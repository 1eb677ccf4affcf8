"""Fixtures shared by the test suite (helpers in :mod:`tests.helpers`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from tests.helpers import deep_equal


@pytest.fixture
def same() -> Callable[[Any, Any], bool]:
    """:func:`deep_equal`."""
    return deep_equal


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with seed 0."""
    return np.random.default_rng(0)
