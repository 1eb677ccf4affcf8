"""The numbers the project publishes stay fixed through refactorings (tests/golden/record.py).

If a change is *meant* to move numbers, re-record with ``python tests/golden/record.py`` and
say so in the commit.
"""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).with_name("golden")))
import record

GOLDEN = json.loads(record.GOLDEN.read_text())


def test_evaluation_rows_of_every_baseline_are_unchanged():
    now = json.loads(json.dumps(record.evaluation_rows()))
    assert now.keys() == GOLDEN["evaluation"].keys()
    for key, rows in GOLDEN["evaluation"].items():
        assert now[key] == rows, key


def test_vector_env_trajectories_are_unchanged():
    now = json.loads(json.dumps(record.vector_trajectories()))
    assert now == GOLDEN["vector"]


def test_first_training_updates_are_unchanged():
    pytest.importorskip("stable_baselines3")
    now = json.loads(json.dumps(record.training_run()))
    assert now == GOLDEN["training"]
