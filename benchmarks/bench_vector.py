"""Agent-steps per second of the batched vector envs against the ParallelEnv in a Python loop.

For each environment (search: 8x8, A = 2, B = 1, unlimited range, BU; observation: ε = 4,
A = 2, B = 6), the ParallelEnv is stepped with dict actions in a Python loop (reset when an
episode ends), and :mod:`uavsurv_envs.vector` with 1, 64 and 1,024 episodes per batch (with
auto-reset, observations, infos and action masks, as training sees them); optionally also the
SB3 parameter-sharing view (``--sb3``). Actions are uniformly random; agent-steps = episode
steps x A.

The peer (``--vmas``, on by default when VMAS is installed: ``pip install -e ".[bench]"``):
VMAS 1.5.2 ``simple_spread`` (N = 3, 1,024 envs, torch CPU, discrete actions, ``max_steps=100``
with a reset of the finished envs), measured in alternating bursts with the search vector env of
1,024 episodes (observations and masks as training sees them, auto-reset), so that both see the
same stretch of the machine's load; the ratio of their agent-steps/s is printed.

    python benchmarks/bench_vector.py                  # ~1 minute
    python benchmarks/bench_vector.py --seconds 1      # quicker, noisier
    python benchmarks/bench_vector.py --sb3            # also the SB3 VecEnv view
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks import common
from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs.vector import make_vector_env, to_sb3

SCENARIOS = {
    "search": (
        search_v0,
        {"grid_shape": (8, 8), "n_uavs": 2, "n_targets": 1, "merge": "bu"},
        5,
    ),
    "observation": (observation_v0, {"depth": 4, "n_uavs": 2, "n_targets": 6, "alpha": 0.5}, 14),
}
BATCHES = (1, 64, 1024)


def bench_parallel(module, kwargs: dict, n_actions: int, seconds: float) -> float:
    """Agent-steps/s of the ParallelEnv stepped in a Python loop."""
    env = module.parallel_env(**kwargs)
    env.reset(seed=0)
    agents = env.possible_agents
    actions = np.random.default_rng(0).integers(0, n_actions, size=(4096, len(agents))).tolist()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for k in range(64):
            row = actions[(steps + k) % 4096]
            env.step({a: row[i] for i, a in enumerate(agents)})
            if not env.agents:
                env.reset()
        steps += 64
    return steps * len(agents) / (time.perf_counter() - start)


def bench_vector(env: str, kwargs: dict, n_actions: int, n_envs: int, seconds: float) -> float:
    """Agent-steps/s of the vector env with ``n_envs`` episodes."""
    venv = make_vector_env(env, n_envs, 0, **kwargs)
    venv.reset()
    a = venv.n_uavs
    actions = np.random.default_rng(0).integers(0, n_actions, size=(8, n_envs, a))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        venv.step(actions[steps % 8])
        steps += 1
    return steps * n_envs * a / (time.perf_counter() - start)


def bench_sb3(env: str, kwargs: dict, n_actions: int, n_envs: int, seconds: float) -> float:
    """Agent-steps/s through the SB3 ``VecEnv`` view (rows = episodes x A)."""
    sb3 = to_sb3(make_vector_env(env, n_envs, 0, **kwargs), agent_id=True)
    sb3.reset()
    actions = np.random.default_rng(0).integers(0, n_actions, size=(8, sb3.num_envs))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sb3.step(actions[steps % 8])
        steps += 1
    return steps * sb3.num_envs / (time.perf_counter() - start)


class _Bursts:
    """Steps ``step()`` for about a given time, returning ``(agent-steps, elapsed)``."""

    def __init__(self, step, agents_per_step: int) -> None:
        self.step, self.agents = step, agents_per_step
        self.step()

    def run(self, seconds: float) -> tuple[float, float]:
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            self.step()
            steps += 1
        return steps * self.agents, time.perf_counter() - start


def search_bursts(n_envs: int = 1024) -> _Bursts:
    _, kwargs, n_actions = SCENARIOS["search"]
    venv = make_vector_env("search", n_envs, 0, **kwargs)
    venv.reset()
    actions = np.random.default_rng(0).integers(0, n_actions, size=(8, n_envs, venv.n_uavs))
    k = [0]

    def step() -> None:
        _, _, _, _, infos = venv.step(actions[k[0] % 8])
        infos["action_mask"]  # the masks training reads, built every step
        k[0] += 1

    return _Bursts(step, n_envs * venv.n_uavs)


def vmas_bursts(threads: int, n_envs: int = 1024, n_agents: int = 3) -> _Bursts | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(threads)
    env = vmas.make_env("simple_spread", num_envs=n_envs, device="cpu", continuous_actions=False,
                        n_agents=n_agents, seed=0, max_steps=100)  # fmt: skip
    env.reset()

    def step() -> None:
        actions = [torch.randint(0, 5, (n_envs,)) for _ in range(n_agents)]
        _, _, dones, _ = env.step(actions)
        if bool(dones.all()):
            env.reset()
        elif bool(dones.any()):
            for i in torch.nonzero(dones).flatten().tolist():
                env.reset_at(i)

    return _Bursts(step, n_envs * n_agents)


def versus_vmas(seconds: float, threads: int, rounds: int = 8) -> None:
    peer = vmas_bursts(threads)
    if peer is None:
        print("VMAS not installed (pip install -e '.[bench]'): no peer ratio")
        return
    ours = search_bursts()
    totals = np.zeros((2, 2))
    for _ in range(rounds):
        for k, runner in enumerate((ours, peer)):
            totals[k] += runner.run(seconds / rounds)
    rate, peer_rate = totals[0, 0] / totals[0, 1], totals[1, 0] / totals[1, 1]
    print(f"search vector env 8x8, A = 2, 1,024 episodes: {rate:,.0f} agent-steps/s")
    print(f"VMAS simple_spread N = 3, 1,024 envs, torch CPU, {threads} thread(s): "
          f"{peer_rate:,.0f} agent-steps/s")  # fmt: skip
    print(f"ratio to VMAS: {rate / peer_rate:.2f}x")


def main() -> None:
    parser = common.parser(__doc__, seconds=4.0)
    parser.add_argument("--env", choices=[*SCENARIOS, "all"], default="all")
    parser.add_argument("--sb3", action="store_true", help="also the SB3 VecEnv view")
    parser.add_argument("--no-vmas", action="store_true", help="skip the VMAS comparison")
    parser.add_argument("--torch-threads", type=int, default=1,
                        help="VMAS torch threads (1: as the search env)")  # fmt: skip
    args = parser.parse_args()
    if not args.no_vmas and args.env in ("search", "all"):
        versus_vmas(2 * args.seconds, args.torch_threads)
    envs = list(SCENARIOS) if args.env == "all" else [args.env]
    header = f"{'env':<12} {'runner':<28} {'agent-steps/s':>14} {'x ParallelEnv':>14}"
    print(header)
    print("-" * len(header))
    for env in envs:
        module, kwargs, n_actions = SCENARIOS[env]
        base = bench_parallel(module, kwargs, n_actions, args.seconds)
        print(f"{env:<12} {'ParallelEnv (Python loop)':<28} {base:>14,.0f} {1.0:>14.1f}")
        for n in BATCHES:
            rate = bench_vector(env, kwargs, n_actions, n, args.seconds)
            label = f"vector, {n} episodes"
            print(f"{env:<12} {label:<28} {rate:>14,.0f} {rate / base:>14.1f}")
        if args.sb3:
            for n in BATCHES:
                rate = bench_sb3(env, kwargs, n_actions, n, args.seconds)
                label = f"SB3 view, {n} episodes"
                print(f"{env:<12} {label:<28} {rate:>14,.0f} {rate / base:>14.1f}")


if __name__ == "__main__":
    main()
