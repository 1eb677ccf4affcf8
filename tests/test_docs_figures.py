"""The committed results (docs/figures/*.json and the shipped models' check.json) are strict JSON:
no ``NaN``/``Infinity`` tokens, which Python's json writes by default and other readers (jq,
JavaScript, many JSON libraries) refuse. The commands write the non-finite floats as the strings
``"nan"``/``"inf"`` instead."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGURES = sorted((ROOT / "docs" / "figures").glob("*.json"))
CHECKS = sorted((ROOT / "models").glob("*/check.json"))
RESULTS = FIGURES + CHECKS


def test_there_are_committed_results():
    assert len(FIGURES) > 10 and len(CHECKS) >= 1


@pytest.mark.parametrize("path", RESULTS, ids=[str(p.relative_to(ROOT)) for p in RESULTS])
def test_a_committed_result_is_strict_json(path):
    def refuse(token):
        raise AssertionError(f"{path.relative_to(ROOT)} holds the non-standard JSON token {token}")

    json.loads(path.read_text(), parse_constant=refuse)
