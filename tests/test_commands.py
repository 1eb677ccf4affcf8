"""The commands name themselves as installed (``uavsurv-evaluate``, ``uavsurv-train``,
``uavsurv-rllib``, ``python -m uavsurv.training.X``), never a checkout's ``python -m baselines.X``
/ ``python -m training.X``, which outside a checkout are a ModuleNotFoundError; the console
scripts of pyproject.toml exist; ``uavsurv-train`` takes a shipped config by name."""

from __future__ import annotations

import json
from importlib import import_module
from pathlib import Path

import pytest

from baselines._alias import command_name

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_installed_names():
    assert command_name("baselines.evaluate", "uavsurv-evaluate") == "uavsurv-evaluate"
    assert command_name("training.compare") == "python -m uavsurv.training.compare"


def test_the_console_scripts_point_at_entry_points():
    scripts = PYPROJECT["project"]["scripts"]
    assert {"uavsurv-evaluate", "uavsurv-train", "uavsurv-rllib"} <= set(scripts)
    for script, target in scripts.items():
        module, function = target.split(":")
        assert callable(getattr(import_module(module), function)), script
    assert scripts["uavsurv-rllib"] == "uavsurv.training.rllib:main"


@pytest.mark.parametrize(
    ("module", "usage"),
    [
        ("baselines.evaluation.cli:main", "uavsurv-evaluate"),
        ("training.train:cli", "uavsurv-train"),
        ("training.rllib:parse_args", "uavsurv-rllib"),
        ("training.compare:main", "python -m uavsurv.training.compare"),
        ("training.plot:main", "python -m uavsurv.training.plot"),
        ("training.ship:main", "python -m uavsurv.training.ship"),
    ],
)
def test_every_help_names_the_installed_command(module, usage, capsys):
    name, function = module.split(":")
    if name.startswith("training."):
        pytest.importorskip("yaml")
    entry = getattr(import_module(name), function)
    try:
        entry(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: {usage} "), text[:200]
    assert "python -m baselines." not in text and "python -m training." not in text


def test_the_results_command_is_the_installed_one(tmp_path):
    from baselines.evaluation import cli

    argv = ["--algos", "CS", "--n-uavs", "2", "--grid", "4x4", "--runs", "2", "--no-progress",
            "--no-plot", "--out", str(tmp_path)]  # fmt: skip
    assert cli.main(argv) == 0
    (result,) = [json.loads(p.read_text()) for p in tmp_path.glob("*.json")]
    assert result["command"] == "uavsurv-evaluate " + " ".join(argv)


def test_train_takes_a_shipped_config_by_name_and_lists_them(tmp_path, capsys):
    pytest.importorskip("yaml")
    from training.train import cli, config_path, load_args, shipped_configs

    package_data = PYPROJECT["tool"]["setuptools"]["package-data"]["uavsurv.training"]
    assert package_data == ["configs/*.yaml"]  # the shipped configs are in the wheel
    assert {"search", "observation"} <= set(shipped_configs())
    assert config_path("search") == config_path("search.yaml") == shipped_configs()["search"]
    path = ROOT / "training" / "configs" / "search.yaml"
    assert load_args("search") == load_args(path).__class__(**{**vars(load_args(path)),
                                                               "config": "search"})  # fmt: skip
    assert cli(["--list-configs"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in listed] == list(shipped_configs())
    assert cli(["--config", "serch", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "config 'serch' is neither a file nor a shipped config (did you mean 'search'?)" in err
    assert not (tmp_path / "x").exists()


def test_the_benchmarks_share_their_common_options():
    """benchmarks/common.py: the description is the docstring's first paragraph; ``--quick``,
    ``--seed`` and ``--seconds`` only where asked, with the same meaning in every script."""
    from benchmarks import common

    parser = common.parser("First line.\nstill first.\n\nSecond.", quick="short", seed=True,
                           seconds=2.5)  # fmt: skip
    assert parser.description == "First line.\nstill first."
    assert vars(parser.parse_args([])) == {"quick": False, "seed": 0, "seconds": 2.5}
    assert vars(parser.parse_args(["--quick", "--seed", "7"]))["seed"] == 7
    bare = common.parser(None)
    assert vars(bare.parse_args([])) == {}
    with pytest.raises(SystemExit):
        bare.parse_args(["--seed", "1"])
    from benchmarks import bench_planning

    with pytest.raises(SystemExit) as exit_info:
        bench_planning.main(["--help"])
    assert exit_info.value.code == 0
