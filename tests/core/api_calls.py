# SPDX-License-Identifier: GPL-3.0-or-later
"""One valid call of every function and method of _marey, as data: (positional args, keyword
args) by name. A helper module (not a test file): the leak tests, the hostile-input tests and
the fuzz layer (tests/fuzz) derive their calls from it, so a new function is added once.

Every value is a float, an int, a str, a tuple of floats (a sequence argument), a tuple of
tuples (a matrix), an array('d') (a buffer) or a list of dicts (goals): the kinds the hostile
tests know how to replace with something worse.
"""
import math
from array import array

import _marey as mr

Q = (0.5, 0.5, 0.5, 0.5)
Q1 = (math.cos(0.4), 0.0, math.sin(0.4), 0.0)
V = (0.1, -0.2, 0.3)
E = (0.3, 1.2, -0.7)
M = mr.quat_to_matrix(Q)
TIMES = (0.0, 1.0, 2.5, 3.0)
VALUES = (0.0, 2.0, -1.0, 0.5)
CONSTRAINTS = ((0.0, 0.0, 1.0), (1.0, 0.0, 2.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0))
BVH = (b"HIERARCHY\nROOT hip\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
       b"Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\n"
       b"Frames: 2\nFrame Time: 0.04\n0 0 0 0 0 0\n1 0 0 10 20 30\n")


def f64(values, times=1):
    return array("d", tuple(values) * times)


