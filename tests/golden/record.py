"""Record (or check) the golden outputs that pin the project's numbers.

    python tests/golden/record.py            # rewrite tests/golden/golden.json
    python tests/golden/record.py --check    # compare with it (what tests/test_golden.py does)
    python tests/golden/record.py --sections evaluation vector   # rewrite only those sections

The golden file holds what a refactoring must not change, in a form that is the same on every
machine:

* ``evaluation``: the rows of every baseline on a few seeds and settings of both environments,
  compared exactly (see "What is exact" below).
* ``vector``: vector-env trajectories under random actions. The integer and boolean arrays
  (action masks, terminations, episode seeds, finished slots) as one SHA-256 digest, compared
  exactly; the float arrays (observations, state, rewards, returns) as a weighted sum per
  array (:func:`float_summary`), compared within :data:`VECTOR_ATOL` (except WIOG's, which
  are not portable: :data:`FLOATS_NOT_COMPARED`); the finished episodes' stats exactly.
* ``training``: the first updates of a short PPO run under a fixed seed. Its evaluation (integer
  outcomes exactly, the mean return within :data:`RETURN_ATOL`) and per-tensor summaries of the
  trained parameters (:func:`parameter_summary`), compared within :data:`PARAM_ATOL` +
  :data:`PARAM_RTOL` ``* |golden|``.
* ``recorded_with``: the versions and the machine that recorded the file (printed when a
  comparison fails; not compared).

Why not digests of everything. Floats out of torch and MKL/OpenBLAS kernels and out of numpy's
SIMD-dispatched transcendental ufuncs (``exp``, ``log``, ``log1p``, ``tanh``, ``sin``, ``power``:
AVX512, AVX2 and baseline code paths that differ in the last bit) depend on the CPU. A digest of
them tests the CPU, not the code: the PPO parameters of the same run differ by up to 2e-7
between torch's AVX2 and default kernels (``ATEN_CPU_CAPABILITY=default``) or MKL's code paths
(``MKL_CBWR=COMPATIBLE``) on one machine.

What is exact. The evaluation rows and the vector env's discrete arrays are integers (steps,
search times, declared cells, counts, masks) and floats made of them by ``+ - * / sqrt`` in a
fixed order (``obs_mean``, ``obs_std``, ``fdr``, ``cost_per_uav_step``, ``g``, ``psi``), which
IEEE 754 rounds the same on every CPU; numba compiles the kernels with ``fastmath=False`` (no
reassociation, no contraction into FMA), and numpy's sums are pairwise in a fixed order. The
integers themselves come from decisions on float beliefs: declarations compare log-odds with
``theta_plus`` less ``DECLARE_TOL = 1e-9``, and the settings below are chosen so that no belief
is *mathematically* on a planner's threshold (a sum of log-likelihood ratios that cancels
exactly would be decided by the last bit of ``log``). ``tests/test_golden.py`` checks that the
goldens hold when every result of numpy's transcendental ufuncs moves by one ULP.

Re-record only for a change that is meant to move numbers, and say so in the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import math
import platform
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from baselines.evaluation.io import atomic_write, jsonable  # noqa: E402

GOLDEN = Path(__file__).with_name("golden.json")
SEEDS = 3

SEARCH_SETTINGS: dict[str, dict[str, Any]] = {
    # chapter 5: unlimited range, all at the ground station (the fast paths)
    "ch5": {"n_uavs": 3, "start": "ground_station", "max_cycles": 400},
    # limited lossy range, a 7 x 6 grid, heterogeneous sensors, both topologies. No sum of the
    # sensors' log-likelihood ratios over non-negative counts is exactly 0 (the primes 17, 19
    # and 7 occur in one ratio each; 3 and 2 in the rest do not cancel), so no belief sits on
    # the candidates' threshold P = 0.5 (CDI, DDI, DCI). With (0.8, 0.1) beside (0.9, 0.2),
    # log(0.9/0.2) + log(0.2/0.9) = 0: one detection by the first UAV and a miss by the second
    # gave P = 0.5 - 1e-16 and DCI's route hung on the last bit of np.log.
    "lossy": {
        "grid_shape": (7, 6),
        "n_uavs": 3,
        "n_targets": 2,
        "start": "ground_station",
        "comm_range": 3.0,
        "packet_loss": 0.2,
        "sensors": [(0.9, 0.2), (0.85, 0.1), (0.95, 0.3)],
        "max_cycles": 300,
    },
}
SEARCH_ALGOS = ("random", "US", "CS", "CCT", "CDI", "DDI", "DCI", "DCS")
SWEEP_MERGES: dict[str, dict[str, Any]] = {
    name: {"grid_shape": (8, 9), "n_uavs": 4, "start": "random", "comm_range": 2.5,
           "max_cycles": 400, **kw}
    for name, kw in {
        "none": {"merge": "none"},
        "bu": {"merge": "bu"},
        # Eq. 4.4 as printed (avg_unvisited="literal") and the option "ignore": at r = 2.5 the
        # two gave the same rows on these seeds, at r = 4 they differ
        "avg": {"merge": "avg", "comm_range": 4.0},
        "avg_ignore": {"merge": "avg", "avg_unvisited": "ignore", "comm_range": 4.0},
        "avg_unlimited": {"merge": "avg", "comm_range": math.inf},
        "avg_outdated": {"merge": "avg", "merge_receivers": "outdated"},
        "wiog": {"merge": "wiog", "relay": "connected"},
        "wiog_ignore": {"merge": "wiog", "avg_unvisited": "ignore"},
        # from one cell: simultaneous observations, not fused
        "bu_lowest_index": {"merge": "bu", "merge_simultaneous": "lowest_index",
                            "start": "ground_station"},
        "wiog_outdated": {"merge": "wiog", "merge_receivers": "outdated", "packet_loss": 0.3},
        "sdm": {"merge": "sdm", "relay": "connected"},
    }.items()
}  # fmt: skip
OBSERVATION_SETTINGS: dict[str, dict[str, Any]] = {
    "default": {"max_cycles": 120},
    "limited": {
        "n_uavs": 2,
        "n_targets": 5,
        "depth": 4,
        "comm_range": 1500.0,
        "p_detect": 0.8,
        "false_alarm_rate": 0.05,
        "max_cycles": 120,
    },
}
OBSERVATION_ALGOS = ("quadtree-greedy", "quadtree-greedy-marginal", "static-root", "random")

VECTOR_ATOL = 1e-5
"""Tolerance of the vector env's float sums. The arrays are float32 in [0, 1] (or returns of a
few units) made from float64 beliefs: a last-bit change of a float64 value changes the float32
value rarely, and then by one float32 ULP (6e-8); 1e-5 allows some 100 such flips in one array,
while a real change (a belief off by 1e-4, a UAV in another cell) moves a sum by far more."""

PARAM_ATOL = 1e-5
PARAM_RTOL = 1e-5
"""Tolerance of the PPO parameter summaries: ``|now - golden| <= PARAM_ATOL + PARAM_RTOL *
|golden|``. On one machine, torch's default vs AVX2 kernels (``ATEN_CPU_CAPABILITY``), MKL's
compatible vs native code paths (``MKL_CBWR``) and one thread vs two move parameters by at
most 2e-7 after the run's eight Adam steps, 50 times less. A real change is far outside: each
Adam step moves a parameter by about the learning rate (3e-4), and a learning rate 1% (5%)
smaller moves the summaries by up to 9e-5 (4.5e-4), another seed by 7e-3."""

RETURN_ATOL = 1e-9
"""Tolerance of the training evaluation's mean return: a sum of some hundred float64 rewards,
whose shaping terms use ``np.log`` (last-bit noise of 1e-16 each)."""

SAMPLES_PER_TENSOR = 8


def versions() -> dict[str, Any]:
    """The versions and the machine that produce the goldens (informative, never compared)."""
    out: dict[str, Any] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": _cpu_name(),
    }
    for name in ("numpy", "numba", "torch", "stable_baselines3", "gymnasium", "pettingzoo"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    try:
        from numpy._core._multiarray_umath import __cpu_features__

        out["numpy_simd"] = " ".join(k for k in ("AVX2", "FMA3", "AVX512F", "AVX512_SKX")
                                     if __cpu_features__.get(k))  # fmt: skip
    except ImportError:
        pass
    if out["torch"] is not None:
        import torch

        out["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    return out


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


# ------------------------------------------------------------------ evaluation rows


def evaluation_rows() -> dict[str, Any]:
    from baselines.evaluate import Setting, run_episodes

    settings: dict[str, Any] = {}
    for name, kw in SEARCH_SETTINGS.items():
        for algo in SEARCH_ALGOS:
            settings[f"search/{name}/{algo}"] = Setting(algo, kw)
    for name, kw in SWEEP_MERGES.items():
        settings[f"search/sweep/{name}"] = Setting("sweep", kw)
    for name, kw in OBSERVATION_SETTINGS.items():
        for algo in OBSERVATION_ALGOS:
            settings[f"observation/{name}/{algo}"] = Setting(algo, kw, env="observation")
    rows = run_episodes(list(settings.values()), SEEDS, seed=11, jobs=1)
    return {key: jsonable(group) for key, group in zip(settings, rows, strict=True)}


def compare_evaluation(golden: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """Exact: integer outcomes and floats made of them by correctly rounded operations."""
    bad = []
    if golden.keys() != now.keys():
        bad.append(f"evaluation: settings {sorted(set(golden) ^ set(now))} in one of the two")
    for key in golden.keys() & now.keys():
        for i, (want, got) in enumerate(zip(golden[key], now[key], strict=False)):
            diff = {f: (want.get(f), got.get(f)) for f in want.keys() | got.keys()
                    if want.get(f) != got.get(f)}  # fmt: skip
            if diff:
                bad.append(f"evaluation {key} run {i}: (golden, now) {diff}")
        if len(golden[key]) != len(now[key]):
            bad.append(f"evaluation {key}: {len(golden[key])} rows recorded, {len(now[key])} now")
    return sorted(bad)


# ------------------------------------------------------------------ vector trajectories


def digest(*arrays: Any) -> str:
    """SHA-256 of arrays' dtypes, shapes and bytes (for integer and boolean arrays only)."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        if a.dtype.kind not in "biu":
            raise TypeError(f"digest of exact values only, got {a.dtype}")
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def float_summary(a: Any) -> float:
    """A float array's sum with fixed weights per position (uniform in [0.5, 1.5]), correctly
    rounded (``math.fsum`` of correctly rounded products): a changed value changes it by at
    least half the change, a moved one-hot entry or a permutation by the weights' difference.
    It depends only on the array's values, not on the CPU."""
    x = np.asarray(a, dtype=np.float64).ravel()
    return math.fsum(x * np.random.default_rng(x.size).uniform(0.5, 1.5, x.size))


