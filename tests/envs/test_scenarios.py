"""Scenario presets (uavsurv_envs.scenarios): every preset builds its env, overrides win, the
reproduction takes its set-ups from them, and the tools accept them."""

from __future__ import annotations

import pettingzoo
import pytest

import uavsurv_envs  # noqa: F401  (registers the ids)
from uavsurv_envs import observation_v0, scenarios, search_v0
from uavsurv_envs.vector import make_vector_env


@pytest.mark.parametrize("name", scenarios.names())
def test_every_preset_builds_and_resets_its_env(name):
    preset = scenarios.SCENARIOS[name]
    module = search_v0 if preset.env == "search" else observation_v0
    env = module.parallel_env(scenario=name)
    env.reset(seed=0)
    for key, value in scenarios.get(name).items():
        expected = tuple(map(tuple, value)) if key == "region_mask" else value
        actual = getattr(env.config, key)
        if isinstance(expected, list):
            expected = tuple(tuple(v) if isinstance(v, list) else v for v in expected)
            actual = tuple(actual)
            if key in ("no_fly_cells", "occluded_cells"):
                expected = tuple(sorted(set(expected)))
        assert actual == expected, key
    assert env.config.scenario == name
    assert preset.doc and scenarios.describe(name).startswith(name)


def test_pettingzoo_make_takes_a_scenario_and_overrides_win():
    env = pettingzoo.make("parallel", "uavsurv/search-v0", scenario="fig5_6", n_uavs=4)
    assert env.config.n_uavs == 4 and env.config.start == "ground_station"
    assert env.config.comm_range == 14.0
    venv = make_vector_env("search", 2, 0, scenario="wide-area", max_cycles=10)
    assert venv.config.flight_time == 300 and venv.config.max_cycles == 10


def test_names_per_env_and_copies():
    assert set(scenarios.names("search")) | set(scenarios.names("observation")) == set(
        scenarios.names()
    )
    assert "ch6" in scenarios.names("observation") and "ch6" not in scenarios.names("search")
    first = scenarios.get("ch4")
    first["target_cells"].append((0, 0))
    assert scenarios.get("ch4")["target_cells"] == [(5, 6)]
    # the chapters' set-ups of the thesis and the missions beyond it
    assert {"ch4", "ch5", "ch6", "table4_2", "fig5_10", "fig6_9"} <= set(scenarios.names())
    assert {"wide-area", "forest", "lossy-network", "attrition", "coast"} <= set(scenarios.names())


def test_the_reproduction_takes_its_setups_from_the_presets():
    from baselines.reproduce import CH4_ENV, CH5_ENV, CH6_ENV

    assert CH4_ENV == scenarios.get("ch4")
    assert CH5_ENV == scenarios.get("ch5")
    assert CH6_ENV == scenarios.get("ch6")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"scenario": "ch6"}, "observation env"), ({"scenario": "fig5-6"}, "did you mean 'fig5_6'")],
)
def test_bad_scenarios_get_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        search_v0.parallel_env(**kwargs)


def test_the_evaluation_command_lists_and_uses_presets(tmp_path, capsys):
    from baselines.evaluation import cli

    assert cli.main(["--list-scenarios"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in scenarios.names())
    argv = ["--scenario", "forest", "--algos", "random", "--runs", "2", "--out", str(tmp_path),
            "--no-plot", "--no-progress", "--env-kwargs", '{"max_cycles": 30}']  # fmt: skip
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "scenario='forest'" in out and "n_uavs=4" in out  # the preset's team size
    with pytest.raises(SystemExit):
        cli.main(["--scenario", "ch6", "--env", "search", "--runs", "1", "--out", str(tmp_path)])


def test_a_training_config_takes_a_scenario(tmp_path):
    pytest.importorskip("stable_baselines3")
    from training.train import check_args, load_args

    args = load_args(None, ["env_kwargs.scenario=fig5_6"], env="search", out=str(tmp_path / "r"))
    check_args(args)
