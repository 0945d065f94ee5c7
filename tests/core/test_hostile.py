# SPDX-License-Identifier: GPL-3.0-or-later
"""Hostile input (issue #7 item 7): what a hostile caller tries must give a TypeError,
ValueError or MemoryError whose message starts with the function's name; never a crash, never
memory it should not touch, never silent garbage. One test per case of the issue:

- sizes that overflow: sequences whose __len__ claims 2**61 + 1 items (or no valid size);
- Python callbacks run while a method parses its arguments (__float__, __index__, __bool__)
  that re-initialise the Skeleton, change its joints, or mutate the objects being read;
- `out` buffers that overlap an input;
- wrong error types: ints too large for a double or a C int, lone surrogates in names,
  CPython's own argument-parsing messages;
- finite but huge inputs (the core's fixes, seen through the module).

The calls come from api_calls (one valid call per function); each case replaces one argument.
The same cases, randomised, run under ASan and UBSan in tests/fuzz.
"""
import math
from array import array

import pytest

import _marey as mr
from api_calls import chain_arrays, f64, ik_calls, module_calls, skeleton, skeleton_calls, target

ALLOWED = (TypeError, ValueError, MemoryError)


def raises_named(name, call):
    """call() raises an allowed error whose message starts with "<name>(): "."""
    with pytest.raises(ALLOWED) as info:
        call()
    assert str(info.value).startswith(name + "(): "), (name, type(info.value), str(info.value))
    return info.value


def positions(args, kwargs):
    """Every (key, path) of an argument: key an int (positional) or str (keyword); path the
    index inside a tuple argument, or None for the argument itself."""
    items = list(enumerate(args)) + list(kwargs.items())
    for key, value in items:
        yield key, None, value
        if isinstance(value, tuple):
            for i, item in enumerate(value):
                yield key, i, item


def replaced(args, kwargs, key, path, new):
    args, kwargs = list(args), dict(kwargs)
    holder, k = (args, key) if isinstance(key, int) else (kwargs, key)
    if path is None:
        holder[k] = new
    else:
        seq = list(holder[k])
        seq[path] = new
        holder[k] = tuple(seq)
    return args, kwargs


def each_replacement(calls, accept, new):
    """(name, call) for every argument (or tuple item) that accept(value) selects, replaced."""
    for name, (args, kwargs) in sorted(calls.items()):
        for key, path, value in positions(args, kwargs):
            if accept(value):
                a, k = replaced(args, kwargs, key, path, new)
                yield f"{name}:{key}:{path}", name, a, k


# --- sizes that overflow ------------------------------------------------------------------------

class Big:
    """A sequence claiming `n` items, each 0.0: reading them all would take forever."""

    def __init__(self, n=2**61 + 1):
        self.n = n

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        if not 0 <= i < self.n:
            raise IndexError(i)
        return 0.0


@pytest.mark.parametrize("name,call", [("lerp", lambda: mr.lerp(Big(), Big(), 0.5)),
                                       ("lerp", lambda: mr.lerp((1.0, 2.0), Big(), 0.5)),
                                       ("tangents", lambda: mr.tangents(Big(), Big())),
                                       ("tangents", lambda: mr.tangents((0.0, 1.0), Big()))])
def test_a_sequence_claiming_2_61_items_is_a_memory_error_not_an_overflow(name, call):
    # The size computation n * 8 overflowed and parse_vec wrote past a tiny allocation.
    err = raises_named(name, call)
    assert isinstance(err, (MemoryError, ValueError))


SEQUENCE_ARGS = list(each_replacement(module_calls(), lambda v: isinstance(v, tuple), Big()))


@pytest.mark.parametrize("case,name,args,kwargs", SEQUENCE_ARGS, ids=[c[0] for c in SEQUENCE_ARGS])
def test_every_sequence_argument_refuses_a_huge_length(case, name, args, kwargs):
    raises_named(name, lambda: getattr(mr, name)(*args, **kwargs))


class BadLen(Big):
    def __len__(self):
        return self.n          # 2**70: CPython's OverflowError; -1: its ValueError