def vector_trajectories() -> dict[str, Any]:
    from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv

    cases = {
        # BU merges: a merged value is a neighbour's or a sum of log-likelihood ratios, so its
        # floats move with the inputs' last bits and no further.
        "search": lambda: SearchVectorEnv(
            16, seed=3, grid_shape=(6, 5), n_uavs=3, comm_range=2.0, packet_loss=0.1,
            merge="bu", max_cycles=40,
        ),
        # WIOG (and AVG) average the *distinct* neighbour values, told apart by float equality:
        # a last-bit change can merge two values or split them, which moves a belief by 1e-2.
        # Compared: the discrete arrays and the finished episodes (the floats are recorded).
        "search_wiog": lambda: SearchVectorEnv(
            16, seed=3, grid_shape=(6, 5), n_uavs=3, comm_range=2.0, packet_loss=0.1,
            merge="wiog", max_cycles=40,
        ),
        "search_unlimited": lambda: SearchVectorEnv(
            16, seed=4, grid_shape=(5, 5), n_uavs=2, start="ground_station", max_cycles=30
        ),
        "observation": lambda: ObservationVectorEnv(
            8, seed=5, n_uavs=2, n_targets=4, comm_range=1200.0, p_detect=0.9, max_cycles=25
        ),
    }  # fmt: skip
    out = {}
    for name, make in cases.items():
        venv = make()
        rng = np.random.default_rng(0)
        obs, infos = venv.reset()
        parts = [("obs", obs), ("action_mask", infos["action_mask"]),
                 ("episode_seed", infos["episode_seed"]), ("state", venv.state())]  # fmt: skip
        finals = []
        for _ in range(60):
            actions = rng.integers(venv.n_actions, size=(venv.n_envs, venv.n_uavs))
            obs, rewards, terminated, truncated, infos = venv.step(actions)
            parts += [("obs", obs), ("rewards", rewards), ("terminated", terminated),
                      ("truncated", truncated), ("action_mask", infos["action_mask"]),
                      ("state", venv.state())]  # fmt: skip
            if "done_slots" in infos:
                parts += [("done_slots", infos["done_slots"]),
                          ("final_observation", infos["final_observation"]),
                          ("final_return", infos["final_return"])]  # fmt: skip
                finals += jsonable(infos["final_info"])
        exact = [a for _, a in parts if np.asarray(a).dtype.kind in "biu"]
        floats: dict[str, list[float]] = {}
        for n, a in parts:
            if np.asarray(a).dtype.kind == "f":
                floats.setdefault(n, []).append(float_summary(a))
        out[name] = {"digest": digest(*exact), "floats": floats, "final_info": finals}
    return out


