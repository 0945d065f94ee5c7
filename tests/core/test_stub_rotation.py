# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/_marey.pyi is the contract: every function of its rotation/interpolation part exists in
`_marey` with the same parameter names and defaults (read from the built-in functions' text
signatures), and every module-level function of `_marey` is declared in the stub.
"""
import ast
import inspect
import os

import pytest

import _marey as mr

STUB = os.path.join(os.path.dirname(mr.__file__), "_marey.pyi")
SKELETON_BANNER = "# Skeletons, FK and IK"


def _stub_functions(text):
    out = {}
    for node in ast.parse(text).body:
        if isinstance(node, ast.FunctionDef):
            a = node.args
            defaults = [inspect.Parameter.empty] * (len(a.args) - len(a.defaults)) + [
                ast.literal_eval(d) for d in a.defaults]
            out[node.name] = [(x.arg, d) for x, d in zip(a.args, defaults)]
    return out


@pytest.fixture(scope="module")
def stub_text():
    with open(STUB, encoding="utf-8") as f:
        return f.read()


@pytest.fixture(scope="module")
def rotation_stub(stub_text):
    return _stub_functions(stub_text.split(SKELETON_BANNER)[0])


def test_stub_rotation_part_is_not_empty(rotation_stub):
    assert len(rotation_stub) >= 50  # the names and the rest of the API


def test_every_stub_function_has_the_stub_signature(rotation_stub):
    for name, params in rotation_stub.items():
        fn = getattr(mr, name, None)
        assert callable(fn), name
        sig = inspect.signature(fn)
        got = [(p.name, p.default) for p in sig.parameters.values()]
        assert got == params, (name, got, params)


def test_every_module_function_is_in_the_stub(stub_text):
    declared = set(_stub_functions(stub_text))
    builtins = {n for n, v in vars(mr).items()
                if inspect.isbuiltin(v) and not n.startswith("_")}
    assert sorted(builtins - declared) == []


def test_euler_orders_is_declared_and_documented(stub_text):
    assert "EULER_ORDERS: Tuple[str, ...]" in stub_text
    for order in mr.EULER_ORDERS:
        assert f"'{order}'" in stub_text
