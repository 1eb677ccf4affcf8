"""CPU time of the observation env's baselines (Algorithm 6): compiled against numpy reference.

Part 1, per decision: one episode per case is driven by the compiled policy while the
reference (``reference=True``) decides alongside from the same observations (the two take the
same decisions, ``tests/baselines/test_fast_quadtree.py``); each ``act`` call is timed with
``time.process_time`` (CPU time of this process, so other load on the machine counts little),
the order of the two calls alternating from step to step. The ratio is reference / compiled.

Part 2, per episode: CPU time of ``run_episode(algo, env_kwargs, seed, env="observation")``
(env, policy and the runner's bookkeeping) with the compiled and the reference policy,
alternating, the mean over ``--episodes`` seeds.

Part 3 (``--experiments fig6_6,fig6_7 --runs N``): the episodes of chapter-6 experiments (their
settings, seeds 0 .. N-1, as ``python -m baselines.reproduce fig6_6 --runs N``) run by the
runner as before this speed-up (reference policy, a new env per ParallelEnv episode) and as now
(``run_chunk`` of the setting's episodes: the compiled policy, 16 episodes on one batched core,
:func:`baselines.evaluation.runner.run_observation_batch`), the two alternating setting by
setting; the total CPU time of each and the rows compared.

The first compiled decision of the process (numba loads its cache, or compiles on a fresh
checkout) is printed separately and left out of both parts.

Run from the repository root::

    python -m benchmarks.bench_observation_policies           # about a minute
    python -m benchmarks.bench_observation_policies --quick   # 200 steps, 2 episodes
    python -m benchmarks.bench_observation_policies --quick --experiments fig6_6 --runs 5
"""

from __future__ import annotations

import time
from typing import Any

from baselines import make_policy
from baselines.evaluation import runner
from baselines.evaluation.runner import run_episode
from benchmarks import common
from uavsurv_envs import observation_v0
from uavsurv_envs.scenarios import get

NAMES = ("quadtree-greedy", "quadtree-greedy-marginal")
# (label, env overrides of the chapter-6 preset): section 6.3, the largest team of Fig. 6.6,
# the deepest tree of Fig. 6.7.
CASES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("A=3 B=8 eps=5", {}),
    ("A=5 B=40 eps=5", {"n_uavs": 5, "n_targets": 40}),
    ("A=10 B=100 eps=5", {"n_uavs": 10, "n_targets": 100}),
    ("A=3 B=8 eps=7", {"depth": 7}),
)


def first_decision(name: str) -> float:
    """Seconds of the first compiled ``act`` of the process (cache load or compilation)."""
    env = observation_v0.parallel_env(scenario="ch6", max_cycles=2)
    obs, infos = env.reset(seed=0)
    policy = make_policy(name)
    policy.reset(env, seed=0)
    start = time.perf_counter()
    policy.act(obs, infos)
    return time.perf_counter() - start


def per_decision(name: str, env_kwargs: dict[str, Any], seed: int) -> tuple[float, float]:
    """Mean CPU seconds per ``act`` of the compiled and the reference policy on one episode."""
    fast, ref = make_policy(name), make_policy(name, reference=True)
    env = observation_v0.parallel_env(**env_kwargs)
    obs, infos = env.reset(seed=seed)
    fast.reset(env, seed=seed)
    ref.reset(env, seed=seed)
    spent = {"fast": 0.0, "ref": 0.0}
    steps = 0
    while env.agents:
        order = (("fast", fast), ("ref", ref)) if steps % 2 else (("ref", ref), ("fast", fast))
        for key, policy in order:
            start = time.process_time()
            actions = policy.act(obs, infos)
            spent[key] += time.process_time() - start
        obs, _, _, _, infos = env.step(actions)
        steps += 1
    return spent["fast"] / steps, spent["ref"] / steps


def per_episode(name: str, env_kwargs: dict[str, Any], episodes: int) -> tuple[float, float]:
    """Mean CPU seconds of one ``run_episode`` with the compiled and the reference policy."""
    spent = {False: 0.0, True: 0.0}
    for seed in range(episodes):
        for reference in (seed % 2 == 0, seed % 2 == 1):
            start = time.process_time()
            run_episode(
                name, env_kwargs, seed, env="observation", policy_kwargs={"reference": reference}
            )
            spent[reference] += time.process_time() - start
    return spent[False] / episodes, spent[True] / episodes


