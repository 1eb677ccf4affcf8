"""
# Multi-scale observation of moving targets (observation-v0)

| Creation             | `pettingzoo.make("parallel", "uavsurv/observation-v0")`             |
|----------------------|---------------------------------------------------------------------|
| Actions              | Discrete                                                            |
| Parallel API         | Yes (native); AEC through `env()`                                   |
| Manual Control       | No                                                                  |
| Agents               | `agents= ['uav_0', 'uav_1', 'uav_2']`                               |
| Agents               | `n_uavs` (3), fixed through an episode                             |
| Action Shape         | (1,)                                                                |
| Action Values        | Discrete(14)                                                        |
| Observation Shape    | (18 + 4 B + 4 (A - 1),) = (58,) by default                          |
| Observation Values   | [0, 1], float32                                                     |
| State Shape          | (1 + 4 A + 8 B,) = (77,) by default                                 |
| State Values         | [0, 1], except true target velocities (unbounded)                   |

A team of `n_uavs` UAVs keeps `n_targets` moving targets under observation over a square
region, trading field of view for resolution by changing altitude (thesis *Coordinated
Unmanned Aerial Vehicles for Surveillance of Targets*, sections 3.2, 3.3.2 and chapter 6). The
UAVs fly at the nodes of a complete quad-tree of `depth` levels: the root (depth 1) sees the
whole region at the lowest resolution, each level halves the FOV side and doubles the
resolution (Eq. 6.1, 6.2), the leaves (depth ε) see a `2**(ε-1)`-th of the side at resolution 1.
Targets move at constant velocity with process noise (Eq. 3.2) and reflect at the border;
UAVs are faster (one tree move per step). A UAV observes every target inside its FOV
(Eq. 3.5) and measures its position with Gaussian noise (Eq. 3.7).

### Arguments

```python
observation_v0.parallel_env(region_size=(4096.0, 4096.0), depth=5, n_uavs=3, n_targets=8,
    alpha=0.5, max_cycles=1000, start="root", target_speed=5.0, process_noise=0.1,
    obs_noise=1.0, p_detect=1.0, false_alarm_rate=0.0, comm_range=math.inf,
    action_mask_in_obs=False, render_mode=None)
```

`region_size`: `(width, height)` of the region in metres (x east, y south; row 0 is north).
A non-square region gives rectangular FOVs.

`depth`: ε, levels of the quad-tree, 1 to 10 (K = (4**ε - 1)/3 nodes, 4**(ε-1) leaves; ε = 7
has 4,096 leaves and 5,461 nodes; the thesis's "21,845 total nodes" for ε = 7 is the count for
ε = 8).

`n_uavs`, `n_targets`: A ≥ 1 and B ≥ 1.

`alpha`: α in [0, 1], the weight of observation time against resolution (Eq. 3.15, 6.4).

`max_cycles`: E, steps per episode (truncation; there is no termination).

`start`: `"root"` (all UAVs at the root, as in the thesis), `"random_leaves"` (each UAV at a
uniformly random leaf, Fig. 6.8), or a sequence of A `(depth, row, column)` nodes.

`target_speed`: initial speed in metres per step (5), in a uniformly random direction.

`process_noise`: q, process-noise covariance Q = q·I₄ of Eq. 3.2 (0.1 as in section 6.3).

`obs_noise`: u, measurement-noise covariance O = u·I₂ of Eq. 3.7, in m² (Fig. 6.9 varies it).

`p_detect`, `false_alarm_rate`: detection errors for moving targets, beyond the thesis (which
names them future work, section 6.4); off by default. A target inside a FOV is detected with
probability `p_detect` (a missed target counts as unobserved in the reward). With
probability `false_alarm_rate` per UAV and step, a UAV reports one spurious measurement: a
uniformly random target identity at a uniformly random point of its FOV; it replaces that
target's last measurement in the pictures it reaches unless the target was truly measured in
the same step.

`comm_range`: metres between the UAVs' FOV centres (horizontal distance) within which a UAV
receives a teammate's measurements. Unlimited by default, as in the thesis (section 3.2.6).
With a finite range, UAV i's picture is updated each step with its own measurements and those
of teammates within range at that step (no relaying of older pictures), and its observation
shows only the teammates in range. The ground station (`env.measurements()`) always has all
measurements.

`action_mask_in_obs`: return `{"observation": Box, "action_mask": Box(0, 1, (14,), int8)}`
observations for libraries that read the mask there (it is always in `infos`).

`render_mode`: `None`, `"rgb_array"` (`render()` returns an `(H, W, 3) uint8` frame of the
region with target tracks, targets, last measurements and each UAV's FOV shaded by depth) or
`"human"` (the same frame in a matplotlib window).

### Actions

`Discrete(14)`, numbered in the priority order of Algorithm 6's `temp` array:

| 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 | 11 | 12 | 13 |
|---|---|---|---|---|---|---|---|---|---|----|----|----|----|
| child NW | child NE | child SE | child SW | stay | E | NE | N | NW | W | SW | S | SE | parent |

Children are one level lower (higher resolution, a quarter of the FOV), 5-12 the same-level
neighbours anti-clockwise from the east, 13 the parent. Away from the region's border a node
has 14 moves, the root 5, depth-2 nodes 9, leaves 10 (section 6.2); there is no wrap-around.
`infos[agent]["action_mask"]` (int8) marks the available ones; an unavailable move leaves the
UAV in place; an action that is not an integer in [0, 13] raises `ValueError`.

### Observations

A flat float32 vector in [0, 1] (`uavsurv_envs.observation.observation.observation_slices`):

* `[0:4]` own node: `(d - 1)/(ε - 1)`, FOV centre `x/width`, `y/height`, resolution s;
* `[4:18]` the action mask;
* `[18:18 + 4B]` the UAV's picture of the targets, per target id: known, last measured
  `x/width`, `y/height` (clipped), age `(t - t_meas)/E`; zeros for a target never measured;
* `[18 + 4B:]` per teammate (agent order, self skipped): in range, its `(d - 1)/(ε - 1)`,
  `x/width`, `y/height`; zeros when out of `comm_range`.

`state()`: `t/E`; the own-node features of every UAV; per target the true `x/width`,
`y/height`, `ẋ/v`, `ẏ/v`; the ground station's picture (known, x, y, age) per target.

### Rewards

Every UAV receives the team reward of the step (Eq. 6.4 with the OR and max of Eq. 3.6, 3.13):
`g_t = (1/B) Σ_j (α·[T_j observed] + (1 − α)·max_i s_ij)`, in [0, 1]. The observations at
the start nodes (made at reset, they seed the pictures) are not scored; the E observations
after the E moves are, so that `Σ_t g_t / E` is the episode's g (Eq. 3.15).

### Infos

Every step: `action_mask` (14 int8), `node` `(depth, row, column)` with depth 1 the root,
`t`. On the last step, `episode`: `g` (Eq. 3.15), `upsilon` Υ/(B·E), `psi` Ψ/(B·E),
`cost` C = Σ_t Σ_i (ε − d_i) (Eq. 6.5, 6.6), `upsilon_sum`, `psi_sum`, `cost_per_uav_step`
C/(A·E), `length` E, `observations_per_depth` (target observations by the depth of the best
observer, ε ints), `observations_per_target_depth` (B × ε), `uav_steps_per_depth` (ε ints).

### Accessors (for scripted policies)

`env.config` (the validated settings), `env.tree` (`uavsurv_envs._core.quadtree.QuadTree`),
`env.measurements(agent=None)` (last measured positions and their times: the ground station's,
or one UAV's), `env.uav_nodes()` (flat node indices), `env.state()`.
The batched core `uavsurv_envs.observation.ObservationCore(config, n_envs)` steps many
episodes at once with identical per-seed trajectories.

### Version History

* v0: Initial release (uavsurv 0.1.0).
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from uavsurv_envs.observation.env import MultiScaleObservationEnv

__all__ = ["MultiScaleObservationEnv", "env", "parallel_env", "raw_env"]


def parallel_env(**kwargs: Any) -> MultiScaleObservationEnv:
    """The native ParallelEnv (arguments in the module docstring)."""
    return MultiScaleObservationEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC view without wrappers (``parallel_to_aec``)."""
    return parallel_to_aec(MultiScaleObservationEnv(**kwargs))


def env(**kwargs: Any):
    """The AEC environment with PettingZoo's usual ``OrderEnforcingWrapper``.

    (No ``AssertOutOfBoundsWrapper``: the env itself raises ``ValueError`` for an action outside
    the space, in both APIs.)
    """
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
