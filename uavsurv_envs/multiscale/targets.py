"""Moving targets: constant-velocity dynamics with process noise and noisy position measurements.

A target's state is ``(x, ẋ, y, ẏ)`` (Eq. 3.1) in metres and metres per step. The motion is
``x' = Φ x + γ``, ``γ ~ N(0, Q)`` (Eq. 3.2) with the constant-velocity transition ``Φ`` of a
one-step time interval, followed by a reflection at the region's border (the position is
mirrored back inside and the crossing velocity component flips sign), so that targets never
leave the region (:func:`~uavsurv_envs._core.reflection.reflect`, shared with the compiled
step and the baselines, importable from here as before). A measurement is ``z = H x + ϑ``,
``ϑ ~ N(0, O)`` (Eq. 3.7).

Every function is pure and batched over leading axes: random numbers are drawn by the caller
(one generator per episode) and passed in as standard-normal or uniform arrays, so that a batch
of episodes and a single episode with the same draws give identical results.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.reflection import reflect

__all__ = ["PHI", "H", "initial_states", "measure", "propagate", "reflect"]

# Eq. 3.2: constant velocity over one time step, state (x, vx, y, vy).
PHI = np.array(
    [[1.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
)
# Eq. 3.7: the sensor measures the position.
H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
PHI.flags.writeable = False
H.flags.writeable = False


def initial_states(
    uniform: np.ndarray, region_size: tuple[float, float], speed: float
) -> np.ndarray:
    """Targets at uniform positions moving at ``speed`` in uniformly random directions.

    Args:
        uniform: ``(..., B, 3)`` uniforms in [0, 1): x fraction, y fraction, direction fraction.
        region_size: ``(width, height)`` in metres.
        speed: metres per step (5 in section 6.3).

    Returns:
        ``(..., B, 4)`` float64 states ``(x, ẋ, y, ẏ)``.
    """
    width, height = region_size
    theta = 2.0 * np.pi * uniform[..., 2]
    return np.stack(
        [
            uniform[..., 0] * width,
            speed * np.cos(theta),
            uniform[..., 1] * height,
            speed * np.sin(theta),
        ],
        axis=-1,
    )


def propagate(
    states: np.ndarray,
    normal: np.ndarray,
    region_size: tuple[float, float],
    process_noise: float,
) -> np.ndarray:
    """One step of Eq. 3.2 with ``Q = process_noise * I`` and reflection at the border.

    Args:
        states: ``(..., B, 4)`` current states.
        normal: ``(..., B, 4)`` standard-normal draws.
        region_size: ``(width, height)``.
        process_noise: variance ``q`` of each state component's noise, ``Q = q * I_4``.

    Returns:
        ``(..., B, 4)`` new states, positions inside the region.
    """
    new = states @ PHI.T
    if process_noise > 0.0:
        new += np.sqrt(process_noise) * normal
    pos, vel = reflect(new[..., ::2], new[..., 1::2], np.asarray(region_size, dtype=np.float64))
    new[..., ::2] = pos
    new[..., 1::2] = vel
    return new


def measure(states: np.ndarray, normal: np.ndarray, obs_noise: float) -> np.ndarray:
    """Noisy position measurements ``z = H x + ϑ`` with ``O = obs_noise * I_2`` (Eq. 3.7).

    Args:
        states: ``(..., B, 4)`` states (broadcast against ``normal``).
        normal: ``(..., B, 2)`` standard-normal draws.
        obs_noise: variance ``u`` of each coordinate's measurement noise (m²).

    Returns:
        ``(..., B, 2)`` measured ``(x, y)``; not clipped to the region.
    """
    return states[..., ::2] + np.sqrt(obs_noise) * normal