@pytest.mark.parametrize("n", [2**70, -1])
def test_a_len_that_is_no_size_names_the_function(n):
    raises_named("lerp", lambda: mr.lerp(BadLen(n), (1.0,), 0.5))
    raises_named("quat_mul", lambda: mr.quat_mul(BadLen(n), Q0))
    sk = skeleton()
    raises_named("Skeleton.jacobian", lambda: sk.jacobian(sk.rest_pose(), BadLen(n)))
    raises_named("Skeleton.ik", lambda: sk.ik(BadLen(n)))


Q0 = (1.0, 0.0, 0.0, 0.0)


def test_skeleton_sequences_refuse_a_huge_length():
    parents, rest, lengths = chain_arrays()
    raises_named("Skeleton", lambda: mr.Skeleton(Big(), rest, lengths))
    raises_named("Skeleton", lambda: mr.Skeleton(parents, rest, Big()))
    raises_named("Skeleton", lambda: mr.Skeleton(parents, rest, lengths, names=Big()))
    sk = skeleton()
    raises_named("Skeleton.jacobian", lambda: sk.jacobian(sk.rest_pose(), Big()))
    raises_named("Skeleton.ik", lambda: sk.ik(Big()))
    raises_named("Skeleton.set_joint", lambda: sk.set_joint(1, limits=Big()))


def test_a_sequence_whose_len_lies_is_read_up_to_its_len():
    # __len__ says 4 but __getitem__ never ends: reading stops at 4 (tuple(obj) would not).
    assert mr.quat_norm(Big(4)) == 0.0
    assert mr.lerp(Big(3), (1.0, 1.0, 1.0), 0.5) == (0.5, 0.5, 0.5)


# --- callbacks that re-initialise or mutate mid-call --------------------------------------------

class Hostile:
    """A number whose conversion (__float__, __index__, __bool__) first runs `attack`, then
    returns `value`; the attack's exception (a refusal) is recorded, not raised."""

    def __init__(self, value, attack):
        self.value, self.attack, self.refused = value, attack, []

    def _run(self):
        try:
            self.attack()
        except RuntimeError as e:
            self.refused.append(str(e))

    def __float__(self):
        self._run()
        return float(self.value)

    def __index__(self):
        self._run()
        return int(self.value)

    def __bool__(self):
        self._run()
        return bool(self.value)


def reinit(sk, n=7):
    parents, rest, lengths = chain_arrays(n)
    return lambda: sk.__init__(parents, rest, lengths)


def attacks(sk):
    """What a callback may try on the Skeleton it is an argument of."""
    return {"reinit": reinit(sk), "set_joint": lambda: sk.set_joint(0, "fixed")}


def method_cases():
    """(case, target kind, method, build args(sk, hostile)) for every numeric argument of every
    method that converts one (buffers run no Python code)."""
    cases = []
    sk = skeleton()
    for table, kind in ((skeleton_calls(sk), "skeleton"), (ik_calls(sk), "ik")):
        for name, (args, kwargs) in sorted(table.items()):
            for key, path, value in positions(args, kwargs):
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    cases.append((f"{kind}.{name}:{key}:{path}", kind, name, key, path, value))
            # The goal dicts: every numeric value.
            for key, value in enumerate(args):
                if isinstance(value, list):
                    for gk, gv in value[0].items():
                        cases.append((f"{kind}.{name}:goal {gk}", kind, name, key, gk, gv))
    return cases


METHOD_CASES = method_cases()


def call_with(sk, kind, name, key, path, hostile):
    table = skeleton_calls(sk) if kind == "skeleton" else ik_calls(sk)
    args, kwargs = table[name]
    if isinstance(path, str):                                  # a goal dict's value
        args = list(args)
        args[key] = [dict(args[key][0], **{path: hostile})]
    else:
        args, kwargs = replaced(args, kwargs, key, path, hostile)
    obj = sk if kind == "skeleton" else sk.ik([{"bone": sk.n_bones - 1}])
    return getattr(obj, name)(*args, **kwargs)


@pytest.mark.parametrize("attack", ["reinit", "set_joint"])
@pytest.mark.parametrize("case,kind,name,key,path,value", METHOD_CASES,
                         ids=[c[0] for c in METHOD_CASES])
