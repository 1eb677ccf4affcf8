"""Videos of evaluated episodes: the episodes of a :class:`~.runner.Setting`, replayed with
``render_mode="rgb_array"`` and written by :func:`uavsurv_envs.video.record_episode`.

An episode is built exactly as :func:`~.runner.run_episode` builds it (the same policy
construction, ``policy.env_kwargs(setting.env_kwargs)``, env and policy reset with the
episode's seed), so the video of seed ``s`` shows the episode of the evaluation's row with
``seed == s`` (rendering draws no random numbers). Needs the ``video`` extra.
"""

from __future__ import annotations

import hashlib
import operator
import re
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..base import EnvShiftWarning
from .runner import ENVS, Setting, _build_policy

__all__ = ["record_setting", "video_name"]

VIDEO_FORMATS = ("gif", "mp4")


def _safe(label: str) -> str:
    """``label`` as a file-name part: letters, digits, ``.``, ``_``, ``-`` kept, runs of other
    characters made ``-``; a label that had to change gets 6 hex digits of its hash, so that
    two labels never share a file name."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "-", str(label)).strip("-.")
    if safe == label:
        return safe
    digest = hashlib.sha1(str(label).encode()).hexdigest()[:6]
    return f"{safe or 'policy'}-{digest}"


def video_name(label: str, n_uavs: int, seed: int, fmt: str = "gif") -> str:
    """File name of an episode's video: ``<label>_A<n_uavs>_seed<seed>.<fmt>`` (label made
    file-safe, see :func:`record_setting`)."""
    return f"{_safe(label)}_A{int(n_uavs)}_seed{int(seed)}.{fmt}"


def record_setting(
    setting: Setting,
    seeds: Iterable[int],
    out_dir: str | Path,
    *,
    fmt: str = "gif",
    fps: float | None = None,
    max_frames: int | None = None,
) -> list[Path]:
    """Write a video of the episode of ``setting`` with each of ``seeds``.

    For the first ``K`` episodes of an evaluation that starts at seed ``seed`` (episode ``i``
    has seed ``seed + i``), pass ``seeds=range(seed, seed + K)``.

    Args:
        setting: the evaluated setting (its ``tags["label"]`` names the files; the algorithm's
            name when there is no label).
        seeds: the episodes' seeds.
        out_dir: folder of the videos (created if needed).
        fmt: ``"gif"`` or ``"mp4"``.
        fps: frames per second (default: the env's ``render_fps``).
        max_frames: cut each video after this many frames (``None``: whole episodes).

    Returns:
        The files written, in the order of ``seeds``: ``<out_dir>/<label>_A<n_uavs>_seed<seed>
        .<fmt>``, the label reduced to letters, digits, ``.``, ``_`` and ``-`` (a label that
        needs other characters also gets a short hash of itself), ``n_uavs`` the env's team
        size.

    Raises:
        ValueError: an unknown ``fmt`` or env, or invalid settings.
        ImportError: imageio (or imageio-ffmpeg for MP4) is missing.
    """
    from uavsurv_envs.video import check_video_support, record_episode

    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"fmt must be one of {VIDEO_FORMATS}, got {fmt!r}")
    if setting.env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {setting.env!r}")
    check_video_support(fmt)  # a missing library fails before any episode is played
    seeds = [operator.index(s) for s in seeds]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if setting.env == "search":
        from uavsurv_envs import search_v0 as module
    else:
        from uavsurv_envs import observation_v0 as module
    label = setting.tags.get("label", setting.algo)
    paths = []
    with warnings.catch_warnings():  # said once by check_setting, as in the evaluation
        warnings.simplefilter("ignore", EnvShiftWarning)
        for seed in seeds:
            policy = _build_policy(setting.algo, setting.policy_kwargs)  # fresh, as run_episode
            env_kwargs: dict[str, Any] = dict(policy.env_kwargs(setting.env_kwargs))
            env_kwargs["render_mode"] = "rgb_array"
            env = module.parallel_env(**env_kwargs)
            try:
                path = out / video_name(label, env.config.n_uavs, seed, fmt)
                record_episode(env, policy, seed, path, fps=fps, max_frames=max_frames)
            finally:
                env.close()
            paths.append(path)
    return paths
