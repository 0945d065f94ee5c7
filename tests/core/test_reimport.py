# SPDX-License-Identifier: GPL-3.0-or-later
"""Multi-phase init (PEP 489): the .so loaded twice gives two independent module objects, each
with its own state (its own array type reference), both working; and the module loads in a
sub-interpreter. Run in subprocesses so this test's imports do not touch the session's module.

With single-phase init the second load would return a copy of the first module's dict (the
same function objects bound to the first module), which the identity checks below catch.
"""
import os
import subprocess
import sys
import textwrap

import _marey

SO = _marey.__file__

TWICE = textwrap.dedent("""
    import importlib.util, sys
    from array import array

    def load(path):
        spec = importlib.util.spec_from_file_location("_marey", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    a = load(sys.argv[1])
    b = load(sys.argv[1])
    assert a is not b
    assert a.__dict__ is not b.__dict__
    assert a.slerp is not b.slerp
    assert a.slerp.__self__ is a and b.slerp.__self__ is b  # functions bound to their module
    assert a.EULER_ORDERS == b.EULER_ORDERS and len(a.EULER_ORDERS) == 12
    a.marker = 1
    assert not hasattr(b, "marker")
    q = (1.0, 0.0, 0.0, 0.0)
    assert a.quat_mul(q, q) == b.quat_mul(q, q) == q
    ra = a.quat_to_matrix_batch(array("d", q))
    rb = b.quat_to_matrix_batch(array("d", q))
    assert type(ra) is array and ra == rb
    del a  # b keeps working after the other module object is gone
    import gc; gc.collect()
    assert b.quat_to_matrix_batch(array("d", q)) == rb
    print("ok")
""")

SUBINTERPRETER = textwrap.dedent("""
    import sys
    import _xxsubinterpreters as interpreters  # CPython 3.11's private API, test-only
    sys.path.insert(0, sys.argv[1])
    import _marey
    code = (
        "import sys\\n"
        "sys.path.insert(0, %r)\\n"
        "import _marey\\n"
        "from array import array\\n"
        "assert _marey.slerp((1, 0, 0, 0), (0, 1, 0, 0), 0.0) == (1.0, 0.0, 0.0, 0.0)\\n"
        "assert len(_marey.quat_to_matrix_batch(array('d', [1, 0, 0, 0]))) == 9\\n"
    ) % sys.argv[1]
    for _ in range(2):
        interp = interpreters.create()
        interpreters.run_string(interp, code)
        interpreters.destroy(interp)
    assert _marey.quat_norm((3, 4, 0, 0)) == 5.0
    print("ok")
""")


def _run(script, arg):
    return subprocess.run([sys.executable, "-c", script, arg], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})


def test_loading_the_extension_twice_gives_independent_modules():
    r = _run(TWICE, SO)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_extension_loads_in_sub_interpreters():
    r = _run(SUBINTERPRETER, os.path.dirname(SO))
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
