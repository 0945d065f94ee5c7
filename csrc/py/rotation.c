/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * rotation.c -- the scalar rotation functions of rotation.h: quaternions, axis-angle and the
 * exponential map, Euler angles; the constant EULER_ORDERS.
 *
 * Scalar functions take any sequences (tuples, lists, mathutils objects, numpy rows) and return
 * tuples. Every name and argument name is the one of addon/_marey.pyi.
 */
#include "common.h"

#include <stdio.h>

#include "rotation.h"

/* The shape of a scalar argument or result. */
enum { K_VEC3 = 3, K_QUAT = 4, K_MAT3 = 9 };

static int parse_kind(const char *func, const char *name, PyObject *obj, int kind, double *out)
{
    if (kind == K_MAT3)
        return mrpy_parse_mat3(func, name, obj, out);
    return mrpy_parse_vec(func, name, obj, out, kind);
}

static PyObject *build_kind(int kind, const double *v)
{
    if (kind == K_MAT3)
        return mrpy_tuple_from_mat3(v);
    return mrpy_tuple_from_doubles(v, kind);
}


/* The failure of a scalar core call with one checked input `in` of shape `kind`, named `name`:
 * mrpy_raise_matrix for a matrix, mrpy_raise_scalar (naming it if it is a non-unit quaternion)
 * otherwise. */
static PyObject *raise_input(const char *func, mr_status st, int kind, const char *name,
                             const double *in)
{
    if (kind == K_MAT3)
        return mrpy_raise_matrix(func, st, name, NULL);
    const double *qs[1] = {in};
    const char *names[1] = {name};
    return mrpy_raise_scalar(func, st, kind == K_QUAT, names, qs);
}

static PyObject *make_euler_orders(void)
{
    PyObject *t = PyTuple_New(MR_EULER_COUNT);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < MR_EULER_COUNT; i++) {
        PyObject *s = PyUnicode_FromString(mr_euler_order_name((mr_euler_order)i));
        if (s == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, i, s);
    }
    return t;
}

/* --- one argument in, one result out --------------------------------------------------------- */

typedef mr_status (*unary_fn)(const double *in, double *out);

static PyObject *call_unary(const char *func, const char *arg, int in_kind, int out_kind,
                            unary_fn fn, PyObject *args, PyObject *kwargs)
{
    char *kwlist[] = {(char *)arg, NULL};
    PyObject *obj;
    if (!mrpy_parse_args(func, args, kwargs, "O", kwlist, &obj))
        return NULL;
    double in[9], out[9];
    if (parse_kind(func, arg, obj, in_kind, in) < 0)
        return NULL;
    mr_status st = fn(in, out);
    if (st != MR_OK)
        return raise_input(func, st, in_kind, arg, in);
    return build_kind(out_kind, out);
}

