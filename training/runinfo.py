"""What a run folder records beside its results: the versions it ran with and YAML-safe values.

A leaf of :mod:`training` (no import of the training scripts), shared by the SB3 path
(:mod:`training.train`), the batched trainer (:mod:`training.batched_ppo`), the comparison
(:mod:`training.compare`) and the golden records.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np


def versions() -> dict[str, Any]:
    """Versions of Python and the libraries, and the git commit of the working tree if any."""
    import gymnasium
    import pettingzoo
    import stable_baselines3
    import torch

    import uavsurv_envs

    info: dict[str, Any] = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "uavsurv": uavsurv_envs.__version__,
    }
    # the checkout holding the code (``__file__`` is None when run as ``-m training.train``
    # through the checkout's alias of the installed package; uavsurv_envs sits beside training/)
    root = Path(uavsurv_envs.__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, timeout=5
        )
        if commit.returncode == 0:
            info["git_commit"] = commit.stdout.strip()
            info["git_dirty"] = bool(dirty.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def _yaml_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _yaml_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_yaml_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