def test_a_skeleton_never_changes_shape_while_its_methods_run(case, kind, name, key, path, value,
                                                              attack):
    sk = skeleton()
    before = (sk.n_bones, sk.dofs())
    hostile = Hostile(value, attacks(sk)[attack])
    try:
        call_with(sk, kind, name, key, path, hostile)
    except ALLOWED as e:
        prefix = "IK." if kind == "ik" else "Skeleton."
        assert str(e).startswith(prefix + name + "(): "), str(e)
    # The callback ran and its change was refused, with the reason.
    assert hostile.refused, case
    assert all("while a method of this Skeleton" in r for r in hostile.refused), hostile.refused
    if name != "set_joint":
        assert (sk.n_bones, sk.dofs()) == before


@pytest.mark.parametrize("attack", ["reinit", "set_joint"])
def test_a_solve_with_a_hostile_option_gives_the_result_of_a_plain_one(attack):
    sk = skeleton()
    t = target()
    plain = sk.ik([{"bone": 3}]).solve(t, max_iter=50)
    ik = sk.ik([{"bone": 3}])
    hostile = Hostile(50, attacks(sk)[attack])
    got = ik.solve(t, max_iter=hostile)
    assert hostile.refused and list(got.pose) == list(plain.pose)
    frames = ik.solve_frames(f64(t, 3), sk.rest_pose(), tol=Hostile(1e-5, attacks(sk)[attack]))
    assert frames.frames == 3 and sk.n_bones == 4


def test_skeleton_init_refuses_to_be_re_entered_from_its_own_arguments():
    parents, rest, lengths = chain_arrays(4)
    sk = mr.Skeleton(parents, rest, lengths)
    hostile = Hostile(1.0, reinit(sk, 9))
    sk.__init__(parents, rest, [hostile, 1.0, 1.0, 1.0])
    assert hostile.refused and sk.n_bones == 4


def test_an_ik_keeps_its_skeleton_alive_and_refuses_a_changed_one():
    sk = skeleton()
    ik = sk.ik([{"bone": 3}])
    reinit(sk, 2)()
    with pytest.raises(RuntimeError, match=r"^IK.solve\(\): the Skeleton was re-initialized"):
        ik.solve(target())
    del sk
    assert ik.skeleton.n_bones == 2


def test_a_second_solve_on_the_same_ik_from_a_callback_is_refused():
    sk = skeleton()
    ik = sk.ik([{"bone": 3}])
    nested = Hostile(20, lambda: ik.solve(target()))
    r = ik.solve(target(), max_iter=nested)
    assert nested.refused and nested.refused[0].startswith("IK.solve(): this IK is already")
    assert r.iterations <= 20


def test_a_sequence_emptied_while_it_is_read_is_read_as_it_was():
    q = [0.0, 0.0, 0.0, 1.0]
    q[0] = Hostile(0.0, q.clear)
    assert mr.quat_norm(q) == 1.0 and q == []
    e = [0.1, 0.2, 0.3]
    e[1] = Hostile(0.2, e.clear)
    assert mr.euler_to_quat(e, "XYZ") == mr.euler_to_quat((0.1, 0.2, 0.3), "XYZ")
    rows = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    rows[0][0] = Hostile(1.0, rows.clear)
    assert mr.matrix_to_quat(rows) == (1.0, 0.0, 0.0, 0.0)
    sk = skeleton()
    effectors = [3, 2]
    effectors[0] = Hostile(3, effectors.clear)
    assert len(sk.jacobian(sk.rest_pose(), effectors)) == 2 * 3 * sk.n_dofs


# --- overlapping out ------------------------------------------------------------------------------

def test_jacobian_refuses_an_out_overlapping_its_pose():
    # It was accepted and returned NaN: the Jacobian reads the pose while it writes out.
    sk = skeleton()
    rows = 3 * sk.n_dofs
    buf = f64([0.0] * max(rows, 10 * sk.n_bones))
    buf[:10 * sk.n_bones] = f64(sk.rest_pose())
    view = memoryview(buf)
    raises_named("Skeleton.jacobian", lambda: sk.jacobian(view[:10 * sk.n_bones], [3],
                                                          out=view[:rows]))