#define UNARY(pyname, arg, in_kind, out_kind, fn)                                              \
    static PyObject *py_##pyname(PyObject *self, PyObject *args, PyObject *kwargs)             \
    {                                                                                          \
        (void)self;                                                                            \
        return call_unary(#pyname, arg, in_kind, out_kind, fn, args, kwargs);                  \
    }

/* The inline helpers cannot fail: wrap them as unary_fn. */
static mr_status conjugate_fn(const double *q, double *out)
{
    mr_quat_conjugate(q, out);
    return MR_OK;
}

UNARY(quat_conjugate, "q", K_QUAT, K_QUAT, conjugate_fn)
UNARY(quat_inverse, "q", K_QUAT, K_QUAT, mr_quat_inverse)
UNARY(quat_normalize, "q", K_QUAT, K_QUAT, mr_quat_normalize)
UNARY(quat_to_matrix, "q", K_QUAT, K_MAT3, mr_quat_to_mat3)
UNARY(matrix_to_quat, "m", K_MAT3, K_QUAT, mr_mat3_to_quat)
UNARY(quat_exp, "q", K_QUAT, K_QUAT, mr_quat_exp)
UNARY(quat_log, "q", K_QUAT, K_QUAT, mr_quat_log)
UNARY(rotvec_to_matrix, "v", K_VEC3, K_MAT3, mr_rotvec_to_mat3)
UNARY(matrix_to_rotvec, "m", K_MAT3, K_VEC3, mr_mat3_to_rotvec)
UNARY(rotvec_to_quat, "v", K_VEC3, K_QUAT, mr_rotvec_to_quat)
UNARY(quat_to_rotvec, "q", K_QUAT, K_VEC3, mr_quat_to_rotvec)

static PyObject *py_quat_norm(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", NULL};
    PyObject *oq;
    double q[4];
    if (!mrpy_parse_args("quat_norm", args, kwargs, "O", kwlist, &oq) ||
        mrpy_parse_vec("quat_norm", "q", oq, q, 4) < 0)
        return NULL;
    return PyFloat_FromDouble(mr_quat_norm(q));
}

/* --- two quaternions in ----------------------------------------------------------------------- */

/* Parses (a, b) as two quaternions named by kwlist. */
static int parse_two_quats(const char *func, char **kwlist, PyObject *args, PyObject *kwargs,
                           double a[4], double b[4])
{
    PyObject *oa, *ob;
    if (!mrpy_parse_args(func, args, kwargs, "OO", kwlist, &oa, &ob))
        return -1;
    if (mrpy_parse_vec(func, kwlist[0], oa, a, 4) < 0 ||
        mrpy_parse_vec(func, kwlist[1], ob, b, 4) < 0)
        return -1;
    return 0;
}

static PyObject *py_quat_mul(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4], out[4];
    if (parse_two_quats("quat_mul", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    mr_quat_mul(a, b, out);
    return mrpy_tuple_from_doubles(out, 4);
}

static PyObject *py_quat_dot(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4];
    if (parse_two_quats("quat_dot", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    return PyFloat_FromDouble(mr_quat_dot(a, b));
}

static PyObject *py_quat_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4], angle;
    if (parse_two_quats("quat_angle", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    mr_status st = mr_quat_angle(a, b, &angle);
    if (st != MR_OK) {
        const double *qs[2] = {a, b};
        const char *names[2] = {"a", "b"};
        return mrpy_raise_scalar("quat_angle", st, 2, names, qs);
    }
    return PyFloat_FromDouble(angle);
}

static PyObject *py_quat_rotate(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", "v", NULL};
    PyObject *oq, *ov;
    double q[4], v[3], out[3];
    if (!mrpy_parse_args("quat_rotate", args, kwargs, "OO", kwlist, &oq, &ov) ||
        mrpy_parse_vec("quat_rotate", "q", oq, q, 4) < 0 ||
        mrpy_parse_vec("quat_rotate", "v", ov, v, 3) < 0)
        return NULL;
    mr_status st = mr_quat_rotate(q, v, out);
    if (st != MR_OK)
        return raise_input("quat_rotate", st, K_QUAT, "q", q);
    return mrpy_tuple_from_doubles(out, 3);
}

static PyObject *py_quat_pow(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", "t", NULL};
    PyObject *oq, *ot;
    double q[4], t, out[4];
    if (!mrpy_parse_args("quat_pow", args, kwargs, "OO", kwlist, &oq, &ot) ||
        mrpy_parse_vec("quat_pow", "q", oq, q, 4) < 0 ||
        mrpy_parse_double("quat_pow", "t", ot, &t) < 0)
        return NULL;
    mr_status st = mr_quat_pow(q, t, out);
    if (st != MR_OK)
        return raise_input("quat_pow", st, K_QUAT, "q", q);
    return mrpy_tuple_from_doubles(out, 4);
}

/* --- axis-angle ------------------------------------------------------------------------------ */

static int parse_axis_angle(const char *func, PyObject *args, PyObject *kwargs, double axis[3],
                            double *angle)
{
    static char *kwlist[] = {"axis", "angle", NULL};
    PyObject *oa, *ot;
    if (!mrpy_parse_args(func, args, kwargs, "OO", kwlist, &oa, &ot))
        return -1;
    if (mrpy_parse_vec(func, "axis", oa, axis, 3) < 0 ||
        mrpy_parse_double(func, "angle", ot, angle) < 0)
        return -1;
    return 0;
}

/* axis_angle_to_quat / axis_angle_to_matrix: (axis, angle). */
static PyObject *axis_angle_to(const char *func, int out_kind, PyObject *args, PyObject *kwargs)
{
    double axis[3], angle, out[9];
    if (parse_axis_angle(func, args, kwargs, axis, &angle) < 0)
        return NULL;
    mr_status st = (out_kind == K_MAT3) ? mr_axis_angle_to_mat3(axis, angle, out)
                                        : mr_axis_angle_to_quat(axis, angle, out);
    if (st != MR_OK)
        return mrpy_raise_status(func, st, "axis");
    return build_kind(out_kind, out);
}

static PyObject *py_axis_angle_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return axis_angle_to("axis_angle_to_quat", K_QUAT, args, kwargs);
}

static PyObject *py_axis_angle_to_matrix(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return axis_angle_to("axis_angle_to_matrix", K_MAT3, args, kwargs);
}

static PyObject *py_rodrigues(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"axis", "angle", "v", NULL};
    PyObject *oa, *ot, *ov;
    double axis[3], angle, v[3], out[3];
    if (!mrpy_parse_args("rodrigues", args, kwargs, "OOO", kwlist, &oa, &ot, &ov) ||
        mrpy_parse_vec("rodrigues", "axis", oa, axis, 3) < 0 ||
        mrpy_parse_double("rodrigues", "angle", ot, &angle) < 0 ||
        mrpy_parse_vec("rodrigues", "v", ov, v, 3) < 0)
        return NULL;
    mr_status st = mr_axis_angle_rotate(axis, angle, v, out);
    if (st != MR_OK)
        return mrpy_raise_status("rodrigues", st, "axis");
    return mrpy_tuple_from_doubles(out, 3);
}

/* (axis, angle) results: ((x, y, z), angle). */
static PyObject *build_axis_angle(const double axis[3], double angle)
{
    return Py_BuildValue("((ddd)d)", axis[0], axis[1], axis[2], angle);
}

/* quat_to_axis_angle / matrix_to_axis_angle: (q) or (m). */
static PyObject *to_axis_angle(const char *func, int in_kind, PyObject *args, PyObject *kwargs)
{
    static char *kwlist_m[] = {"m", NULL};
    static char *kwlist_q[] = {"q", NULL};
    char **kwlist = (in_kind == K_MAT3) ? kwlist_m : kwlist_q;
    PyObject *oin;
    double in[9], axis[3], angle;
    if (!mrpy_parse_args(func, args, kwargs, "O", kwlist, &oin) ||
        parse_kind(func, kwlist[0], oin, in_kind, in) < 0)
        return NULL;
    mr_status st = (in_kind == K_MAT3) ? mr_mat3_to_axis_angle(in, axis, &angle)
                                       : mr_quat_to_axis_angle(in, axis, &angle);
    if (st != MR_OK)
        return raise_input(func, st, in_kind, kwlist[0], in);
    return build_axis_angle(axis, angle);
}

static PyObject *py_quat_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return to_axis_angle("quat_to_axis_angle", K_QUAT, args, kwargs);
}

