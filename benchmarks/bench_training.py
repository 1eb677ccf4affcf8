"""End-to-end training throughput: the batched TorchRL trainer (MAPPO, training/batched_ppo.py)
against stable-baselines3's PPO on the same env and the same network size.

    python -m benchmarks.bench_training --seconds 60

Both train for ``--seconds`` of wall time (collection and updates, no evaluation) on the search
env of ``training/configs/search_fast.yaml`` (8x8, A = 2, its ego window and agent index): the
batched trainer with that config (no behaviour cloning), SB3 PPO with
``training/configs/search.yaml``'s PPO settings on the same inputs and hidden layers. They take
turns in ``--rounds`` rounds (the batched trainer first in odd rounds, SB3 in even ones), each
continuing its own training, so that a change of the machine's load hits both; the ratio of
the last line is the median of the rounds' ratios, its two rates the totals'. Printed:
per-phase rates (collection, updates, the env's share), then the learner-FLOPs bound of the
batched trainer's networks on synthetic batches (forward rate at the rollout's batch, update
rate at its minibatch, and the end-to-end rate the two imply for ``num_epochs`` passes), how
close the trainer comes to it, and as the last line::

    agent-steps/s batched X sb3 Y ratio Z
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from benchmarks import common

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "training" / "configs"


def batched_args(n_envs: int | None, threads: int) -> Any:
    from training.train import load_args

    overrides: dict[str, Any] = {"out": "/nonexistent-bench-run", "torch_threads": threads,
                                 "tensorboard": False}  # fmt: skip
    if n_envs is not None:
        overrides["n_envs"] = n_envs
    sets = ["imitation.expert=null"]
    if n_envs is not None:  # 32 steps per slot, as the config; a minibatch at most the batch
        minibatch = load_args(CONFIGS / "search_fast.yaml", [], out="/nonexistent-bench-run")
        size = min(int(minibatch.algo_kwargs["minibatch_size"]), n_envs * 32)
        sets += [f"algo_kwargs.frames_per_batch={n_envs * 32}",
                 f"algo_kwargs.minibatch_size={size}"]  # fmt: skip
    return load_args(CONFIGS / "search_fast.yaml", sets, **overrides)


class BatchedRun:
    """The batched MAPPO of search_fast.yaml, trained in rounds (:meth:`run`); per-phase times
    and agent-steps summed over the rounds."""

    def __init__(self, n_envs: int | None, threads: int) -> None:
        import torch

        from training.batched_ppo import Trainer, _run_cfg

        torch.set_num_threads(threads)
        self.trainer = Trainer(_run_cfg(batched_args(n_envs, threads)))
        self.trainer.rollout()  # warm-up (numba, allocations) outside the timed part
        self.trainer.update(self.trainer.batch(), 0.0)
        self.trainer.agent_steps = 0
        self.totals = {"agent_steps": 0, "wall": 0.0, "collect": 0.0, "update": 0.0, "env": 0.0}

    def run(self, seconds: float) -> float:
        """Train for ``seconds`` (whole iterations); the round's agent-steps/s."""
        trainer, totals = self.trainer, self.totals
        steps0, env0 = trainer.agent_steps, trainer.env.step_seconds
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            t0 = time.perf_counter()
            trainer.rollout()
            data = trainer.batch()
            t1 = time.perf_counter()
            trainer.update(data, 0.0)
            totals["collect"] += t1 - t0
            totals["update"] += time.perf_counter() - t1
        wall = time.perf_counter() - start
        steps = trainer.agent_steps - steps0
        totals["agent_steps"] += steps
        totals["wall"] += wall
        totals["env"] += trainer.env.step_seconds - env0
        return steps / wall


