"""``python -m training.train`` checks every configuration value before anything is built or
written: one line naming the key, the value, what is allowed and the file or flag that gave it,
exit status 2, no run folder (:mod:`training.schema`). The other training CLIs (compare, ship,
plot) report a missing file or a bad argument in one line too."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("yaml")

import yaml

from training import schema
from training.train import PROG, Args, check_args, cli, load_args

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "training" / "configs"
# A small valid run: every case below changes one thing.
BASE = {
    "env": "search",
    "mode": "shared",
    "algo": "ppo",
    "total_timesteps": 1000,
    "n_envs": 4,
    "env_kwargs": {"grid_shape": [5, 5], "n_uavs": 2, "max_cycles": 30},
    "algo_kwargs": {"n_steps": 32, "batch_size": 64},
    "progress_bar": False,
}


DROP = object()
"""A change that removes the key."""


def _merge(base: dict, changes: dict) -> dict:
    out = dict(base)
    for key, value in changes.items():
        if value is DROP:
            out.pop(key, None)
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _write(tmp_path: Path, changes: dict) -> Path:
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(_merge(BASE, changes), sort_keys=False))
    return path


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"algos": {"ppo": {"algo_kwargs": {"n_steps": -128}}}},
         "(algos.ppo): algo_kwargs.n_steps must be an integer >= 1, at most 1,048,576, got -128"),
        ({"algo_kwargs": {"learning_rate": "fast"}},
         "algo_kwargs.learning_rate must be a number >= 0, got 'fast'"),
        ({"n_envs": 100_000_000}, "n_envs must be an integer >= 1, at most 65,536, got 100000000"),
        ({"shaping": {"entropy": "banana"}}, "shaping.entropy must be a number >= 0, got 'banana'"),
        ({"shaping": {"entropi": 1.0}},
         "unknown shaping keys ['entropi'] (did you mean 'entropy'?)"),
        ({"env_kwargs": {"p": 0.3}}, "env_kwargs.p: sensor detection probability p"),
        ({"env_kwargs": {"n_uav": 3}}, "unknown env_kwargs ['n_uav'] for the search env (did you "
                                       "mean 'n_uavs'?)"),
        ({"env_kwargs": {"scenario": "fig5-6"}}, "env_kwargs.scenario: unknown scenario 'fig5-6' "
                                                 "(did you mean 'fig5_6'?)"),
        ({"algo_kwargs": {"n_step": 8}}, "unknown algo_kwargs ['n_step'] for ppo (did you mean "
                                         "'n_steps'?)"),
        ({"algo_kwargs": {"seed": 3}}, "algo_kwargs.seed cannot be set here"),
        ({"algo_kwargs": {"batch_size": 4096}}, "algo_kwargs.batch_size 4,096 is larger than a "
                                                "rollout (n_steps x rows = 32 x 8 = 256)"),
        ({"policy_kwargs": {"net_arch": [0]}}, "policy_kwargs.net_arch must be null or a list"),
        ({"policy_kwargs": {"activation_fn": "sigmoid"}},
         "policy_kwargs.activation_fn must be one of ['tanh', 'relu'], got 'sigmoid'"),
        ({"seed": -1}, "seed must be an integer >= 0, at most 4,294,967,295, got -1"),
        ({"total_timesteps": 0}, "total_timesteps must be an integer >= 1, got 0"),
        ({"time_limit_minutes": -5}, "time_limit_minutes must be a number >= 0, got -5"),
        ({"time_limit_minutes": float("nan")}, "time_limit_minutes must be a number >= 0, got nan"),
        ({"eval_episodes": 0}, "eval_episodes must be an integer >= 1, at most 65,536, got 0"),
        ({"progress_bar": "yes"}, "progress_bar must be true or false, got 'yes'"),
        ({"algo": "maskableppo"}, "algo must be one of ['ppo', 'a2c', 'dqn', 'maskable_ppo'"),
        ({"algo": "maskableppo"}, "(did you mean 'maskable_ppo'?)"),
        ({"algos": {"maskableppo": {}}}, "unknown algo 'maskableppo' (did you mean "
                                         "'maskable_ppo'?)"),
        ({"learning_rate": 0.001}, ": unknown configuration key 'learning_rate'"),
        ({"learning_rate": 0.001}, "(did you mean algo_kwargs.learning_rate?)"),
        ({"imitation": {"epoch": 3}}, "unknown imitation keys ['epoch'] (did you mean 'epochs'?)"),
        ({"imitation": {"expert": "DDX"}}, "imitation.expert: unknown policy 'DDX'"),
        ({"imitation": {"expert": "DDI", "episodes": "many"}},
         "imitation.episodes must be an integer >= 1, got 'many'"),
        ({"init_model": "no/such/model.zip"}, "init_model 'no/such/model.zip' is not a file"),
        ({"algo": "dqn", "algo_kwargs": {"n_steps": DROP, "learning_starts": 5000}},
         "algo_kwargs.learning_starts 5,000 is not below total_timesteps 1,000"),
        ({"mix": [{"grid_shape": [5, 5], "n_envs": 0}], "obs_features": "ego", "ego_window": 9,
          "agent_id": "scalar"}, "mix[0].n_envs must be an integer >= 1, at most 65,536, got 0"),
        ({"mix": [{"grid_shape": [5, 5], "n_uavs": 0, "n_envs": 2}], "obs_features": "ego",
          "ego_window": 9, "agent_id": "scalar"}, "mix[0]: n_uavs must be >= 1, got 0"),
        ({"mix": [{"grid_shape": [5, 5], "n_envs": 2}]}, "mix needs size-free inputs"),
        ({"mode": "coordinator", "algo": "dqn", "algo_kwargs": {"n_steps": DROP}},
         "DQN needs a Discrete action space"),
        ({"algo": "dqn", "algo_kwargs": {"n_steps": 3}}, "algo_kwargs.n_steps cannot be set "
                                                         "here: DQN's n-step returns"),
        ({"env": "observation", "env_kwargs": {"grid_shape": None}},
         "unknown env_kwargs ['grid_shape'] for the observation env"),
        ({"blind": ["position"]}, "blind must be a list of the search env's channels but "
                                  "position, got ['position']"),
        ({"env": "observation", "blind": ["staleness"]},
         "blind is for the search env's channels in --mode shared, got env 'observation'"),
    ],
)  # fmt: skip
def test_a_bad_value_in_a_config_file_is_one_line_naming_it(tmp_path, capsys, changes, message):
    config = _write(tmp_path, changes)
    out = tmp_path / "run"
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    line = _error_line(capsys)
    assert line.startswith(f"{PROG}: error: config {config}"), line
    assert message in line, line
    assert not out.exists(), "nothing may be written before the configuration is checked"


def test_a_missing_config_file_is_one_line_without_a_traceback(tmp_path):
    """In a fresh interpreter: no traceback, status 2, no run folder."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "training.train", "--config", str(tmp_path / "nope.yaml"),
         "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2
    missing = tmp_path / "nope.yaml"
    assert proc.stderr.strip() == f"{PROG}: error: config file '{missing}' does not exist"
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("env: search\nmode: [shared\n", "is not valid YAML: expected ',' or ']'"),
        ("env: search\n  mode: shared\n", "is not valid YAML: mapping values are not allowed here "
                                          "(line 2, column 7)"),
        ("- env\n- search\n", "must hold a mapping of configuration keys, not a list"),
    ],
)  # fmt: skip
def test_a_malformed_config_file_is_one_line(tmp_path, capsys, text, message):
    config = tmp_path / "bad.yaml"
    config.write_text(text)
    out = tmp_path / "run"
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    line = _error_line(capsys)
    assert line.startswith(f"{PROG}: error: config {config}") and message in line, line
    assert not out.exists()


