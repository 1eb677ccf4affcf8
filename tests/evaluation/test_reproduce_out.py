"""Where ``python -m baselines.reproduce`` writes: a neutral results folder under the current
folder by default, the committed ``docs/figures`` only when asked (``make reproduce``)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from baselines import reproduce as rp

ROOT = Path(__file__).resolve().parents[2]


def test_default_out_is_the_results_folder_not_the_committed_figures(monkeypatch):
    seen = []
    monkeypatch.setattr(rp, "run_experiment", lambda name, runs, **kw: seen.append(kw["out_dir"]))
    assert rp.main(["fig4_7", "--no-progress"]) == 0  # parsed, nothing run
    assert seen == [rp.DEFAULT_OUT] == [os.path.join("results", "reproduction")]
    seen.clear()
    assert rp.main(["fig4_7", "--no-progress", "--out", "docs/figures"]) == 0
    assert seen == ["docs/figures"]


def test_the_python_api_writes_to_the_same_default_folder():
    """``run_experiment(name)`` / ``Experiment(...)`` without ``out_dir`` write where the command
    does, never into the committed figures."""
    import inspect

    from baselines.reproduction.common import Experiment, Options

    assert Options(runs=1).out_dir == rp.DEFAULT_OUT
    assert inspect.signature(Experiment.__call__).parameters["out_dir"].default == rp.DEFAULT_OUT


def test_help_names_the_default_out(capsys):
    with pytest.raises(SystemExit):
        rp.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"default {rp.DEFAULT_OUT}" in text and "--out docs/figures" in text


def test_a_run_without_out_writes_under_the_current_folder_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert rp.main(["fig4_7", "--runs", "1", "--jobs", "1", "--no-progress"]) == 0
    written = tmp_path / "results" / "reproduction"
    assert {p.name for p in written.iterdir()} >= {f"fig4_7{ext}" for ext in
                                                  (".png", ".csv", ".json", ".md")}  # fmt: skip
    assert not (tmp_path / "docs").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_make_reproduce_writes_the_committed_figures_explicitly():
    makefile = (ROOT / "Makefile").read_text()
    (recipe,) = re.findall(r"^reproduce:.*\n\t(.+)$", makefile, flags=re.MULTILINE)
    assert "-m baselines.reproduce" in recipe and recipe.endswith("--out docs/figures")
