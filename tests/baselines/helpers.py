"""Helpers shared by the baselines' tests."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from baselines import make_policy
from uavsurv_envs import search_v0


def policy_lockstep(
    env_module: Any,
    name: str,
    seed: int,
    policy_kwargs: Mapping[str, Any] | None,
    env_kwargs: Mapping[str, Any],
    *,
    rng: Callable[[Any], Any],
    options: Mapping[str, Any] | None = None,
    check: Callable[[Any, Any], None] | None = None,
) -> int:
    """One episode of ``env_module.parallel_env`` driven by policy ``name``'s fast path, its
    reference (``reference=True``) deciding alongside from the same observations: every step's
    actions and the state of each policy's generator (``rng(policy)``) must agree, and
    ``check(fast, ref)`` holds if given. Returns the number of steps."""
    fast = make_policy(name, **(policy_kwargs or {}))
    ref = make_policy(name, reference=True, **(policy_kwargs or {}))
    env = env_module.parallel_env(**fast.env_kwargs(env_kwargs))
    obs, infos = env.reset(seed=seed, options=options)
    fast.reset(env, seed=seed + 1)
    ref.reset(env, seed=seed + 1)
    steps = 0
    while env.agents:
        actions = fast.act(obs, infos)
        assert actions == ref.act(obs, infos), (name, steps)
        assert rng(fast).bit_generator.state == rng(ref).bit_generator.state, (name, steps)
        if check is not None:
            check(fast, ref)
        obs, _, _, _, infos = env.step(actions)
        steps += 1
    return steps


def parallel_env(**kwargs):
    """The search env with Python-value infos (cells as tuples, neighbours by name, the episode
    statistics in the last infos), which these tests read; the policies' decisions under the
    default array infos are the same (test_search_policies.py:
    test_policies_decide_alike_under_both_info_formats)."""
    return search_v0.parallel_env(**{"info_format": "python", **kwargs})


def run_episode(name, seed=0, policy_kwargs=None, record=False, **env_kwargs):
    """One episode; returns (policy, env, last infos, trace of (infos, actions) per step)."""
    policy = make_policy(name, **(policy_kwargs or {}))
    env = parallel_env(**policy.env_kwargs(env_kwargs))
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    trace = []
    while env.agents:
        actions = policy.act(observations, infos)
        assert set(actions) == set(env.agents)
        for agent, action in actions.items():
            assert infos[agent]["action_mask"][action] == 1, (agent, action)
        before = {a: env.belief(a) for a in env.agents} if record else None
        observations, _, _, _, infos = env.step(actions)
        if record:
            trace.append((before, actions, infos))
    return policy, env, infos, trace


def episode_info(infos):
    """The episode statistics in the last infos of an episode (``info_format="python"``)."""
    return next(iter(infos.values()))["episode"]
