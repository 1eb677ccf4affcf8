"""The models shipped in models/ load and evaluate to the numbers their check.json records
(a few evaluation seeds through baselines.evaluate; the 1000-episode results are in
docs/training.md)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

MODELS = Path(__file__).resolve().parents[2] / "models"
SHIPPED = sorted(p.parent for p in MODELS.glob("*/check.json"))


def test_every_model_folder_is_complete():
    for folder in MODELS.glob("*/"):
        for name in ("model.zip", "config.yaml", "versions.json", "check.json"):
            assert (folder / name).exists(), f"{folder.name}/{name}"
        assert (folder / "model.zip").stat().st_size < 10 * 2**20  # small enough to ship


@pytest.mark.parametrize("folder", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_model_evaluates_to_its_documented_numbers(folder):
    from baselines.base import EnvShiftWarning
    from baselines.evaluate import evaluate

    check = json.loads((folder / "check.json").read_text())
    env_kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in check["env_kwargs"].items()}
    for mode, expected in check["expected"].items():
        with warnings.catch_warnings():  # a size-free model's check may run off its training env
            warnings.simplefilter("ignore", EnvShiftWarning)
            summary = evaluate(
                f"{check['algo']}:{folder / 'model.zip'}",
                env_kwargs,
                runs=check["runs"],
                seed=check["seed"],
                env=check["env"],
                policy_kwargs={"deterministic": mode == "greedy"},
            )
        for key, value in expected.items():
            assert summary[key] == pytest.approx(value, abs=1e-9), (mode, key)
