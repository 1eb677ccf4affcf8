"""The models shipped in models/ load and evaluate to the numbers their check.json records
(a few evaluation seeds through baselines.evaluate; the 1000-episode results are in
docs/training.md). A model is an SB3 ``model.zip`` or a batched mappo/ippo ``model.pt``.

The policies are torch networks, whose floats may differ in their last bits on another CPU; a
greedy policy then may take another move at a near tie and an episode may end a few steps
earlier or later. The numbers are therefore compared with a tolerance (``TOLERANCE``), wide
enough for that and far narrower than what a model that no longer loads or reads other inputs
gives (hundreds of steps, most episodes truncated)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

pytest.importorskip("torch")

MODELS = Path(__file__).resolve().parents[2] / "models"
SHIPPED = sorted(p.parent for p in MODELS.glob("*/check.json"))
MODEL_FILES = ("model.zip", "model.pt")  # SB3, batched mappo/ippo
TOLERANCE = {"mean_time": {"rel": 0.1, "abs": 1.0}, "error_rate": {"abs": 0.2}, "g": {"rel": 0.02}}
"""How far a recomputed figure may be from check.json's (module docstring)."""


def model_file(folder: Path) -> Path:
    found = [folder / name for name in MODEL_FILES if (folder / name).exists()]
    assert len(found) == 1, f"{folder.name}: exactly one of {MODEL_FILES}, found {found}"
    return found[0]


@pytest.mark.parametrize("folder", SHIPPED, ids=[p.name for p in SHIPPED])
def test_read_check_gives_the_env_its_floats_back(folder):
    """check.json is strict JSON (tests/test_docs_figures.py): comm_range inf is the string
    ``"inf"`` there, which ``read_check`` turns back into the float."""
    from training.ship import read_check

    assert all(not isinstance(v, str) or v not in ("inf", "-inf", "nan")
               for v in read_check(folder)["env_kwargs"].values())  # fmt: skip


def test_every_model_folder_is_complete():
    for folder in MODELS.glob("*/"):
        for name in ("config.yaml", "versions.json", "check.json"):
            assert (folder / name).exists(), f"{folder.name}/{name}"
        assert model_file(folder).stat().st_size < 10 * 2**20  # small enough to ship


@pytest.mark.parametrize("folder", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_model_evaluates_to_its_documented_numbers(folder):
    from baselines.base import EnvShiftWarning
    from baselines.evaluate import evaluate

    model = model_file(folder)
    if model.suffix == ".zip":
        pytest.importorskip("stable_baselines3")
        pytest.importorskip("sb3_contrib")
    from training.ship import read_check

    check = read_check(folder)
    env_kwargs = check["env_kwargs"]
    for mode, expected in check["expected"].items():
        with warnings.catch_warnings():  # a size-free model's check may run off its training env
            warnings.simplefilter("ignore", EnvShiftWarning)
            summary = evaluate(
                f"{check['algo']}:{model}",
                env_kwargs,
                runs=check["runs"],
                seed=check["seed"],
                env=check["env"],
                policy_kwargs={"deterministic": mode == "greedy"},
            )
        for key, value in expected.items():
            assert summary[key] == pytest.approx(value, **TOLERANCE[key]), (mode, key)