static PyObject *py_matrix_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return to_axis_angle("matrix_to_axis_angle", K_MAT3, args, kwargs);
}

/* --- Euler angles ---------------------------------------------------------------------------- */

/* euler_to_matrix / euler_to_quat: (angles, order='XYZ'). */
static PyObject *euler_to(const char *func, int out_kind, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"angles", "order", NULL};
    PyObject *oe, *oo = NULL;
    double e[3], out[9];
    mr_euler_order order;
    if (!mrpy_parse_args(func, args, kwargs, "O|O", kwlist, &oe, &oo) ||
        mrpy_parse_vec(func, "angles", oe, e, 3) < 0 || mrpy_parse_order(func, oo, &order) < 0)
        return NULL;
    mr_status st = (out_kind == K_MAT3) ? mr_euler_to_mat3(e, order, out)
                                        : mr_euler_to_quat(e, order, out);
    if (st != MR_OK)
        return mrpy_raise_status(func, st, NULL);
    return build_kind(out_kind, out);
}

static PyObject *py_euler_to_matrix(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_to("euler_to_matrix", K_MAT3, args, kwargs);
}

static PyObject *py_euler_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_to("euler_to_quat", K_QUAT, args, kwargs);
}

/* matrix_to_euler / quat_to_euler / matrix_to_euler_info: (m or q, order='XYZ', compat=None);
 * `info` adds the gimbal-lock flag: ((a, b, c), locked). */
