# SPDX-License-Identifier: GPL-3.0-or-later
"""The fuzz layer (issue #7 item 7): every function and method of the sanitized _marey, called
with hostile arguments drawn by Hypothesis, must return or raise TypeError / ValueError /
MemoryError whose message starts with its name. A crash, an ASan or UBSan report (both abort
the process: see run.sh) or any other exception fails.

Hostile arguments: NaN, infinities, huge and subnormal floats, ints too large for a double or a
C int, lone surrogates, wrong types, sequences that claim 2**61 + 1 items or lie about their
length, buffers of every wrong length, format, contiguity and writability, `out` buffers that
overlap an input, goal dicts with unknown keys, and callbacks (__float__, __index__, __bool__,
__len__) that re-initialise the Skeleton, change its joints, solve on the same IK, empty the
list they are in, or raise mid-call. Half the calls start from a valid one (api_calls) with one
to three arguments replaced, so the checks after parsing are reached too.

Deterministic: derandomized Hypothesis (the seed is the test's name), no example database, a
fixed number of examples per function (MAREY_FUZZ_EXAMPLES, default 40).
"""
import math
import os
from array import array

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import _marey as mr
from api_calls import chain_arrays, ik_calls, module_calls, skeleton, skeleton_calls

EXAMPLES = int(os.environ.get("MAREY_FUZZ_EXAMPLES", "40"))
FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=EXAMPLES,
                suppress_health_check=list(HealthCheck))
ALLOWED = (TypeError, ValueError, MemoryError)
# A Skeleton or IK refuses, with RuntimeError, what would change it under a running method, and
# an IK whose Skeleton changed since it was built (both documented in the stub).
REFUSALS = ("while a method of this Skeleton", "this IK is already solving",
            "was re-initialized or one of its joints changed", "was not initialized")


class FuzzError(Exception):
    """Raised on purpose by a callback: it may propagate out of the call."""


class Context:
    """What the callbacks of one example attack: a Skeleton, an IK on it, the lists of the
    call's arguments."""

    def __init__(self):
        self.sk = skeleton()
        self.ik = self.sk.ik([{"bone": self.sk.n_bones - 1}])
        self.lists = []


CTX = Context()


def attack(kind):
    if kind == "reinit":
        parents, rest, lengths = chain_arrays(7)
        CTX.sk.__init__(parents, rest, lengths)
    elif kind == "set_joint":
        CTX.sk.set_joint(0, "fixed")
    elif kind == "solve":
        CTX.ik.solve(array("d", [0.5, 3.5, 0.5, 1, 0, 0, 0, 0, 0, 0]))
    elif kind == "clear":
        for lst in CTX.lists:
            lst.clear()
    elif kind == "raise":
        raise FuzzError("raised by a callback")


class Callback:
    """A number or sequence whose every conversion runs an attack first. A refusal of the
    attack (RuntimeError) is swallowed: the call under test must go on consistently."""

    def __init__(self, value, kind, length=3):
        self.value, self.kind, self.length = value, kind, length

    def _attack(self):
        try:
            attack(self.kind)
        except RuntimeError as e:
            assert any(r in str(e) for r in REFUSALS), str(e)

    def __float__(self):
        self._attack()
        return self.value

    def __index__(self):
        self._attack()
        return int(self.value) if math.isfinite(self.value) else 2**70

    def __bool__(self):
        self._attack()
        return self.value > 0

    def __len__(self):
        self._attack()
        return self.length

    def __getitem__(self, i):
        if not 0 <= i < self.length:
            raise IndexError(i)
        self._attack()
        return self.value


class Big:
    """Claims `n` items (2**61 + 1, or a lie), each 0.0, for as long as it is asked."""

    def __init__(self, n):
        self.n = n

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        if i < 0:
            raise IndexError(i)
        return 0.0


SPECIAL_FLOATS = [0.0, -0.0, 1.0, -1.0, 0.5, math.nan, math.inf, -math.inf, 1e308, -1e308,
                  1e160, 5e-324, 1e-300, 2.0 ** 63]
SPECIAL_INTS = [0, 1, -1, 3, 7, 2**31, -2**31 - 1, 2**63, 2**64, 10**400, -10**400]
NAMES = ["XYZ", "ZYZ", "xyz", "", "\ud800", "catmull_rom", "cardinal", "sdls", "ccd", "rest",
         "previous", "none", "spherical", "revolute", "box", "FULL", "bone", "a" * 300]