class SB3Run:
    """SB3 PPO (search.yaml's settings, search_fast's inputs and layers), trained in rounds
    (:meth:`run`, ``learn`` continuing the same model); times summed over the rounds."""

    def __init__(self, threads: int, net_arch: list[int]) -> None:
        import torch
        from stable_baselines3 import PPO

        from training.train import load_args, make_train_env

        torch.set_num_threads(threads)
        fast = batched_args(None, threads)
        args = load_args(CONFIGS / "search.yaml", [], algo="ppo", out="/nonexistent-bench-run",
                         obs_features=fast.obs_features, ego_window=fast.ego_window,
                         agent_id=fast.agent_id, env_kwargs=dict(fast.env_kwargs),
                         shaping=dict(fast.shaping), policy_kwargs={"net_arch": list(net_arch)},
                         torch_threads=threads)  # fmt: skip
        self.env = make_train_env(args)
        net = {"net_arch": list(net_arch)}
        self.model = PPO("MlpPolicy", self.env, seed=0, device="cpu", verbose=0,
                         policy_kwargs=net, **args.algo_kwargs)  # fmt: skip
        self.model.learn(total_timesteps=self.env.num_envs * self.model.n_steps,
                         progress_bar=False)  # warm-up  # fmt: skip
        self.totals = {"agent_steps": 0, "wall": 0.0, "collect": 0.0, "update": 0.0, "env": 0.0}

    def run(self, seconds: float) -> float:
        """Train for ``seconds``; the round's agent-steps/s."""
        from stable_baselines3.common.callbacks import BaseCallback

        class Clock(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.collect = self.t0 = self.start = 0.0

            def _on_training_start(self) -> None:
                self.start = time.perf_counter()

            def _on_rollout_start(self) -> None:
                self.t0 = time.perf_counter()

            def _on_rollout_end(self) -> None:
                self.collect += time.perf_counter() - self.t0

            def _on_step(self) -> bool:
                return time.perf_counter() - self.start < seconds

        clock, totals = Clock(), self.totals
        steps0, env0 = self.model.num_timesteps, self.env.env_seconds
        start = time.perf_counter()
        self.model.learn(total_timesteps=10**12, callback=clock, reset_num_timesteps=False,
                         progress_bar=False)  # fmt: skip
        wall = time.perf_counter() - start
        steps = self.model.num_timesteps - steps0
        totals["agent_steps"] += steps
        totals["wall"] += wall
        totals["collect"] += clock.collect
        totals["update"] += wall - clock.collect
        totals["env"] += self.env.env_seconds - env0
        return steps / wall


def learner_bound(trainer: Any, seconds: float) -> dict[str, float]:
    """Forward and update rates of the trainer's networks on synthetic batches, and the
    end-to-end PPO rate they imply (agent-steps/s): per agent-step, one forward of the actor
    and the critic in the rollout and ``num_epochs`` minibatch updates."""
    import torch

    from training.batched_policy import masked_actions

    n, a, d = trainer.n, trainer.a, trainer.dims["actor_dim"]
    x = torch.rand(n, a, d)
    masks = torch.ones(n, a, trainer.env.n_actions, dtype=torch.bool)
    critic_in = torch.rand(n, trainer.dims["critic_dim"]) if trainer.central else x
    gen = torch.Generator().manual_seed(0)
    calls, start = 0, time.perf_counter()
    with torch.no_grad():
        while time.perf_counter() - start < seconds / 2 or calls < 3:
            masked_actions(trainer.actor(x), masks, False, gen)
            trainer.critic(critic_in)
            calls += 1
    forward = calls * n * a / (time.perf_counter() - start)
    data = trainer.batch()  # the buffers' last rollout: real shapes, values irrelevant here
    flat = data.exclude("next").reshape(-1)
    size = trainer.ppo["minibatch_size"]
    mb = flat[:size]
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds / 2 or calls < 3:
        out = trainer.loss(mb)
        total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        trainer.optimizer.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(trainer.params, trainer.ppo["clip_grad_val"])
        trainer.optimizer.step()
        calls += 1
    update = calls * size * a / (time.perf_counter() - start)
    epochs = trainer.ppo["num_epochs"]
    bound = 1.0 / (1.0 / forward + epochs / update)
    return {"forward": forward, "update": update, "bound": bound}


def _phases(name: str, r: dict[str, float]) -> None:
    steps, wall = r["agent_steps"], r["wall"]
    print(f"{name}: {steps:,} agent-steps in {wall:.1f} s = {steps / wall:,.0f} agent-steps/s; "
          f"collection {r['collect']:.1f} s ({steps / max(r['collect'], 1e-9):,.0f} agent-steps/s, "
          f"env step {r['env']:.1f} s), updates {r['update']:.1f} s "
          f"({100 * r['update'] / wall:.0f} % of the time)")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = common.parser(__doc__, prog="python -m benchmarks.bench_training")
    parser.add_argument("--seconds", type=float, default=30.0, help="training time of each")
    parser.add_argument("--rounds", type=int, default=4,
                        help="alternating rounds of seconds / rounds each (default 4)")  # fmt: skip
    parser.add_argument("--n-envs", type=int, default=None,
                        help="batched episodes (default: search_fast.yaml's)")  # fmt: skip
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads of both (default: search_fast.yaml's)")  # fmt: skip
    parser.add_argument(
        "--bound-seconds",
        type=float,
        default=None,
        help="time of the synthetic learner measurement (default: seconds / 4)",
    )
    args = parser.parse_args(argv)
    if args.threads is None:
        from training.train import load_args

        args.threads = load_args(CONFIGS / "search_fast.yaml", [], out="/nonexistent").torch_threads
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    batched = BatchedRun(args.n_envs, args.threads)
    trainer = batched.trainer
    net = trainer.net["pi"]
    print(f"network: actor {trainer.dims['actor_dim']}-{'-'.join(map(str, net))}-"
          f"{trainer.dims['n_actions']}, critic {trainer.dims['critic_dim']}-"
          f"{'-'.join(map(str, trainer.net['vf']))}-1 ({trainer.algo}); {trainer.n} episodes x "
          f"{trainer.steps} steps, {trainer.ppo['num_epochs']} epochs of minibatches of "
          f"{trainer.ppo['minibatch_size']} frames; torch threads {args.threads}")  # fmt: skip
    sb3 = SB3Run(args.threads, list(net))
    print(f"sb3 PPO: inputs {sb3.env.observation_space.shape[0]}, MlpPolicy "
          f"{'-'.join(map(str, net))} for pi and vf, {sb3.env.num_envs} rows x "
          f"{sb3.model.n_steps} steps, {sb3.model.n_epochs} epochs of minibatches of "
          f"{sb3.model.batch_size}")  # fmt: skip
    # Alternating rounds (batched first in even rounds, SB3 first in odd ones): a change of the
    # machine's load hits both trainers, and the ratio is the median of the rounds' ratios.
    chunk = args.seconds / args.rounds
    ratios = []
    for k in range(args.rounds):
        if k % 2 == 0:
            rb, rs = batched.run(chunk), sb3.run(chunk)
        else:
            rs, rb = sb3.run(chunk), batched.run(chunk)
        ratios.append(rb / rs if rs > 0 else float("inf"))
        print(f"round {k + 1}: batched {rb:,.0f} sb3 {rs:,.0f} agent-steps/s, "
              f"ratio {ratios[-1]:.2f}")  # fmt: skip
    _phases("batched", batched.totals)
    bound = learner_bound(trainer, args.bound_seconds or max(args.seconds / 4, 1.0))
    rate = batched.totals["agent_steps"] / batched.totals["wall"]
    print(f"learner bound (synthetic batches): forward {bound['forward']:,.0f} agent-steps/s, "
          f"update {bound['update']:,.0f} agent-steps/s per epoch -> PPO end to end at most "
          f"{bound['bound']:,.0f} agent-steps/s; the trainer reaches "
          f"{100 * rate / bound['bound']:.0f} % of it")  # fmt: skip
    trainer.env.close()
    _phases("sb3 PPO", sb3.totals)
    sb3_rate = sb3.totals["agent_steps"] / sb3.totals["wall"]
    ratio = statistics.median(ratios)
    print(f"agent-steps/s batched {rate:.0f} sb3 {sb3_rate:.0f} ratio {ratio:.2f}")


if __name__ == "__main__":
    main()