static PyObject *euler_from(const char *func, int in_kind, int info, PyObject *args,
                            PyObject *kwargs)
{
    static char *kwlist_m[] = {"m", "order", "compat", NULL};
    static char *kwlist_q[] = {"q", "order", "compat", NULL};
    char **kwlist = (in_kind == K_MAT3) ? kwlist_m : kwlist_q;
    PyObject *oin, *oo = NULL, *oc = NULL;
    double in[9], compat[3], e[3];
    mr_euler_order order;
    int gimbal = 0;
    if (!mrpy_parse_args(func, args, kwargs, "O|OO", kwlist, &oin, &oo, &oc) ||
        parse_kind(func, kwlist[0], oin, in_kind, in) < 0 || mrpy_parse_order(func, oo, &order) < 0)
        return NULL;
    int has_compat = mrpy_parse_opt_vec(func, "compat", oc, compat, 3);
    if (has_compat < 0)
        return NULL;
    const double *cp = has_compat ? compat : NULL;
    mr_status st = (in_kind == K_MAT3) ? mr_mat3_to_euler(in, order, cp, e, &gimbal)
                                       : mr_quat_to_euler(in, order, cp, e, &gimbal);
    if (st != MR_OK)
        return raise_input(func, st, in_kind, kwlist[0], in);
    if (info)
        return Py_BuildValue("((ddd)O)", e[0], e[1], e[2], gimbal ? Py_True : Py_False);
    return mrpy_tuple_from_doubles(e, 3);
}

static PyObject *py_matrix_to_euler(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("matrix_to_euler", K_MAT3, 0, args, kwargs);
}

static PyObject *py_quat_to_euler(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("quat_to_euler", K_QUAT, 0, args, kwargs);
}

static PyObject *py_matrix_to_euler_info(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("matrix_to_euler_info", K_MAT3, 1, args, kwargs);
}

static PyObject *py_quat_to_euler_info(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("quat_to_euler_info", K_QUAT, 1, args, kwargs);
}

static PyObject *py_euler_compatible(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"angles", "order", "compat", NULL};
    const char *func = "euler_compatible";
    PyObject *oe, *oo, *oc;
    double e[3], compat[3], out[3];
    mr_euler_order order;
    if (!mrpy_parse_args(func, args, kwargs, "OOO", kwlist, &oe, &oo, &oc) ||
        mrpy_parse_vec(func, "angles", oe, e, 3) < 0 || mrpy_parse_order(func, oo, &order) < 0 ||
        mrpy_parse_vec(func, "compat", oc, compat, 3) < 0)
        return NULL;
    mr_status st = mr_euler_compatible(e, order, compat, out);
    if (st != MR_OK)
        return mrpy_raise_status(func, st, NULL);
    return mrpy_tuple_from_doubles(out, 3);
}


/* The family's constant EULER_ORDERS. */
int mrpy_rotation_exec(PyObject *module)
{
    PyObject *orders = make_euler_orders();
    if (orders == NULL)
        return -1;
    int rc = PyModule_AddObjectRef(module, "EULER_ORDERS", orders);
    Py_DECREF(orders);
    return rc;
}

