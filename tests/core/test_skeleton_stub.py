# SPDX-License-Identifier: GPL-3.0-or-later
"""The Skeleton part of addon/_marey.pyi is the contract the add-on is written against: every
method, keyword and default it names must be accepted by the C module, and every attribute it
annotates must exist. (The stub is parsed with ast; each method is called with the stub's own
defaults for all its keyword parameters.)"""
import ast
import os

import numpy as np
import pytest

import _marey
from skeleton_oracle import chain

STUB = os.path.join(os.path.dirname(_marey.__file__), "_marey.pyi")
BANNER = "# Skeletons, FK and IK"


def stub_tree():
    text = open(STUB).read()
    assert BANNER in text
    return ast.parse(text[text.index(BANNER):])


def stub_class(name):
    for node in stub_tree().body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return node
    raise AssertionError(f"class {name} not in the stub")


def methods(cls):
    return {n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)}


def annotated(cls):
    return [n.target.id for n in cls.body if isinstance(n, ast.AnnAssign)]


def keyword_defaults(fn):
    """{name: default} of the stub function's parameters that have a default."""
    a = fn.args
    out = {}
    pos = a.args[1:]                                     # without self
    for arg, d in zip(pos[len(pos) - len(a.defaults):], a.defaults):
        out[arg.arg] = ast.literal_eval(d)
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        if d is not None:
            out[arg.arg] = ast.literal_eval(d)
    return out


N = 4


def skeleton():
    parents, rest, lengths = chain(N)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(N):
        sk.set_joint(b, "spherical")
    return sk


def required_args(sk):
    pose = np.asarray(sk.rest_pose())
    t = np.array([0.5, 3.0, 0.5, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    return {
        "set_joint": (1,), "dofs": (), "rest_pose": (), "fk": (pose,), "tails": (pose,),
        "heads": (pose,), "fk_batch": (pose,), "jacobian": (pose, [N - 1]),
        "ik": ([{"bone": N - 1}],),
        "basis_from_matrices": (np.asarray(sk.fk(pose)), [0], pose.copy()),
    }


def ik_required_args(sk):
    pose = np.asarray(sk.rest_pose())
    t = np.array([0.5, 3.0, 0.5, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    return {"solve": (t,), "solve_frames": (t, pose)}


def test_module_constants_of_the_stub_exist():
    names = [n.target.id for n in stub_tree().body if isinstance(n, ast.AnnAssign)]
    assert {"POSE_STRIDE", "TARGET_STRIDE", "STATS_STRIDE", "SOLVERS", "INHERIT_SCALE"} <= set(names)
    for name in names:
        assert hasattr(_marey, name), name


@pytest.mark.parametrize("name", sorted(set(methods(stub_class("Skeleton"))) - {"__init__"}))
def test_every_stub_method_accepts_the_stub_keywords_and_defaults(name):
    sk = skeleton()
    fn = methods(stub_class("Skeleton"))[name]
    args = required_args(sk)[name]
    kwargs = keyword_defaults(fn)
    # Positional parameters given positionally above are not repeated as keywords.
    positional = [a.arg for a in fn.args.args[1:]][:len(args)]
    for p in positional:
        kwargs.pop(p, None)
    with_defaults = getattr(sk, name)(*args, **kwargs)
    # The stub's defaults are the real ones: spelling them out changes nothing, neither the
    # result nor the Skeleton's state (a fresh Skeleton, since set_joint changes it).
    sk2 = skeleton()
    without = getattr(sk2, name)(*required_args(sk2)[name])
    assert same_result(with_defaults, without), (name, kwargs, with_defaults, without)
    assert sk.dofs() == sk2.dofs() and sk.n_dofs == sk2.n_dofs


def same_result(a, b):
    """Equal values: buffers elementwise, dicts and results field by field (the fields the stub
    annotates), except that freshly made buffers are compared by content."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_result(a[k], b[k]) for k in a)
    if type(a).__name__ in ("SolveResult", "FramesResult"):
        # Solve times (seconds, and the stats column holding them) differ from run to run.
        fields = set(annotated(stub_class(type(a).__name__))) - {"seconds", "stats"}
        return type(b) is type(a) and all(same_result(getattr(a, f), getattr(b, f))
                                          for f in fields)
    if type(a).__name__ == "IK":
        return type(b) is type(a) and a.options == b.options and a.n_goals == b.n_goals
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same_result(x, y) for x, y in zip(a, b))
    if a is None or isinstance(a, (bool, int, float, str)):
        return a == b
    x, y = np.asarray(a), np.asarray(b)
    return x.shape == y.shape and np.array_equal(x, y)


def test_constructor_accepts_the_stub_keywords_and_defaults():
    fn = methods(stub_class("Skeleton"))["__init__"]
    kwargs = keyword_defaults(fn)
    assert {"connected", "inherit_rotation", "inherit_scale", "local_location",
            "names"} <= set(kwargs)
    parents, rest, lengths = chain(N)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths, **kwargs)
    assert sk.n_bones == N


@pytest.mark.parametrize("name", sorted(methods(stub_class("IK"))))
def test_every_ik_stub_method_accepts_the_stub_keywords_and_defaults(name):
    sk = skeleton()
    fn = methods(stub_class("IK"))[name]
    args = ik_required_args(sk)[name]
    kwargs = keyword_defaults(fn)
    for p in [a.arg for a in fn.args.args[1:]][:len(args)]:
        kwargs.pop(p, None)
    with_defaults = getattr(sk.ik([{"bone": N - 1}]), name)(*args, **kwargs)
    without = getattr(sk.ik([{"bone": N - 1}]), name)(*args)
    assert same_result(with_defaults, without), (name, kwargs)


def test_ik_options_of_the_stub_are_the_modules():
    """The option table of the stub (the comment block above class IK) names every option of
    IK_OPTIONS, in order, and each is accepted by the module."""
    text = open(STUB).read()
    block = text[text.index("IK_OPTIONS: Tuple"):]
    table = text[text.index("# The keyword options of Skeleton.ik()"):text.index("IK_OPTIONS: Tuple")]
    documented = [line.split(":")[0].strip("# ").strip() for line in table.splitlines()
                  if line.startswith("#   ") and ":" in line]
    assert documented == list(_marey.IK_OPTIONS) and block
    sk = skeleton()
    ik = sk.ik([{"bone": N - 1}])
    for name, value in ik.options.items():
        if name != "prefer":                              # a name, or 'pose' for a buffer
            sk.ik([{"bone": N - 1}], **{name: value})


def test_annotated_attributes_exist():
    sk = skeleton()
    for attr in annotated(stub_class("Skeleton")):
        assert hasattr(sk, attr), attr
    t = np.array([0.5, 3.0, 0.5, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    ik = sk.ik([{"bone": N - 1}])
    for attr in annotated(stub_class("IK")):
        assert hasattr(ik, attr), attr
    r = ik.solve(t)
    for attr in annotated(stub_class("SolveResult")):
        assert hasattr(r, attr), attr
    fr = ik.solve_frames(t, sk.rest_pose())
    for attr in annotated(stub_class("FramesResult")):
        assert hasattr(fr, attr), attr