GOAL_KEYS = ["bone", "tail", "chain", "weight", "rotation", "orient_weight", "pole",
             "pole_angle", "stretch", "influence", "point", "bnoe", "\ud800"]
ATTACKS = ["reinit", "set_joint", "solve", "clear", "raise", "none"]

floats = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.floats())
ints = st.one_of(st.sampled_from(SPECIAL_INTS), st.integers(-10, 10))
callbacks = st.builds(Callback, floats, st.sampled_from(ATTACKS), st.integers(0, 5))
scalars = st.one_of(floats, ints, st.booleans(), st.none(), st.sampled_from(NAMES), callbacks)


@st.composite
def buffers(draw):
    values = draw(st.lists(floats, max_size=24))
    kind = draw(st.sampled_from(["d", "d", "d", "f", "bytes", "strided", "readonly"]))
    if kind == "f":
        return array("f", [v if math.isfinite(v) and abs(v) < 1e38 else 0.0 for v in values])
    if kind == "bytes":
        return bytes(8 * len(values))
    a = array("d", values)
    if kind == "strided":
        return memoryview(a)[::2]
    if kind == "readonly":
        return memoryview(a).toreadonly()
    return a


# Sequences that claim 2**61 + 1 items, or lie about their length (3 or 4, then endless).
huge = st.sampled_from([Big(2**61 + 1), Big(3), Big(4)])


def sequences(items):
    return st.one_of(st.lists(items, max_size=6), st.lists(items, max_size=6).map(tuple), huge)


goal_dicts = st.dictionaries(st.sampled_from(GOAL_KEYS), scalars, max_size=4)
# Each kind about equally likely at the top: a replaced argument is as often a huge sequence as
# a number, so 40 examples reach every kind on every function.
values = st.one_of(scalars, huge, buffers(), goal_dicts, sequences(st.one_of(scalars, huge)),
                   sequences(sequences(scalars)))


def check(name, call):
    """Runs call(); the outcome must be a result or an allowed error naming `name`."""
    try:
        return call()
    except FuzzError:
        return None
    except ALLOWED as e:
        assert str(e).startswith(name + "(): "), (name, type(e).__name__, str(e))
    except RuntimeError as e:
        assert name.startswith(("Skeleton", "IK.")) and any(r in str(e) for r in REFUSALS), \
            (name, str(e))
    except OSError:
        assert name.startswith("read_"), name   # a file reader given a name that is no file
    return None


@st.composite
def mutated(draw, valid):
    """A valid (args, kwargs) with one to three arguments (or items of them) replaced, or
    random arguments altogether."""
    args, kwargs = valid
    args, kwargs = list(args), dict(kwargs)
    if draw(st.integers(0, 4)) == 0:
        return draw(st.lists(values, max_size=6)), {}
    for _ in range(draw(st.integers(1, 3))):
        slots = list(range(len(args))) + list(kwargs)
        if not slots:
            break
        key = draw(st.sampled_from(slots))
        holder = args if isinstance(key, int) else kwargs
        old = holder[key]
        if isinstance(old, (tuple, list)) and old and draw(st.booleans()):
            seq = list(old)
            seq[draw(st.integers(0, len(seq) - 1))] = draw(values)
            holder[key] = seq
            CTX.lists.append(seq)
        elif isinstance(old, array) and draw(st.booleans()):
            # An out that overlaps this input buffer, shifted by a few numbers.
            view = memoryview(old)
            kwargs["out"] = view[draw(st.integers(0, max(0, len(old) - 1))):]
        else:
            holder[key] = draw(values)
    return args, kwargs


def fresh_context():
    CTX.__init__()


# --- module functions ------------------------------------------------------------------------

FUNCTIONS = sorted(n for n in dir(mr) if callable(getattr(mr, n)) and not n.startswith("_")
                   and not isinstance(getattr(mr, n), type))


@pytest.mark.parametrize("name", FUNCTIONS)
def test_module_function(name):
    valid = module_calls().get(name, ((), {}))

    @FUZZ
    @given(data=st.data())
    def run(data):
        fresh_context()
        args, kwargs = data.draw(mutated(valid))
        check(name, lambda: getattr(mr, name)(*args, **kwargs))

    run()


def consistent(sk, n_bones):
    """The Skeleton still works with the shape it had (unless the call re-initialised it)."""
    assert sk.n_bones == n_bones
    assert len(sk.fk(sk.rest_pose())) == 16 * n_bones