def test_fk_with_out_sharing_the_pose_buffer_computes_from_the_pose():
    # fk goes through a private scratch: an aliased out is handled, not garbage.
    sk = skeleton()
    pose = f64(sk.rest_pose()) + f64([0.0] * 6 * sk.n_bones)
    want = list(sk.fk(pose[:10 * sk.n_bones]))
    view = memoryview(pose)
    assert list(sk.fk(view[:10 * sk.n_bones], out=view)) == want


BATCH_OUT = [(name, args, kwargs) for name, (args, kwargs) in sorted(module_calls().items())
             if any(isinstance(a, array) for a in args) and name != "quat_make_continuous"]


@pytest.mark.parametrize("name,args,kwargs", BATCH_OUT, ids=[b[0] for b in BATCH_OUT])
def test_batch_outs_partly_overlapping_an_input_are_refused(name, args, kwargs):
    good = getattr(mr, name)(*args, **kwargs)
    # out shifted by one number into the first buffer argument.
    first = next(i for i, a in enumerate(args) if isinstance(a, array))
    big = array("d", args[first]) + array("d", [0.0] * (len(good) + 1))
    view = memoryview(big)
    args = list(args)
    args[first] = view[:len(args[first])]
    raises_named(name, lambda: getattr(mr, name)(*args, out=view[1:1 + len(good)], **kwargs))


# --- wrong error types ---------------------------------------------------------------------

HUGE_INT = 10**400           # no double holds it: CPython's conversion raises OverflowError
FLOAT_ARGS = list(each_replacement(module_calls(), lambda v: type(v) is float, HUGE_INT))


@pytest.mark.parametrize("case,name,args,kwargs", FLOAT_ARGS, ids=[c[0] for c in FLOAT_ARGS])
def test_an_int_too_large_for_a_double_is_a_value_error_naming_the_function(case, name, args,
                                                                          kwargs):
    err = raises_named(name, lambda: getattr(mr, name)(*args, **kwargs))
    assert type(err) is ValueError


@pytest.mark.parametrize("call,name", [
    (lambda sk: sk.ik([{"bone": 3}], max_iter=2**64), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3}]).solve(target(), restarts=2**64), "IK.solve"),
    (lambda sk: sk.ik([{"bone": 3}]).solve_frames(target(), sk.rest_pose(), max_iter=2**31),
     "IK.solve_frames"),
    (lambda sk: sk.ik([{"bone": 2**64}]), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3, "chain": 2**31}]), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3, "weight": HUGE_INT}]), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3}], tol=HUGE_INT), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3}], seed=2**64), "Skeleton.ik"),
    (lambda sk: sk.set_joint(2**64), "Skeleton.set_joint"),
    (lambda sk: sk.set_joint(1, stretch=HUGE_INT), "Skeleton.set_joint"),
    (lambda sk: sk.set_joint(1, axis=(HUGE_INT, 0, 1)), "Skeleton.set_joint"),
    (lambda sk: sk.jacobian(sk.rest_pose(), [2**64]), "Skeleton.jacobian"),
    (lambda sk: mr.Skeleton([-1, 2**64], f64([0.0] * 32), [1.0, 1.0]), "Skeleton"),
    (lambda sk: mr.Skeleton([-1, 0], f64([0.0] * 32), [1.0, HUGE_INT]), "Skeleton"),
], ids=lambda v: getattr(v, "__name__", v))
def test_ints_too_large_for_the_skeleton_and_ik_are_value_errors(call, name):
    err = raises_named(name, lambda: call(skeleton()))
    assert type(err) is ValueError


SURROGATE = "\ud800"         # a lone surrogate: no UTF-8 form
STR_ARGS = list(each_replacement(module_calls(), lambda v: isinstance(v, str), SURROGATE))


@pytest.mark.parametrize("case,name,args,kwargs", STR_ARGS, ids=[c[0] for c in STR_ARGS])
def test_a_lone_surrogate_in_a_name_is_a_value_error_naming_the_function(case, name, args,
                                                                       kwargs):
    err = raises_named(name, lambda: getattr(mr, name)(*args, **kwargs))
    assert type(err) is ValueError and "unknown" in str(err)


