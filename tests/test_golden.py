"""The numbers the project publishes stay fixed through refactorings (tests/golden/record.py).

If a change is *meant* to move numbers, re-record with ``python tests/golden/record.py`` and
say so in the commit. The goldens hold on any CPU: record.py's docstring says what is compared
exactly and why that is portable, and what within which tolerance.
"""

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).with_name("golden")))
import record

GOLDEN = json.loads(record.GOLDEN.read_text())


@pytest.fixture(scope="module")
def evaluation_now() -> dict[str, Any]:
    return record.evaluation_rows()


@pytest.fixture(scope="module")
def vector_now() -> dict[str, Any]:
    return record.vector_trajectories()


def test_evaluation_rows_of_every_baseline_are_unchanged(evaluation_now):
    # Exact, and portable: integer outcomes (search times, declared cells, counts) and floats
    # made of them by + - * / sqrt in a fixed order, which IEEE 754 rounds alike everywhere;
    # the decisions behind them have margins far above the last bit (the last test below).
    bad = record.compare("evaluation", GOLDEN, evaluation_now)
    assert not bad, "\n".join(bad)


def test_vector_env_trajectories_are_unchanged(vector_now):
    # The digest covers integer and boolean arrays only (exact on any CPU); float arrays are
    # compared as sums within record.VECTOR_ATOL.
    bad = record.compare("vector", GOLDEN, vector_now)
    assert not bad, "\n".join(bad)


def test_first_training_updates_are_unchanged():
    pytest.importorskip("stable_baselines3")
    bad = record.compare("training", GOLDEN, record.training_run())
    assert not bad, "\n".join(bad)


# ------------------------------------------------------------------ the comparisons themselves


def _trained(rng: np.random.Generator, lr_scale: float = 1.0) -> dict[str, np.ndarray]:
    """Parameters shaped like the golden run's: a random start plus eight Adam-like steps of
    3e-4 per parameter (the run's learning rate), scaled by ``lr_scale``."""
    out = {}
    for name, s in GOLDEN["training"]["parameters"].items():
        start = rng.normal(0.0, 0.05, s["shape"]).astype(np.float32)
        steps = np.sign(rng.normal(size=s["shape"])).astype(np.float32) * np.float32(8 * 3e-4)
        out[name] = start + np.float32(lr_scale) * steps
    return out


def test_parameter_comparison_ignores_the_last_bits_and_catches_a_real_change():
    base = _trained(np.random.default_rng(1))
    golden = record.parameter_summary(base)

    def bad(params: dict[str, np.ndarray]) -> list[str]:
        return record.compare_parameters(golden, record.parameter_summary(params))

    assert not bad({k: np.nextafter(v, np.float32(np.inf)) for k, v in base.items()})
    assert not bad({k: np.nextafter(v, np.float32(-np.inf)) for k, v in base.items()})
    noise = np.random.default_rng(2)  # what other kernels did to the run on one machine
    assert not bad({k: v + noise.uniform(-2e-7, 2e-7, v.shape) for k, v in base.items()})

    assert bad(_trained(np.random.default_rng(1), lr_scale=0.95))  # 5% smaller learning rate
    assert bad({k: v * (1 + 1e-2) for k, v in base.items()})
    assert bad({k: v * (1 + 1e-3) for k, v in base.items()})
    assert bad({k: v + 1e-4 for k, v in base.items()})
    assert bad({**base, "value_net.bias": base["value_net.bias"] + 1e-3})  # one tensor
    assert bad({k: v for k, v in base.items() if k != "value_net.bias"})


def test_training_golden_holds_parameter_summaries_and_versions_not_a_digest():
    training = GOLDEN["training"]
    assert set(training) == {"final_eval", "parameters"}
    for name, s in training["parameters"].items():
        assert set(s) == {"shape", "norm", "mean", "sample"}, name
        assert all(isinstance(v, float) for v in [s["norm"], s["mean"], *s["sample"]]), name
    versions = GOLDEN["recorded_with"]
    assert {"python", "machine", "numpy", "torch", "stable_baselines3"} <= versions.keys()
    assert all(versions[k] for k in ("python", "machine", "numpy", "torch", "stable_baselines3"))