# The sweep: every argument (and every item of a sequence argument) of every valid call replaced
# by each of these in turn, so each hostile kind reaches each argument whatever Hypothesis draws.
def sweep_values():
    return [Big(2**61 + 1), Big(4), 10**400, -2**63 - 1, math.nan, math.inf, 1e308, "\ud800",
            None, [], array("d"), memoryview(bytes(8)), Callback(1.0, "reinit"),
            Callback(0.5, "set_joint"), Callback(0.5, "clear"), Callback(0.5, "raise"),
            Callback(math.nan, "solve")]


def sweep(name, valid, call):
    """Replaces each argument or item of `valid` by each sweep value; call(args, kwargs)."""
    args, kwargs = valid
    slots = [(k, None) for k in list(range(len(args))) + list(kwargs)]
    for k in list(range(len(args))) + list(kwargs):
        value = args[k] if isinstance(k, int) else kwargs[k]
        if isinstance(value, (tuple, list)):
            slots += [(k, i) for i in range(len(value))]
    for key, item in slots:
        for new in sweep_values():
            fresh_context()
            a, kw = list(args), dict(kwargs)
            holder = a if isinstance(key, int) else kw
            if item is None:
                holder[key] = new
            else:
                seq = list(holder[key])
                seq[item] = new
                holder[key] = seq
                CTX.lists.append(seq)
            call(a, kw)


@pytest.mark.parametrize("name", sorted(module_calls()))
def test_sweep_module_function(name):
    sweep(name, module_calls()[name],
          lambda a, kw: check(name, lambda: getattr(mr, name)(*a, **kw)))


def method_target(kind, name):
    """(object, valid call, name in messages) of a Skeleton or IK method, on the context."""
    if kind == "Skeleton":
        return CTX.sk, skeleton_calls(CTX.sk)[name], "Skeleton." + name
    return CTX.ik, ik_calls(CTX.sk)[name], "IK." + name


def call_method(kind, name, args, kwargs):
    """The method called with args, checked, and the Skeleton still consistent after."""
    obj, _, qualified = method_target(kind, name)
    n = CTX.sk.n_bones
    result = check(qualified, lambda: getattr(obj, name)(*args, **kwargs))
    consistent(CTX.sk, n)
    if result is not None and qualified == "IK.solve":
        assert len(result.pose) == 10 * n and len(result.goal_errors) == 1


METHODS = [("Skeleton", n) for n in sorted(skeleton_calls(skeleton()))] + \
          [("IK", n) for n in sorted(ik_calls(skeleton()))]


@pytest.mark.parametrize("kind,name", METHODS)
def test_sweep_method(kind, name):
    fresh_context()
    sweep(name, method_target(kind, name)[1],
          lambda a, kw: call_method(kind, name, a, kw))


def test_every_function_has_a_valid_call():
    """Functions missing from api_calls are still fuzzed, with random arguments only; this
    names them so that their valid call is added (the deep paths need one)."""
    missing = [n for n in FUNCTIONS if n not in module_calls()]
    assert len(missing) <= len(FUNCTIONS) // 4, missing


# --- Skeleton and IK --------------------------------------------------------------------------

@pytest.mark.parametrize("kind,name", METHODS)
def test_method(kind, name):
    @FUZZ
    @given(data=st.data())
    def run(data):
        fresh_context()
        args, kwargs = data.draw(mutated(method_target(kind, name)[1]))
        call_method(kind, name, args, kwargs)

    run()


CONSTRUCTOR = (chain_arrays(4), {"names": ("a", "b", "c", "d"), "inherit_scale": ("FULL",) * 4,
                                  "connected": (False, True, True, True)})


@FUZZ
@given(data=st.data())
def test_skeleton_constructor(data):
    fresh_context()
    args, kwargs = data.draw(mutated(CONSTRUCTOR))
    sk = check("Skeleton", lambda: mr.Skeleton(*args, **kwargs))
    if sk is not None:
        assert len(sk.rest_pose()) == 10 * sk.n_bones
    # Re-initialising the context's Skeleton with the same arguments: it either takes the new
    # shape entirely or keeps the old one.
    n = CTX.sk.n_bones
    check("Skeleton", lambda: CTX.sk.__init__(*args, **kwargs))
    parents = args[0] if args and isinstance(args[0], (list, tuple)) else ()
    assert CTX.sk.n_bones in (n, len(parents))
    assert len(CTX.sk.fk(CTX.sk.rest_pose())) == 16 * CTX.sk.n_bones