def module_calls():
    """{function name: (args, kwargs)}: fresh buffers on every call (some functions write)."""
    qb, q1b, tb = f64(Q, 8), f64(Q1, 8), f64([0.1 * i for i in range(8)])
    eb, mb = f64(E, 8), f64([x for row in M for x in row], 8)
    times, values, at = f64(TIMES), f64(VALUES), f64([-1.0, 0.5, 1.7, 2.9, 4.0])
    calls = {
        "quat_mul": ((Q, Q1), {}), "quat_conjugate": ((Q,), {}), "quat_inverse": ((Q,), {}),
        "quat_norm": ((Q,), {}), "quat_dot": ((Q, Q1), {}), "quat_normalize": ((Q,), {}),
        "quat_rotate": ((Q, V), {}), "quat_to_matrix": ((Q,), {}), "matrix_to_quat": ((M,), {}),
        "quat_exp": ((Q,), {}), "quat_log": ((Q,), {}), "quat_pow": ((Q, 0.3), {}),
        "quat_angle": ((Q, Q1), {}), "axis_angle_to_quat": ((V, 0.5), {}),
        "quat_to_axis_angle": ((Q,), {}), "axis_angle_to_matrix": ((V, 0.5), {}),
        "matrix_to_axis_angle": ((M,), {}), "rotvec_to_matrix": ((V,), {}),
        "matrix_to_rotvec": ((M,), {}), "rotvec_to_quat": ((V,), {}),
        "quat_to_rotvec": ((Q,), {}), "rodrigues": ((V, 0.5, V), {}),
        "euler_to_matrix": ((E, "ZXZ"), {}), "matrix_to_euler": ((M, "YXZ"), {"compat": E}),
        "euler_to_quat": ((E, "XYZ"), {}), "quat_to_euler": ((Q, "XYZ", E), {}),
        "matrix_to_euler_info": ((M, "XYZ"), {}), "quat_to_euler_info": ((Q, "ZYZ"), {}),
        "euler_compatible": ((E, "XYZ", V), {}), "lerp": ((V, E, 0.5), {}),
        "nlerp": ((Q, Q1, 0.5), {}), "slerp": ((Q, Q1, 0.5), {}),
        "slerp_pow": ((Q, Q1, 0.5), {}), "squad": ((Q, Q1, Q, Q1, 0.5), {}),
        "squad_control": ((Q, Q1, Q), {}), "hermite": ((0.0, 1.0, 2.0, 3.0, 0.5), {}),
        "hermite_derivative": ((0.0, 1.0, 2.0, 3.0, 0.5), {}),
        "cubic_from_constraints": ((CONSTRAINTS,), {}),
        "tangents": ((TIMES, VALUES, "cardinal", 0.5), {}),
        "hermite_to_bezier": ((0.0, 1.0, 2.0, 3.0, 4.0, 5.0), {}),
        "slerp_batch": ((qb, q1b, tb), {}), "euler_to_quat_batch": ((eb, "XZX"), {}),
        "quat_to_euler_batch": ((qb, "XYZ"), {"compat": E}),
        "quat_to_matrix_batch": ((qb,), {}), "matrix_to_quat_batch": ((mb,), {}),
        "track_eval": ((times, values, at, "cardinal", 0.5), {}),
        "quat_track_eval": ((times, f64(Q, 2) + f64(Q1, 2), at), {}),
        "quat_make_continuous": ((qb,), {}), "euler_track_to_quat": ((eb, "ZYX"), {}),
        "quat_track_to_euler": ((qb, "ZYX"), {"compat": E}),
    }
    # The kernels of other families, where the module has them (they are built on other
    # branches: an entry here must not require them).
    others = {
        "pose_quat_normalize": ((qb,), {}),
        "axis_angle_track_to_quat": ((f64((0.5, 0.0, 0.0, 1.0), 4),), {}),
        "quat_track_to_axis_angle": ((qb,), {"seed": (0.5, 0.0, 0.0, 1.0)}),
        "quat_track_to_euler_snap": ((qb, "XYZ"), {"compat": E}),
        "slerp_refine": ((f64((0.0, 1.0, 2.0, 3.0)), f64(Q, 2) + f64(Q1, 2), "QUATERNION", 0.01,
                          0.5, 4), {}),
        "merge_frames": ((f64((0.0, 1.0, 1.25, 3.0)), 0.5), {}),
        "read_bvh": ((BVH,), {}),
        "quat_mul_batch": ((qb, f64(Q1)), {"conjugate_a": True}),
        "quat_rotate_batch": ((qb, f64(V)), {}),
        "bvh_basis": (((("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                          "Yrotation"), ("Xrotation",)), f64((0.0, 1.0, 0.0, 0.0, 2.0, 0.0)),
                       f64((0.5, 1.0, 2.0, 10.0, 20.0, 30.0, -5.0), 2), 2, f64(Q, 2)),
                      {"scale": 0.5}),
    }
    calls.update({name: call for name, call in others.items() if hasattr(mr, name)})
    return calls


N_BONES = 4


def chain_arrays(n=N_BONES):
    """A straight chain along +Y, unit bones: (parents, rest as n*16 floats, lengths)."""
    rest = []
    for b in range(n):
        rest += [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, float(b), 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
                 1.0]
    return list(range(-1, n - 1)), f64(rest), [1.0] * n


def skeleton(n=N_BONES):
    parents, rest, lengths = chain_arrays(n)
    sk = mr.Skeleton(parents, rest, lengths, names=[f"b{b}" for b in range(n)])
    for b in range(n):
        sk.set_joint(b, "spherical")
    return sk


def target(n=N_BONES):
    """A reachable target for the chain's last tail (the chain bent a little)."""
    return f64([0.5, n - 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def skeleton_calls(sk):
    """{method name: (args, kwargs)} of a Skeleton of skeleton()."""
    n = sk.n_bones
    pose = f64(sk.rest_pose())
    goals = [{"bone": n - 1, "weight": 1.0, "chain": 0}]
    return {
        "set_joint": ((1, "spherical"), {"axis": (0.0, 0.0, 1.0), "lock": (False, False, False),
                                         "limits": ((-1.0, 1.0), None, None),
                                         "stiffness": (0.1, 0.0, 0.0)}),
        "dofs": ((), {}), "rest_pose": ((), {}), "fk": ((pose,), {}), "heads": ((pose,), {}),
        "tails": ((pose,), {}), "fk_batch": ((f64(pose, 3),), {}),
        "jacobian": ((pose, (n - 1, 1)), {"orientation": True}),
        "ik": ((goals,), {"tol": 1e-5, "max_iter": 50}),
    }


def ik_calls(sk):
    """{method name: (args, kwargs)} of sk.ik([{"bone": last}])."""
    pose = f64(sk.rest_pose())
    return {
        "solve": ((target(sk.n_bones), pose), {"tol": 1e-5, "max_iter": 50, "restarts": 1}),
        "solve_frames": ((f64(target(sk.n_bones), 3), pose), {"max_iter": 20,
                                                               "prefer_weight": 0.1}),
    }