@pytest.mark.parametrize("call,name", [
    (lambda sk: sk.set_joint(1, SURROGATE), "Skeleton.set_joint"),
    (lambda sk: sk.set_joint(1, limit_model=SURROGATE), "Skeleton.set_joint"),
    (lambda sk: sk.ik([{"bone": 3}], method=SURROGATE), "Skeleton.ik"),
    (lambda sk: sk.ik([{"bone": 3}]).solve(target(), prefer=SURROGATE), "IK.solve"),
    (lambda sk: sk.ik([{"bone": 3, SURROGATE: 1}]), "Skeleton.ik"),
    (lambda sk: mr.Skeleton(*chain_arrays(2), inherit_scale=[SURROGATE, "FULL"]), "Skeleton"),
], ids=lambda v: getattr(v, "__name__", v))
def test_lone_surrogates_in_skeleton_and_ik_names_are_value_errors(call, name):
    err = raises_named(name, lambda: call(skeleton()))
    assert type(err) is ValueError


@pytest.mark.parametrize("name", sorted(module_calls()))
def test_argument_parsing_errors_start_with_the_function_name(name):
    f = getattr(mr, name)
    args, kwargs = module_calls()[name]
    raises_named(name, lambda: f(*args, *([0.0] * 8), **kwargs))          # too many
    raises_named(name, lambda: f(*args, bogus=1, **kwargs))                # unknown keyword
    raises_named(name, lambda: f(*args, **{SURROGATE: 1}, **kwargs))      # unencodable keyword
    raises_named(name, lambda: f())                                        # missing


@pytest.mark.parametrize("name", sorted(skeleton_calls(skeleton())))
def test_skeleton_method_argument_errors_start_with_skeleton_method(name):
    sk = skeleton()
    args, kwargs = skeleton_calls(sk)[name]
    f = getattr(sk, name)
    raises_named("Skeleton." + name, lambda: f(*args, *([0.0] * 8), **kwargs))
    raises_named("Skeleton." + name, lambda: f(*args, bogus=1, **kwargs))
    if args:
        raises_named("Skeleton." + name, lambda: f())


@pytest.mark.parametrize("name", sorted(ik_calls(skeleton())))
def test_ik_method_argument_errors_start_with_ik_method(name):
    sk = skeleton()
    args, kwargs = ik_calls(sk)[name]
    f = getattr(sk.ik([{"bone": 3}]), name)
    raises_named("IK." + name, lambda: f(*args, *([0.0] * 8), **kwargs))
    raises_named("IK." + name, lambda: f(*args, bogus=1, **kwargs))
    raises_named("IK." + name, lambda: f())


def test_skeleton_constructor_argument_errors_start_with_skeleton():
    parents, rest, lengths = chain_arrays(2)
    raises_named("Skeleton", lambda: mr.Skeleton(parents, rest))
    raises_named("Skeleton", lambda: mr.Skeleton(parents, rest, lengths, conected=None))


# --- finite but huge inputs (the core's fixes) ----------------------------------------------

HUGE_FINITE = [
    ("rotvec_to_quat", lambda: mr.rotvec_to_quat((1e160, 1e160, 0.0))),
    ("rotvec_to_matrix", lambda: mr.rotvec_to_matrix((1e160, 1e160, 0.0))),
    ("quat_pow", lambda: mr.quat_pow((0.5, 0.5, 0.5, 0.5), -1e308)),
    ("hermite_to_bezier", lambda: mr.hermite_to_bezier(-1e308, 1.0, 1e308, 1e308, 1.0, 1.0)),
    ("track_eval", lambda: mr.track_eval(f64([-1e308, 1e308]), f64([0.0, 1.0]),
                                         f64([0.0, 1e308, -1e308]))),
]


def finite(x):
    if isinstance(x, (tuple, list, array)):
        return all(finite(v) for v in x)
    return math.isfinite(x)


# They returned NaN or inf silently; the core now scales or refuses them (issue #7 item 7).
@pytest.mark.parametrize("name,call", HUGE_FINITE, ids=[h[0] for h in HUGE_FINITE])
def test_huge_finite_inputs_give_a_finite_result_or_a_named_value_error(name, call):
    try:
        result = call()
    except ValueError as e:
        assert str(e).startswith(name + "(): ")
    else:
        assert finite(result), result
