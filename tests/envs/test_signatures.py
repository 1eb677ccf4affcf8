"""The typed signatures that IDEs and type checkers read (written in the source by
``python -m uavsurv_envs._core.stubs``) are the ones the parameter tables give: names, order, kinds,
defaults and annotations."""

from __future__ import annotations

import importlib
import importlib.util
import inspect

import pytest

from uavsurv_envs import vector
from uavsurv_envs._core import params
from uavsurv_envs._core import stubs as signatures

KEYWORD_ONLY = inspect.Parameter.KEYWORD_ONLY
ENVS = {
    "search": ("uavsurv_envs.search.env", "CooperativeSearchEnv"),
    "observation": ("uavsurv_envs.multiscale.env", "MultiScaleObservationEnv"),
}


def _table(env: str) -> tuple[params.Param, ...]:
    return signatures.env_params(env)


def _annotation(p: params.Param) -> str:
    return signatures.ANNOTATIONS.get(p.type, p.type)


def test_every_env_has_both_blocks():
    assert {(t.env, t.kind) for t in signatures.TARGETS} == {
        (env, kind) for env in ENVS for kind in ("signature", "arguments")
    }


@pytest.mark.parametrize("env", sorted(ENVS))
def test_written_signature_is_the_runtime_one_typed(env):
    module_name, owner = ENVS[env]
    module = importlib.import_module(module_name)
    target = next(t for t in signatures.TARGETS if (t.env, t.kind) == (env, "signature"))
    written = inspect.signature(signatures.compiled(target, vars(module)))
    # the runtime signature (from PARAMS) with the tables' types as Python annotations
    runtime = inspect.signature(getattr(module, owner))
    expected = params.signature(_table(env))
    assert [p.name for p in runtime.parameters.values()] == list(expected.parameters)[1:]
    expected = expected.replace(
        parameters=[
            q.replace(annotation=_annotation(p))
            for q, p in zip(list(expected.parameters.values())[1:], _table(env), strict=True)
        ],
        return_annotation="None",
    )
    assert next(iter(written.parameters)) == "self"
    written = written.replace(parameters=list(written.parameters.values())[1:])
    assert written == expected
    for p, w in zip(_table(env), written.parameters.values(), strict=True):
        assert w.kind is KEYWORD_ONLY
        assert type(w.default) is type(p.default), p.name  # 1.0 is not 1


@pytest.mark.parametrize("env", sorted(ENVS))
def test_written_arguments_are_the_table(env):
    module = importlib.import_module(ENVS[env][0])
    target = next(t for t in signatures.TARGETS if (t.env, t.kind) == (env, "arguments"))
    written = signatures.compiled(target, vars(module))
    assert written.__total__ is False
    hints = {k: v.__forward_arg__ for k, v in written.__annotations__.items()}
    assert hints == {p.name: _annotation(p) for p in _table(env)}
    assert list(hints) == [p.name for p in _table(env)]
    assert getattr(module, target.typed_dict).__annotations__ == written.__annotations__


def test_the_vector_and_torchrl_envs_take_the_typed_arguments():
    classes = [(vector.SearchVectorEnv, "search"), (vector.ObservationVectorEnv, "observation")]
    if importlib.util.find_spec("torchrl") is not None:
        from uavsurv_envs import torchrl_env

        classes += [(torchrl_env.SearchTorchRLEnv, "search"),
                    (torchrl_env.ObservationTorchRLEnv, "observation")]  # fmt: skip
    for cls, env in classes:
        kwargs = inspect.signature(cls.__init__).parameters["env_kwargs"]
        assert kwargs.kind is inspect.Parameter.VAR_KEYWORD
        assert kwargs.annotation == f"Unpack[{env.capitalize()}Arguments]", cls


def test_annotations_are_python_and_prose_types_are_mapped():
    for env in ENVS:
        for p in _table(env):
            compile(signatures.annotation(p), p.name, "eval")
    region = next(p for p in _table("search") if p.name == "region_mask")
    assert signatures.annotation(region) == "ArrayLike | None"


def test_a_stale_block_is_rewritten():
    for target in signatures.TARGETS:
        text = (signatures.ROOT / target.path).read_text()
        assert (
            signatures.rewrite(text, target) == text
        )  # what python -m uavsurv_envs._core.stubs keeps
        body = signatures._marker(target).search(text)["body"]
        stale = text.replace(body, body.replace("n_uavs", "n_drones"), 1)
        assert stale != text
        assert signatures.rewrite(stale, target) == text


def test_defaults_are_written_as_source():
    assert signatures.default_source(_param("search", "comm_range")) == "math.inf"
    assert signatures.default_source(_param("search", "kernel")) == "DEFAULT_KERNEL"
    assert signatures.default_source(_param("search", "grid_shape")) == "(10, 10)"
    assert signatures.default_source(_param("search", "start")) == '"random"'


def _param(env: str, name: str) -> params.Param:
    return next(p for p in _table(env) if p.name == name)
