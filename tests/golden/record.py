"""Record (or check) the golden outputs that pin the project's numbers.

    python tests/golden/record.py            # rewrite tests/golden/golden.json
    python tests/golden/record.py --check    # compare with it (what tests/test_golden.py does)

The golden file holds what a refactoring must not change: the evaluation rows of every
baseline on a few seeds and settings of both environments, vector-env trajectories (as SHA-256
digests of the exact arrays) and the first updates of a short PPO run under a fixed seed
(digest of the trained parameters). Re-record only for a change that is meant to move
numbers, and say so in the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from baselines.evaluation.io import jsonable  # noqa: E402

GOLDEN = Path(__file__).with_name("golden.json")
SEEDS = 3

SEARCH_SETTINGS: dict[str, dict[str, Any]] = {
    # chapter 5: unlimited range, all at the ground station (the fast paths)
    "ch5": {"n_uavs": 3, "start": "ground_station", "max_cycles": 400},
    # limited lossy range, a 7 x 6 grid, heterogeneous sensors, both topologies
    "lossy": {
        "grid_shape": (7, 6),
        "n_uavs": 3,
        "n_targets": 2,
        "start": "ground_station",
        "comm_range": 3.0,
        "packet_loss": 0.2,
        "sensors": [(0.9, 0.2), (0.8, 0.1), (0.95, 0.3)],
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
        "avg": {"merge": "avg"},
        "avg_literal_outdated": {"merge": "avg", "avg_unvisited": "literal",
                                 "merge_receivers": "outdated"},
        "wiog": {"merge": "wiog", "relay": "connected"},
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


def _digest(*arrays: Any) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def vector_trajectories() -> dict[str, Any]:
    from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv

    cases = {
        "search": lambda: SearchVectorEnv(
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
        parts = [obs, infos["action_mask"], infos["episode_seed"], venv.state()]
        finals = []
        for _ in range(60):
            actions = rng.integers(venv.n_actions, size=(venv.n_envs, venv.n_uavs))
            obs, rewards, terminated, truncated, infos = venv.step(actions)
            parts += [obs, rewards, terminated, truncated, infos["action_mask"], venv.state()]
            if "done_slots" in infos:
                parts += [infos["done_slots"], infos["final_observation"], infos["final_return"]]
                finals += jsonable(infos["final_info"])
        out[name] = {"digest": _digest(*parts), "final_info": finals}
    return out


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
        params = [p.detach().numpy() for p in model.policy.parameters()]
    final = {k: v for k, v in result["final_eval"].items() if k != "wall_seconds"}
    return {"parameters": _digest(*params), "final_eval": jsonable(final)}


def record() -> dict[str, Any]:
    return {
        "evaluation": evaluation_rows(),
        "vector": vector_trajectories(),
        "training": training_run(),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    args = parser.parse_args()
    data = json.loads(json.dumps(record()))
    if args.check:
        golden = json.loads(GOLDEN.read_text())
        bad = [k for k in golden if golden[k] != data.get(k)]
        print("identical" if not bad else f"differs: {bad}")
        return 1 if bad else 0
    GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
