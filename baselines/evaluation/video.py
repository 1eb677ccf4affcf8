"""Videos of evaluated episodes: the episodes of a :class:`~.settings.Setting`, replayed with
``render_mode="rgb_array"`` and written by :func:`uavsurv_envs.video.write_video`.

An episode is built exactly as :func:`~.runner.run_episode` builds it (the same policy
construction, ``policy.env_kwargs(setting.env_kwargs)``, env and policy reset with the
episode's seed), so the video of seed ``s`` shows the episode of the evaluation's row with
``seed == s`` (rendering draws no random numbers). Needs the ``video`` extra.

Long episodes are thinned: a video keeps every ``stride``-th frame of its episode (and always
the first and the last), and only those frames are rendered. The default, ``stride="auto"``,
keeps every frame of an episode of up to :data:`AUTO_MAX_FRAMES` frames (the output of
before) and thins a longer one to at most that many (it plays the episode once without
rendering to learn its length): a CS episode on 20 x 20 with three UAVs (about 1,140 frames) made
a 3.1 MB GIF of almost four minutes in 115 s, thinned by 4 (286 frames) it is a 1.0 MB GIF
made in 29 s. The frame rate is kept, so a thinned video plays its episode ``stride`` times
faster.
"""

from __future__ import annotations

import hashlib
import math
import operator
import re
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..base import EnvShiftWarning
from .settings import ENVS, Setting, build_policy

__all__ = ["AUTO_MAX_FRAMES", "VIDEO_FORMATS", "auto_stride", "check_stride", "record_setting",
           "video_name"]  # fmt: skip

VIDEO_FORMATS = ("gif", "mp4")

AUTO_MAX_FRAMES = 300
"""The most frames ``stride="auto"`` keeps of an episode (every frame of a shorter one)."""


def check_stride(stride: int | str) -> int | str:
    """``stride`` checked: ``"auto"`` or an integer >= 1.

    Raises:
        ValueError: anything else (the message names the value and what is allowed).
    """
    if stride == "auto":
        return "auto"
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ValueError(f"stride must be 'auto' or an integer >= 1, got {stride!r}")
    return stride


def auto_stride(n_frames: int, limit: int = AUTO_MAX_FRAMES) -> int:
    """The smallest stride that keeps at most ``limit`` (>= 2) of an episode's ``n_frames``
    frames (the first, every stride-th, and the last): 1 for up to ``limit`` frames.

    Raises:
        ValueError: ``limit < 2``.
    """
    if limit < 2:
        raise ValueError(f"limit must be >= 2 (the first and the last frame), got {limit!r}")
    if n_frames <= limit:
        return 1
    # kept = ceil((n_frames - 1) / stride) + 1 (the first, every stride-th, the last)
    return math.ceil((n_frames - 1) / (limit - 1))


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
    stride: int | str = "auto",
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
        max_frames: cut each episode after this many frames (``None``: whole episodes); the
            stride thins what is left.
        stride: keep every ``stride``-th frame (and the last); ``"auto"`` (default): every
            frame of an episode of up to :data:`AUTO_MAX_FRAMES` frames, else the smallest
            stride that keeps at most that many (see the module docstring).

    Returns:
        The files written, in the order of ``seeds``: ``<out_dir>/<label>_A<n_uavs>_seed<seed>
        .<fmt>``, the label reduced to letters, digits, ``.``, ``_`` and ``-`` (a label that
        needs other characters also gets a short hash of itself), ``n_uavs`` the env's team
        size.

    Raises:
        ValueError: an unknown ``fmt`` or env, a ``stride`` or ``max_frames`` that is not an
            integer >= 1 (``stride``: or ``"auto"``), or invalid settings.
        ImportError: imageio (or imageio-ffmpeg for MP4) is missing.
    """
    from uavsurv_envs.video import check_video_support, record_episode

    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"fmt must be one of {VIDEO_FORMATS}, got {fmt!r}")
    if setting.env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {setting.env!r}")
    stride = check_stride(stride)
    if max_frames is not None and (
        isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 1
    ):
        raise ValueError(f"max_frames must be an integer >= 1 or None, got {max_frames!r}")
    if fps is not None and (
        isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps < math.inf
    ):
        raise ValueError(f"fps must be a positive number or None, got {fps!r}")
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
            every = stride
            if every == "auto":
                n_frames = _episode_steps(module, setting, seed, max_frames) + 1
                every = auto_stride(n_frames, AUTO_MAX_FRAMES)
            policy, env = _episode(module, setting, "rgb_array")
            try:
                path = out / video_name(label, env.config.n_uavs, seed, fmt)
                record_episode(env, policy, seed, path, fps=fps, max_frames=max_frames,
                               stride=every)  # fmt: skip
            finally:
                env.close()
            paths.append(path)
    return paths


def _episode(module: Any, setting: Setting, render_mode: str | None) -> tuple[Any, Any]:
    """A fresh policy and env of ``setting``, built as :func:`~.runner.run_episode` builds
    them (the policy's ``env_kwargs``); reset both with the episode's seed, env first."""
    policy = build_policy(setting.algo, setting.policy_kwargs)
    env_kwargs: dict[str, Any] = dict(policy.env_kwargs(setting.env_kwargs))
    env_kwargs["render_mode"] = render_mode
    return policy, module.parallel_env(**env_kwargs)


def _episode_steps(module: Any, setting: Setting, seed: int, max_frames: int | None) -> int:
    """The steps of the episode of ``setting`` with ``seed`` (at most ``max_frames - 1``, as
    :func:`uavsurv_envs.video.record_episode` takes them), played without rendering."""
    policy, env = _episode(module, setting, None)
    try:
        observations, infos = env.reset(seed=seed)
        policy.reset(env, seed=seed)
        steps = 0
        while env.agents and (max_frames is None or steps + 1 < max_frames):
            observations, _r, _te, _tr, infos = env.step(policy.act(observations, infos))
            steps += 1
        return steps
    finally:
        env.close()