PyMethodDef mrpy_rotation_methods[] = {
    MRPY_FN(quat_mul, "quat_mul($module, a, b)\n--\n\n"
               "Return the product a b: as rotations, b first, then a."),
    MRPY_FN(quat_conjugate, "quat_conjugate($module, q)\n--\n\n"
               "Return (w, -x, -y, -z)."),
    MRPY_FN(quat_inverse, "quat_inverse($module, q)\n--\n\n"
               "Return q* / |q|^2; ValueError for a zero q."),
    MRPY_FN(quat_norm, "quat_norm($module, q)\n--\n\n"
               "Return |q|."),
    MRPY_FN(quat_dot, "quat_dot($module, a, b)\n--\n\n"
               "Return the 4D dot product of a and b."),
    MRPY_FN(quat_normalize, "quat_normalize($module, q)\n--\n\n"
               "Return q / |q|; ValueError for a zero q."),
    MRPY_FN(quat_rotate, "quat_rotate($module, q, v)\n--\n\n"
               "Return q v q^-1 for a unit q."),
    MRPY_FN(quat_to_matrix, "quat_to_matrix($module, q)\n--\n\n"
               "Return the rotation matrix (3 rows) of a unit q."),
    MRPY_FN(matrix_to_quat, "matrix_to_quat($module, m)\n--\n\n"
               "Return the unit quaternion (w >= 0) of a rotation matrix (3 rows)."),
    MRPY_FN(quat_exp, "quat_exp($module, q)\n--\n\n"
               "Return e^w (cos|v|, sin|v| v/|v|) for q = (w, v)."),
    MRPY_FN(quat_log, "quat_log($module, q)\n--\n\n"
               "Return (0, phi n) for a unit q = (cos phi, sin phi n), phi in [0, pi]."),
    MRPY_FN(quat_pow, "quat_pow($module, q, t)\n--\n\n"
               "Return q^t = exp(t log q) for a unit q."),
    MRPY_FN(quat_angle, "quat_angle($module, a, b)\n--\n\n"
               "Return the rotation angle between unit a and b, in [0, pi]."),
    MRPY_FN(axis_angle_to_quat, "axis_angle_to_quat($module, axis, angle)\n--\n\n"
               "Return the unit quaternion of a rotation by angle about axis."),
    MRPY_FN(quat_to_axis_angle, "quat_to_axis_angle($module, q)\n--\n\n"
               "Return ((x, y, z), angle) of a unit q, angle in [0, pi]."),
    MRPY_FN(axis_angle_to_matrix, "axis_angle_to_matrix($module, axis, angle)\n--\n\n"
               "Return the rotation matrix of angle about axis (Rodrigues)."),
    MRPY_FN(matrix_to_axis_angle, "matrix_to_axis_angle($module, m)\n--\n\n"
               "Return ((x, y, z), angle) of a rotation matrix, angle in [0, pi]."),
    MRPY_FN(rotvec_to_matrix, "rotvec_to_matrix($module, v)\n--\n\n"
               "Return exp([v]x), v = theta n."),
    MRPY_FN(matrix_to_rotvec, "matrix_to_rotvec($module, m)\n--\n\n"
               "Return the rotation vector theta n of a rotation matrix, theta in [0, pi]."),
    MRPY_FN(rotvec_to_quat, "rotvec_to_quat($module, v)\n--\n\n"
               "Return the unit quaternion of the rotation vector v."),
    MRPY_FN(quat_to_rotvec, "quat_to_rotvec($module, q)\n--\n\n"
               "Return the rotation vector theta n of a unit q, theta in [0, pi]."),
    MRPY_FN(rodrigues, "rodrigues($module, axis, angle, v)\n--\n\n"
               "Return v rotated by angle about axis."),
    MRPY_FN(euler_to_matrix, "euler_to_matrix($module, angles, order='XYZ')\n--\n\n"
               "Return the rotation matrix of Euler angles ('XYZ' = Rz Ry Rx)."),
    MRPY_FN(matrix_to_euler, "matrix_to_euler($module, m, order='XYZ', compat=None)\n--\n\n"
               "Return Euler angles of a rotation matrix, closest to compat if given."),
    MRPY_FN(euler_to_quat, "euler_to_quat($module, angles, order='XYZ')\n--\n\n"
               "Return the unit quaternion of Euler angles."),
    MRPY_FN(quat_to_euler, "quat_to_euler($module, q, order='XYZ', compat=None)\n--\n\n"
               "Return Euler angles of a unit q, closest to compat if given."),
    MRPY_FN(matrix_to_euler_info,
            "matrix_to_euler_info($module, m, order='XYZ', compat=None)\n--\n\n"
               "Return ((a, b, c), gimbal_locked) of a rotation matrix."),
    MRPY_FN(quat_to_euler_info, "quat_to_euler_info($module, q, order='XYZ', compat=None)\n--\n\n"
               "Return ((a, b, c), gimbal_locked) of a unit q."),
    MRPY_FN(euler_compatible, "euler_compatible($module, angles, order, compat)\n--\n\n"
               "Return the triple closest to compat that gives the same rotation."),
    {NULL, NULL, 0, NULL}
};