def test_a_folder_as_config_is_one_line(tmp_path, capsys):
    assert cli(["--config", str(tmp_path), "--out", str(tmp_path / "run")]) == 2
    assert "is a folder, not a YAML file" in _error_line(capsys)


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["algo_kwargs.n_steps=-128"],
         "--set algo_kwargs.n_steps=-128: algo_kwargs.n_steps must be an integer >= 1"),
        (["n_envs=100000000"], "--set n_envs=100000000: n_envs must be an integer >= 1"),
        (["shaping.entropy=banana"], "--set shaping.entropy=banana: shaping.entropy must be"),
        (["env_kwargs.n_uavs=0"], "--set env_kwargs.n_uavs=0: env_kwargs.n_uavs: n_uavs must be"),
        (["total_timestep=8"], "--set total_timestep=8: unknown configuration key "
                               "'total_timestep' (did you mean 'total_timesteps'?)"),
        (["foo.bar=1"], "--set foo.bar: only ['env_kwargs', 'algo_kwargs'"),
        (["n_envs"], "--set expects key=value, got 'n_envs'"),
        (["env_kwargs.grid_shape=[5, 5"], "the value is not valid YAML"),
    ],
)  # fmt: skip
def test_a_bad_set_is_one_line_naming_it(tmp_path, capsys, sets, message):
    config = _write(tmp_path, {})
    out = tmp_path / "run"
    argv = ["--config", str(config), "--out", str(out)]
    for item in sets:
        argv += ["--set", item]
    assert cli(argv) == 2
    line = _error_line(capsys)
    assert line.startswith(f"{PROG}: error: ") and message in line, line
    assert not out.exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--seed", "-1"], "argument --seed: '-1' is not allowed (must be an integer >= 0, at "
                           "most 4,294,967,295)"),
        (["--n-envs", "100000000"], "argument --n-envs: '100000000' is not allowed"),
        (["--time-limit-minutes", "soon"], "argument --time-limit-minutes: 'soon' is not allowed"),
        (["--total-timesteps", "0"], "argument --total-timesteps: '0' is not allowed"),
        (["--eval-episodes", "1.5"], "argument --eval-episodes: '1.5' is not allowed"),
        (["--verbose", "3"], "argument --verbose: '3' is not allowed"),
        (["--out", ""], "argument --out: '' is not allowed (must be a non-empty string)"),
        (["--algo", "maskableppo"], "(did you mean 'maskable_ppo'?)"),
        (["--env", "serch"], "argument --env: invalid choice: 'serch'"),
    ],
)  # fmt: skip
def test_a_bad_flag_is_argparse_s_error(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    argv = ["--config", str(_write(tmp_path, {})), "--out", str(out), *flags]
    if "--out" in flags:
        argv = ["--config", str(_write(tmp_path, {})), *flags]
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and message in err.strip().splitlines()[-1], err
    assert err.startswith(f"usage: {PROG}")
    assert not out.exists()


def test_the_out_folder_is_checked_before_anything_runs(tmp_path, capsys):
    config = _write(tmp_path, {})
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    assert cli(["--config", str(config), "--out", str(a_file)]) == 2
    assert f"--out: out '{a_file}' is a file, not a folder" in _error_line(capsys)
    assert cli(["--config", str(config), "--out", str(a_file / "run")]) == 2
    assert "cannot be created" in _error_line(capsys)


def test_an_init_model_of_another_input_is_refused_before_anything_is_written(tmp_path, capsys):
    """A run folder's config.yaml says its inputs; no model needs loading (no torch)."""
    first = tmp_path / "first"
    first.mkdir()
    cfg = {**Args().__dict__, **_merge(BASE, {"env_kwargs": {"grid_shape": [6, 6]}})}
    (first / "config.yaml").write_text(yaml.safe_dump(cfg))
    import zipfile

    with zipfile.ZipFile(first / "model.zip", "w") as zf:
        zf.writestr("data", "{}")
    out = tmp_path / "run"
    config = _write(tmp_path, {"init_model": str(first / "model.zip")})
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    assert "init_model" in (line := _error_line(capsys)) and "has observation_space of" in line
    assert not out.exists()
    config = _write(tmp_path, {"init_model": str(first / "model.zip"), "algo": "a2c",
                               "algo_kwargs": {"batch_size": DROP}})  # fmt: skip
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    assert "is a 'ppo' model, this run trains 'a2c'" in _error_line(capsys)
    (tmp_path / "not_a_zip.zip").write_text("no")
    config = _write(tmp_path, {"init_model": str(tmp_path / "not_a_zip.zip")})
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    assert "is not a saved model" in _error_line(capsys)


def test_buffer_memory_is_bounded_by_the_machine(tmp_path, capsys):
    cfg = schema.check_run(_merge(BASE, {"out": str(tmp_path / "run")}))
    # 32 steps x 8 rows of 100 inputs + 8: 110,592 bytes
    schema.check_buffer_memory(cfg, 8, 100, memory=110_592)
    with pytest.raises(schema.ConfigError, match=r"n_envs: the rollout buffer .* needs about"):
        schema.check_buffer_memory(cfg, 8, 100, memory=110_591)
    dqn = schema.check_run({**BASE, "algo": "dqn", "algo_kwargs": {}, "out": str(tmp_path / "r")})
    # min(buffer_size 1e6, total_timesteps 1000) rows of 2 x 100 inputs + 8
    schema.check_buffer_memory(dqn, 8, 100, memory=4 * 1000 * 208)
    with pytest.raises(schema.ConfigError, match=r"algo_kwargs\.buffer_size: the replay buffer"):
        schema.check_buffer_memory(dqn, 8, 100, memory=4 * 1000 * 208 - 1)
    if schema.physical_memory() is None:
        pytest.skip("this OS does not give its memory")
    out = tmp_path / "run"
    config = _write(tmp_path, {"n_envs": 65_536, "algo_kwargs": {"n_steps": 2**20}})
    assert cli(["--config", str(config), "--out", str(out)]) == 2
    assert "more than this machine's" in _error_line(capsys)
    assert not out.exists()


def test_numbers_yaml_reads_as_strings_are_read_as_numbers(tmp_path):
    """PyYAML reads ``3e-4`` and ``2e7`` (no dot) as strings; the checked run has numbers."""
    config = tmp_path / "run.yaml"
    config.write_text("env: search\ntotal_timesteps: 2e7\nalgo_kwargs: {learning_rate: 3e-4}\n")
    args = check_args(load_args(config, out=str(tmp_path / "run"), progress_bar=False))
    assert args.total_timesteps == 20_000_000 and isinstance(args.total_timesteps, int)
    assert args.algo_kwargs["learning_rate"] == pytest.approx(3e-4)
    assert check_args(load_args(None, ["algo=PPO"], out=str(tmp_path / "r"))).algo == "ppo"


def _shipped() -> list[tuple[str, dict]]:
    """Every config of training/configs with each algorithm and mode its sections name, and
    every shipped model's recorded config."""
    cases = []
    for path in sorted(CONFIGS.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        cases.append((str(path), {}))
        for algo in data.get("algos") or {}:
            if algo != data.get("algo"):
                cases.append((str(path), {"algo": algo}))
        for mode in data.get("modes") or {}:
            if mode != data.get("mode"):
                cases.append((str(path), {"mode": mode}))
    for path in sorted((ROOT / "models").glob("*/config.yaml")):
        cases.append((str(path), {}))
    return cases


@pytest.mark.parametrize(("path", "extra"), _shipped(), ids=lambda v: str(v)[-40:])
def test_every_shipped_config_is_valid(tmp_path, path, extra):
    args = load_args(path, out=str(tmp_path / "run"), **extra)
    check_args(args)
    assert not (tmp_path / "run").exists()


def test_checking_a_config_imports_no_torch_and_builds_no_training_env(tmp_path):
    code = (
        "import sys\n"
        "from training.train import check_args, load_args\n"
        f"check_args(load_args({str(CONFIGS / 'search_goal4.yaml')!r}, out={str(tmp_path)!r}))\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "assert 'stable_baselines3' not in sys.modules, 'SB3 imported'\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_args_are_the_schema_s_run_keys():
    fields = Args.__dataclass_fields__
    assert list(fields) == [k.name for k in schema.RUN_KEYS]
    defaults = Args()
    for key in schema.RUN_KEYS:
        assert getattr(defaults, key.name) == key.default, key.name
        assert key.rule(key.name, key.default) == key.default, key.name  # defaults are valid
    for table in (schema.SHAPING_KEYS, schema.IMITATION_KEYS):
        for key in table:
            assert key.rule(key.name, key.default) == key.default, key.name
    assert Args().env_kwargs is not Args().env_kwargs  # fresh mutable defaults


def _sb3_class(algo: schema.Algorithm) -> type:
    from training.policy import algo_class

    return algo_class(algo.name)


@pytest.mark.parametrize(
    "name", [n for n, a in schema.ALGORITHMS.items()
             if a.library in ("stable_baselines3", "sb3_contrib")],
)  # fmt: skip
def test_sb3_algorithm_tables_match_the_installed_signatures(name):
    """Every SB3 argument is in the algorithm's table (with SB3's default) or refused with a
    reason; every key of the table is an SB3 argument."""
    pytest.importorskip(schema.ALGORITHMS[name].library)
    algo = schema.ALGORITHMS[name]
    params = inspect.signature(_sb3_class(algo).__init__).parameters
    given = {p: v.default for p, v in params.items() if p != "self"}
    table = {k.name: k.default for k in algo.kwargs}
    assert set(table) <= set(given), sorted(set(table) - set(given))
    missing = set(given) - set(table) - set(algo.reserved)
    assert not missing, f"SB3 arguments neither in the table nor reserved: {sorted(missing)}"
    for key, default in table.items():
        assert given[key] == default, (key, given[key], default)


def test_help_lists_every_key_with_its_bounds(capsys):
    assert cli(["--help"]) == 0
    out = capsys.readouterr().out
    for key in schema.RUN_KEYS:
        assert f"\n  {key.name} = " in out, key.name
    assert "n_envs = 16: an integer >= 1, at most 65,536" in out
    assert "algo_kwargs of ppo" in out and "n_steps = 2048" in out
    assert "imitation:\n  expert = null" in out


# --------------------------------------------------------------------------- other CLIs


def test_ship_compare_and_plot_report_a_missing_run_in_one_line(tmp_path, capsys):
    from training import compare, plot, ship

    missing = str(tmp_path / "nope")
    assert ship.main([missing, str(tmp_path / "dest")]) == 2
    assert _error_line(capsys).startswith("training.ship: error: no model at")
    assert not (tmp_path / "dest").exists()
    assert compare.main([missing, "--runs", "1"]) == 2
    assert capsys.readouterr().out.startswith("training.compare: error: no model at")
    assert plot.main([missing, "--out", str(tmp_path / "p.png")]) == 2
    assert "evaluations.csv does not exist" in _error_line(capsys)
    run = tmp_path / "run"
    run.mkdir()
    (run / "evaluations.csv").write_text("timesteps,search_time\n0,3.0\n")
    assert plot.main([str(run), "--metric", "g", "--out", str(tmp_path / "p.png")]) == 2
    assert "has no column 'g'" in _error_line(capsys)
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        ("compare", ["run", "--runs", "0"], "argument --runs: '0' is not allowed"),
        ("compare", ["run", "--jobs", "two"], "argument --jobs: 'two' is not allowed"),
        ("ship", ["run", "dest", "--env-kwargs", "{grid"], "argument --env-kwargs: not JSON"),
        ("ship", ["run", "dest", "--runs", "-5"], "argument --runs: '-5' is not allowed"),
        ("plot", ["run", "--out", "p.png", "--hline", "DDI"],
         "argument --hline: expects NAME=VALUE with a number, got 'DDI'"),
        ("plot", ["run", "--out", "p.png", "--from-checkpoints", "-1"],
         "argument --from-checkpoints: '-1' is not allowed"),
    ],
)  # fmt: skip
def test_bad_arguments_of_the_other_clis_are_argparse_errors(capsys, module, argv, message):
    import importlib

    main = importlib.import_module(f"training.{module}").main
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and message in err and "Traceback" not in err, err