def test_vector_comparison_digests_exact_values_only_and_sums_floats_within_a_tolerance():
    with pytest.raises(TypeError, match="exact values only"):
        record.digest(np.zeros(3, dtype=np.float32))
    obs = np.random.default_rng(0).random((4, 3, 5), dtype=np.float32)
    golden = {"c": {"digest": record.digest(obs > 0.5), "final_info": [],
                    "floats": {"obs": [record.float_summary(obs)]}}}  # fmt: skip

    def bad(x: np.ndarray) -> list[str]:
        now = {"c": {**golden["c"], "floats": {"obs": [record.float_summary(x)]}}}
        return record.compare_vector(golden, now)

    assert not bad(np.nextafter(obs, np.float32(2.0)))  # every value one float32 ULP up
    assert bad(obs + np.float32(1e-4) * (np.arange(obs.size) == 7).reshape(obs.shape))
    assert bad(np.roll(obs, 1))  # the same values elsewhere: the weighted sum sees it


# ------------------------------------------------------------------ the goldens on another CPU

ONE_ULP_UFUNCS = ("exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "sin", "cos", "tan",
                  "tanh", "arctan", "arctan2", "hypot", "power", "logaddexp")  # fmt: skip


class _OneUlpOff:
    """``ufunc`` with each float result one ULP up or down, by a hash of its bits (so equal
    inputs still give equal results, as on any CPU); exact results 0, 1 and -1 (log(1), exp(0),
    tanh(0): exact in every libm) and non-finite ones unchanged. ``accumulate`` moves every
    partial result, ``reduce`` and ``at`` the final ones."""

    def __init__(self, ufunc: np.ufunc, key: int) -> None:
        self.ufunc, self.key = ufunc, np.uint64(key)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.ufunc, name)

    def nudge(self, r: Any) -> Any:
        a = np.asarray(r)
        if a.dtype not in (np.float32, np.float64):
            return r
        bits = a.view(np.uint32 if a.dtype == np.float32 else np.uint64).astype(np.uint64)
        up = ((bits * self.key) >> np.uint64(63)).astype(bool)
        moved = np.where(up, np.nextafter(a, a.dtype.type(np.inf)),
                         np.nextafter(a, a.dtype.type(-np.inf)))  # fmt: skip
        a = np.where(np.isfinite(a) & (np.abs(a) != 0) & (np.abs(a) != 1), moved, a)
        return a if a.ndim else a[()]

    def __call__(self, *args: Any, out: Any = None, **kwargs: Any) -> Any:
        if out is None and len(args) > self.ufunc.nin:
            args, out = args[: self.ufunc.nin], args[self.ufunc.nin]
        result = self.nudge(self.ufunc(*args, **kwargs))
        if out is None:
            return result
        target = out[0] if isinstance(out, tuple) else out
        np.copyto(target, result, casting=kwargs.get("casting", "same_kind"),
                  where=kwargs.get("where", True))  # fmt: skip
        return target

    def accumulate(self, array: Any, axis: int = 0) -> np.ndarray:
        a = np.moveaxis(np.asarray(array), axis, 0)
        out = np.empty_like(a)
        if len(a):
            out[0] = a[0]
        for i in range(1, len(a)):
            out[i] = self(out[i - 1], a[i])
        return np.moveaxis(out, 0, axis)

    def reduce(self, *args: Any, **kwargs: Any) -> Any:
        return self.nudge(self.ufunc.reduce(*args, **kwargs))

    def at(self, a: np.ndarray, indices: Any, b: Any = None) -> None:
        self.ufunc.at(a, indices, *(() if b is None else (b,)))
        touched = np.unique(np.asarray(indices))
        a[touched] = self.nudge(a[touched])


@pytest.mark.parametrize("key", [0x9E3779B97F4A7C15, 0x5851F42D4C957F2D])
def test_goldens_hold_when_numpy_transcendentals_move_by_one_ulp(
    monkeypatch, key, evaluation_now, vector_now
):
    # Another CPU's numpy takes other SIMD paths for exp, log, tanh, ... (AVX512 vs AVX2 vs
    # baseline: results differ in the last bit). The goldens must not care. The fixtures ran
    # first, so the numba kernels are compiled (they call libm, not these attributes).
    for name in ONE_ULP_UFUNCS:
        monkeypatch.setattr(np, name, _OneUlpOff(getattr(np, name), key))
    bad = record.compare("evaluation", GOLDEN, record.evaluation_rows())
    bad += record.compare("vector", GOLDEN, record.vector_trajectories())
    assert not bad, "\n".join(bad)
