"""Every env parameter is defined once; the signature, the config, EzPickle, the vector env,
the coordinator, the doc page and the evaluation CLI's help derive from the table."""

from __future__ import annotations

import dataclasses
import inspect

import gymnasium
import pytest

import uavsurv_envs  # noqa: F401  (registers the ids)
from baselines.evaluation.cli import build_parser
from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs._core.params import doc_table
from uavsurv_envs.multiscale import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.multiscale import ObservationConfig
from uavsurv_envs.search import PARAMS as SEARCH_PARAMS
from uavsurv_envs.search import SearchConfig
from uavsurv_envs.vector import make_vector_env

CASES = [
    ("search", search_v0, SEARCH_PARAMS, SearchConfig, "uavsurv/SearchCoordinator-v0"),
    ("observation", observation_v0, OBSERVATION_PARAMS, ObservationConfig,
     "uavsurv/ObservationCoordinator-v0"),
]  # fmt: skip


@pytest.mark.parametrize("env, module, params, config, coordinator", CASES)
def test_everything_derives_from_the_parameter_table(env, module, params, config, coordinator):
    names = [p.name for p in params]
    assert len(set(names)) == len(names)
    # the constructor's keyword-only signature, with the defaults
    cls = module.parallel_env().__class__
    signature = inspect.signature(cls)
    assert list(signature.parameters) == names
    for p in params:
        parameter = signature.parameters[p.name]
        assert parameter.kind is inspect.Parameter.KEYWORD_ONLY
        assert parameter.default == p.default
    # the frozen config's fields
    assert [f.name for f in dataclasses.fields(config)] == names
    # the doc page's Arguments table
    assert doc_table(params) in module.__doc__
    # EzPickle keeps the given arguments
    first = params[1]  # not render-related, a plain value
    made = module.parallel_env(**{first.name: first.default})
    assert made._ezpickle_kwargs == {first.name: first.default}
    # unknown names are refused everywhere, with a suggestion
    typo = names[1][:-1] + "x"
    for build in (
        lambda: module.parallel_env(**{typo: 1}),
        lambda: make_vector_env(env, 2, 0, **{typo: 1}),
        lambda: gymnasium.make(coordinator, **{typo: 1}),
    ):
        with pytest.raises(TypeError, match=f"'{typo}'.*did you mean '{names[1]}'"):
            build()


def test_cli_help_names_every_env_argument_and_its_default():
    text = build_parser().format_help()
    flat = " ".join(text.split())
    for p in SEARCH_PARAMS:
        assert p.name in flat
    for p in OBSERVATION_PARAMS:
        assert p.name in flat
    assert "detection probability, 0.5 < p <= 1 (Eq. 3.4). (default 0.9)" in flat
    assert "(default ground_station)" not in flat  # the CLI's own default is said as such
    assert "default here: ground_station" in flat


def test_the_parameters_both_envs_take_are_defined_once():
    """scenario, info_format, render_mode: the same Param in both tables; action_mask_in_obs
    and kernel: the same default, type and check, with each env's number of moves and step."""
    from uavsurv_envs._core import shared_params

    search = {p.name: p for p in SEARCH_PARAMS}
    observation = {p.name: p for p in OBSERVATION_PARAMS}
    for shared in (shared_params.SCENARIO, shared_params.INFO_FORMAT, shared_params.RENDER_MODE):
        assert search[shared.name] is shared and observation[shared.name] is shared
    for name in ("action_mask_in_obs", "kernel"):
        s, o = search[name], observation[name]
        assert (s.default, s.type, s.check) == (o.default, o.type, o.check)
    assert "(0, 1, (5,), int8)" in search["action_mask_in_obs"].doc
    assert "(0, 1, (14,), int8)" in observation["action_mask_in_obs"].doc