def experiment(name: str, runs: int) -> tuple[float, float, bool]:
    """CPU seconds of a chapter-6 experiment's episodes the old way and the new way; whether
    the rows agree."""
    from baselines.reproduction.ch6 import EXPERIMENTS

    exp = EXPERIMENTS[name]
    spent = {True: 0.0, False: 0.0}
    same = True
    for i, (_, setting) in enumerate(exp.points(exp.sweep, exp.env)):
        rows = {}
        for reference in (i % 2 == 0, i % 2 == 1):
            start = time.process_time()
            if reference:
                rows[True] = []
                for seed in range(runs):
                    runner._OBSERVATION_ENVS.clear()  # a new env per episode, as before
                    rows[True].append(
                        run_episode(
                            setting.algo,
                            setting.env_kwargs,
                            seed,
                            env="observation",
                            policy_kwargs={**setting.policy_kwargs, "reference": True},
                            record=setting.record,
                        )
                    )
            else:  # as the reproduction runs them (one chunk of the setting's episodes)
                done = runner.run_chunk([(0, seed, setting, seed) for seed in range(runs)])
                hidden = {"run", *setting.tags}
                rows[False] = [
                    {k: v for k, v in row.items() if k not in hidden} for *_, row, _ in done
                ]
            spent[reference] += time.process_time() - start
        same = same and rows[True] == rows[False]
    return spent[False], spent[True], same


def main(argv: list[str] | None = None) -> None:
    parser = common.parser(__doc__, quick="200 steps, 2 episodes", seed=True)
    parser.add_argument("--steps", type=int, default=1000, help="E of part 1 (1000 = thesis)")
    parser.add_argument("--episodes", type=int, default=4, help="episodes per policy, part 2")
    parser.add_argument("--experiments", default="", help="part 3: chapter-6 experiments")
    parser.add_argument("--runs", type=int, default=5, help="part 3: runs per setting")
    args = parser.parse_args(argv)
    steps = 200 if args.quick else args.steps
    episodes = 2 if args.quick else args.episodes
    ch6 = get("ch6")

    for name in NAMES:
        print(f"{name}: first compiled decision of the process {first_decision(name):.2f} s")
    print()
    print(f"Per decision (CPU µs, mean over E = {steps} steps, same observations)")
    print(f"{'policy':<26} {'case':<18} {'compiled':>9} {'reference':>10} {'ratio':>7}")
    for name in NAMES:
        for label, over in CASES:
            env_kwargs = {**ch6, **over, "max_cycles": steps}
            fast, ref = per_decision(name, env_kwargs, args.seed)
            print(f"{name:<26} {label:<18} {fast * 1e6:9.1f} {ref * 1e6:10.1f} {ref / fast:6.1f}x")
    print()
    print(f"Per episode of run_episode (CPU ms, E = 1000, mean over {episodes} seeds)")
    print(f"{'policy':<26} {'case':<18} {'compiled':>9} {'reference':>10} {'ratio':>7}")
    for name in NAMES:
        label, over = CASES[1]
        fast, ref = per_episode(name, {**ch6, **over}, episodes)
        print(f"{name:<26} {label:<18} {fast * 1e3:9.1f} {ref * 1e3:10.1f} {ref / fast:6.1f}x")
    names = [name for name in args.experiments.split(",") if name]
    if names:
        print()
        print(f"Chapter-6 experiments, {args.runs} runs per setting: CPU s of the episodes")
        print(f"{'experiment':<10} {'before':>8} {'now':>8} {'ratio':>7}  rows identical")
    for name in names:
        fast, ref, same = experiment(name, args.runs)
        print(f"{name:<10} {ref:8.1f} {fast:8.1f} {ref / fast:6.1f}x  {same}")
    if names:
        print("(before: reference policy, a ParallelEnv per episode; now: run_chunk, batched)")


if __name__ == "__main__":
    main()
