"""Multi-scale observation of moving targets (``uavsurv/observation-v0``).

A team of A UAVs keeps B moving targets under observation over a rectangular region, trading
field of view for resolution by changing altitude (thesis sections 3.2, 3.3.2 and chapter 6).
The UAVs fly at the nodes of a complete quad-tree of ``depth`` levels: the root (depth 1) sees
the whole region at the lowest resolution, each level halves the FOV side and doubles the
resolution (Eq. 6.1, 6.2), the leaves (depth ε) see a ``2**(ε-1)``-th of the side at
resolution 1.

=====================  =========================================================
Import                 ``from uavsurv_envs import observation_v0``
Registered id          ``pettingzoo.make("parallel", "uavsurv/observation-v0")`` (and ``"aec"``)
Actions                ``Discrete(14)``, Algorithm 6's priority order (below)
Parallel API           yes (AEC derived with ``parallel_to_aec``)
Agents                 ``uav_0 ... uav_{A-1}`` (fixed during an episode)
Observation            ``Box(0, 1, (18 + 4B + 4(A - 1),), float32)`` (58 by default)
State                  ``Box((1 + 4A + 8B,), float32)`` (77 by default)
Reward                 shared team reward ``g_t`` (Eq. 6.4)
=====================  =========================================================

Dynamics (one step, thesis Fig. 6.2)
    Each UAV moves to the node its action names (an unavailable move leaves it in place;
    ``infos[a]["action_mask"]`` says which moves are available); the targets move at constant
    velocity with process noise (Eq. 3.2) and reflect at the border (the UAVs are faster: one
    tree move per step); every UAV observes the targets inside its FOV (Eq. 3.5) and measures
    their positions with Gaussian noise (Eq. 3.7); the measurements update the ground station's
    picture and, with a finite ``comm_range``, each UAV's own picture. The UAVs observe once at
    reset, at their start nodes (not scored).

Ending
    Episodes only truncate, after ``max_cycles`` = E steps; there is no termination.

Arguments (keyword-only; each defined once in :data:`uavsurv_envs.multiscale.config.PARAMS`)
{arguments}

    ``depth``: ε = 7 has 4,096 leaves and 5,461 nodes; the thesis's "21,845 total nodes" for
    ε = 7 is the count for ε = 8. ``p_detect``, ``false_alarm_rate`` (detection errors for moving
    targets, which the thesis names future work, section 6.4; off by default): a target inside
    a FOV is detected with probability ``p_detect`` (a missed target counts as unobserved in the
    reward); with probability ``false_alarm_rate`` per UAV and step, a UAV reports one spurious
    measurement (a uniformly random target identity at a uniformly random point of its FOV),
    which replaces that target's last measurement in the pictures it reaches unless the target
    was truly measured in the same step. ``comm_range`` (horizontal distance between FOV
    centres; unlimited by default, as in the thesis, section 3.2.6): UAV i's picture is updated
    each step with its own measurements and those of the teammates within range at that step
    (no relaying of older pictures), and its observation shows only the teammates in range; the
    ground station (``env.measurements()``) always has all measurements.

Actions
    ``Discrete(14)``, numbered in the priority order of Algorithm 6's ``temp`` array: 0-3 the
    children NW, NE, SE, SW (one level lower: higher resolution, a quarter of the FOV), 4 stay,
    5-12 the same-level neighbours anti-clockwise from the east (E, NE, N, NW, W, SW, S, SE),
    13 the parent. Away from the border a node has 14 moves, the root 5, depth-2 nodes 9, leaves
    10 (section 6.2); there is no wrap-around. An action that is not an integer in [0, 13] (a
    Python or numpy integer, or a 0-d or shape-(1,) integer array) raises ``ValueError``.

Observations
    A flat float32 vector in [0, 1] (:func:`uavsurv_envs.multiscale.views.observation_slices`):
    ``[0:4]`` own node: ``(d - 1)/(ε - 1)``, FOV centre ``x/width``, ``y/height``, resolution s;
    ``[4:18]`` the action mask; ``[18:18 + 4B]`` the UAV's picture of the targets, per target:
    known, last measured ``x/width``, ``y/height`` (clipped), age ``(t - t_meas)/E``, zeros for a
    target never measured; ``[18 + 4B:]`` per teammate (agent order, self skipped): in range,
    its ``(d - 1)/(ε - 1)``, ``x/width``, ``y/height``, zeros when out of ``comm_range``.
    ``state()``: ``t/E``; the own-node features of every UAV; per target the true ``x/width``,
    ``y/height``, ``ẋ/v``, ``ẏ/v``; the ground station's picture (known, x, y, age) per target.

Rewards
    Every UAV receives the team reward of the step (Eq. 6.4 with the OR and max of Eq. 3.6,
    3.13): ``g_t = (1/B) Σ_j (α [T_j observed] + (1 − α) max_i s_ij)``, in [0, 1]; the E scored
    observations follow the E moves, so ``Σ_t g_t / E`` is the episode's g (Eq. 3.15).

Infos
    The default (``info_format="arrays"``): ``infos[agent]``: ``action_mask`` int8 (14,),
    ``node`` int64 (3,) ``(depth, row, column)`` (depth 1 is the root), ``t`` int64, fixed
    shapes at every step (TorchRL's ``PettingZooWrapper`` takes the env as it comes); the
    episode's statistics in ``env.last_episode`` once it ends. ``info_format="python"``: the
    same as Python values (``node`` a tuple), and on the last step every agent's info also holds
    ``episode`` (the default up to 0.3.0). ``env.last_episode``: ``g`` (Eq. 3.15),
    ``upsilon`` Υ/(B·E), ``psi`` Ψ/(B·E), ``cost`` C = Σ_t Σ_i (ε − d_i) (Eq. 6.5, 6.6),
    ``upsilon_sum``, ``psi_sum``, ``cost_per_uav_step`` C/(A·E), ``length`` E,
    ``observations_per_depth`` (target observations by the depth of the best observer, ε
    ints), ``observations_per_target_depth`` (B × ε), ``uav_steps_per_depth`` (ε ints); the
    same dict is the "python" infos' ``episode``. The ``action_mask`` and ``node`` arrays are
    read-only and shared between steps (copy them to modify).

Accessors for scripted policies
    ``env.config`` (the frozen :class:`ObservationConfig`), ``env.tree`` (the
    :class:`~uavsurv_envs.multiscale.QuadTree`), ``env.measurements(agent=None)`` (last measured
    positions and their times: the ground station's, or one UAV's), ``env.uav_nodes()``
    (flat node indices), ``env.state()``.

Many episodes at once
    :class:`uavsurv_envs.vector.ObservationVectorEnv` (arrays, auto-reset, for learning); the
    batched core :class:`uavsurv_envs.multiscale.ObservationCore` steps many episodes with
    identical per-seed trajectories.

Speed
    ``kernel="numba"`` (the default) runs the step, the sensing and the observations compiled
    (:mod:`uavsurv_envs.multiscale.kernels`); ``kernel="numpy"`` runs the numpy reference. Both
    give bit-identical episodes (tested). The compiled code is cached on disk: the first
    ``reset()`` after an install compiles it once (seconds), later runs load it.
    ``python -m benchmarks.bench_observation`` measures both against MPE2 and VMAS.

Version history
    v0: initial release (uavsurv 0.1.0). uavsurv 0.2.0: no change of the dynamics. Compiled
    step (``kernel``): no change of any episode; infos' ``action_mask`` arrays became read-only.
    Next release: the infos default to ``info_format="arrays"`` (``"python"`` gives 0.3.0's);
    no episode changes. The config class is ``MultiScaleConfig`` (its repr says so);
    ``ObservationConfig`` and ``ObservationCore`` stay as aliases.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from uavsurv_envs._core.params import doc_table
from uavsurv_envs._core.signature import same_signature
from uavsurv_envs.multiscale.config import PARAMS, ObservationConfig
from uavsurv_envs.multiscale.env import MultiScaleObservationEnv

__doc__ = __doc__.replace("{arguments}", doc_table(PARAMS))

__all__ = ["MultiScaleObservationEnv", "ObservationConfig", "env", "parallel_env", "raw_env"]


@same_signature(MultiScaleObservationEnv)
def parallel_env(**kwargs: Any) -> MultiScaleObservationEnv:
    """The native ParallelEnv (arguments in the module docstring)."""
    return MultiScaleObservationEnv(**kwargs)


@same_signature(MultiScaleObservationEnv)
def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC view without wrappers (``parallel_to_aec``)."""
    return parallel_to_aec(MultiScaleObservationEnv(**kwargs))


@same_signature(MultiScaleObservationEnv)
def env(**kwargs: Any) -> AECEnv:
    """The AEC environment with PettingZoo's usual ``OrderEnforcingWrapper``.

    (No ``AssertOutOfBoundsWrapper``: the env itself raises ``ValueError`` for an action outside
    the space, in both APIs.)
    """
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