FLOATS_NOT_COMPARED = {"search_wiog"}
"""Vector cases whose float arrays are not portable (see ``vector_trajectories``)."""


def compare_vector(golden: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """Discrete arrays and finished episodes exactly, float sums within :data:`VECTOR_ATOL`."""
    bad = []
    if golden.keys() != now.keys():
        bad.append(f"vector: cases {sorted(golden)} recorded, {sorted(now)} now")
    for name in golden.keys() & now.keys():
        want, got = golden[name], now[name]
        if want["digest"] != got["digest"]:
            bad.append(f"vector {name}: the integer and boolean arrays differ")
        if want["final_info"] != got["final_info"]:
            bad.append(f"vector {name}: the finished episodes differ")
        if name in FLOATS_NOT_COMPARED:
            continue
        for kind in want["floats"].keys() | got["floats"].keys():
            w, g = want["floats"].get(kind, []), got["floats"].get(kind, [])
            if len(w) != len(g):
                bad.append(f"vector {name}: {len(w)} {kind} arrays recorded, {len(g)} now")
                continue
            off = np.flatnonzero(np.abs(np.subtract(g, w)) > VECTOR_ATOL)
            if off.size:
                i = int(off[0])
                bad.append(
                    f"vector {name}: {off.size} {kind} arrays differ by more than {VECTOR_ATOL},"
                    f" the first (number {i}) {w[i]} recorded, {g[i]} now"
                )
    return sorted(bad)


# ------------------------------------------------------------------ training


def parameter_summary(params: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per tensor: shape, L2 norm, mean and :data:`SAMPLES_PER_TENSOR` values at fixed
    positions (evenly spaced over the flattened tensor), in float64 (``math.fsum`` sums)."""
    out = {}
    for name, p in params.items():
        x = np.asarray(p, dtype=np.float64).ravel()
        at = np.unique(np.linspace(0, x.size - 1, min(SAMPLES_PER_TENSOR, x.size)).astype(int))
        out[name] = {
            "shape": list(np.shape(p)),
            "norm": math.sqrt(math.fsum(x * x)),
            "mean": math.fsum(x) / max(x.size, 1),
            "sample": x[at].tolist(),
        }
    return out


def compare_parameters(golden: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """:func:`parameter_summary` of two runs: names and shapes equal, numbers within
    :data:`PARAM_ATOL` + :data:`PARAM_RTOL` ``* |golden|``."""
    if sorted(golden) != sorted(now):
        return [f"parameters: tensors {sorted(golden)} recorded, {sorted(now)} now"]
    bad = []
    for name, want in golden.items():
        got = now[name]
        if want["shape"] != got["shape"]:
            bad.append(f"parameters {name}: shape {want['shape']} recorded, {got['shape']} now")
            continue
        w = np.array([want["norm"], want["mean"], *want["sample"]])
        g = np.array([got["norm"], got["mean"], *got["sample"]])
        excess = np.abs(g - w) - (PARAM_ATOL + PARAM_RTOL * np.abs(w))
        if np.any(excess > 0):
            worst = np.abs(g - w).max()
            bad.append(f"parameters {name}: [norm, mean, sample] differ by up to {worst:.3g}, "
                       f"more than {PARAM_ATOL} + {PARAM_RTOL} |golden|")  # fmt: skip
    return bad


def training_run() -> dict[str, Any]:
    from training.train import Args, main

    with tempfile.TemporaryDirectory() as tmp:
        args = Args(
            env="search",
            total_timesteps=256,
            seed=0,
            n_envs=4,
            out=tmp,
            env_kwargs={"grid_shape": (5, 5), "n_uavs": 2, "start": "ground_station"},
            algo_kwargs={"n_steps": 32, "batch_size": 64, "n_epochs": 2},
            policy_kwargs={"net_arch": [32]},
            obs_features="ego",
            shaping={"entropy": 1.0, "confirm": 0.5},
            eval_freq=0,
            eval_episodes=4,
            progress_bar=False,
            tensorboard=False,
        )
        result = main(args)
        from stable_baselines3 import PPO

        model = PPO.load(Path(tmp) / "model.zip", device="cpu")
        params = {n: p.detach().numpy() for n, p in model.policy.named_parameters()}
    final = {k: v for k, v in result["final_eval"].items() if k != "wall_seconds"}
    return {"parameters": parameter_summary(params), "final_eval": jsonable(final)}


def compare_training(golden: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The evaluation's counts and rates exactly, its mean return within :data:`RETURN_ATOL`
    (the only sum of CPU-dependent floats in it), the parameters by :func:`compare_parameters`."""
    bad = compare_parameters(golden["parameters"], now["parameters"])
    want, got = golden["final_eval"], now["final_eval"]
    if want.keys() != got.keys():
        return [*bad, f"training final_eval: fields {sorted(want)} recorded, {sorted(got)} now"]
    for key in want:
        close = key == "mean_return" and abs(got[key] - want[key]) <= RETURN_ATOL
        if got[key] != want[key] and not close:
            bad.append(f"training final_eval {key}: {want[key]} recorded, {got[key]} now")
    return bad


# ------------------------------------------------------------------ the file

SECTIONS = {
    "evaluation": (evaluation_rows, compare_evaluation),
    "vector": (vector_trajectories, compare_vector),
    "training": (training_run, compare_training),
}


def compare(section: str, golden: dict[str, Any], now: Any) -> list[str]:
    """Mismatches of one section (empty if it holds), followed, if any, by the versions that
    recorded the goldens and those that differ here."""
    bad = SECTIONS[section][1](golden[section], json.loads(json.dumps(now)))
    if bad:
        then, here = golden.get("recorded_with", {}), versions()
        moved = {k: here.get(k) for k in then.keys() | here.keys() if then.get(k) != here.get(k)}
        bad.append(f"recorded with {then}; here {moved or 'the same'}")
    return bad


def record(sections: list[str] | None = None) -> dict[str, Any]:
    """The golden file's content, every section recorded anew, or only ``sections`` (the
    others kept from the current file: a change meant to move the env's numbers need not
    re-record the training run)."""
    if sections is None:
        return {"recorded_with": versions(), **{n: make() for n, (make, _) in SECTIONS.items()}}
    # ``recorded_with`` stays that of the whole recording (the sections recorded here are the
    # same on every CPU, what it describes is the training run's machine)
    data = json.loads(GOLDEN.read_text())
    data.update({name: SECTIONS[name][0]() for name in sections})
    return data


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    parser.add_argument("--sections", nargs="+", choices=list(SECTIONS), default=None,
                        help="record only these sections (default: all)")  # fmt: skip
    args = parser.parse_args()
    if args.check:
        golden = json.loads(GOLDEN.read_text())
        names = args.sections or list(SECTIONS)
        bad = [line for name in names for line in compare(name, golden, SECTIONS[name][0]())]
        print("\n".join(bad) if bad else "holds")
        return 1 if bad else 0
    data = json.loads(json.dumps(record(args.sections)))
    with atomic_write(GOLDEN) as f:
        f.write(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
