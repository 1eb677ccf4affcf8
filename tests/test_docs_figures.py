"""The committed results in docs/figures are strict JSON: no ``NaN``/``Infinity`` tokens, which
Python's json writes by default and other readers (jq, JavaScript, many JSON libraries) refuse.
The commands write the non-finite floats as the strings ``"nan"``/``"inf"`` instead."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
RESULTS = sorted(FIGURES.glob("*.json"))


def test_there_are_committed_results():
    assert len(RESULTS) > 10


@pytest.mark.parametrize("path", RESULTS, ids=[p.name for p in RESULTS])
def test_a_committed_result_is_strict_json(path):
    def refuse(token):
        raise AssertionError(f"{path.name} holds the non-standard JSON token {token}")

    json.loads(path.read_text(), parse_constant=refuse)
