/* SPDX-License-Identifier: GPL-3.0-or-later */
/* rotation_oracle.h -- what the rotation test programs (test_rotation.c, test_euler.c,
 * test_slerp.c) share: their tolerances, deterministic random numbers, and the independent
 * oracles (matrices multiplied out from elementary axis rotations, quaternion sandwich products,
 * the Euler storage permutation). Test-only; static inline so a program that uses only some
 * helpers compiles warning-free. */
#ifndef MAREY_TESTS_ROTATION_ORACLE_H
#define MAREY_TESTS_ROTATION_ORACLE_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "rotation.h"


/* Tolerances of these tests: a few hundred ulps of results of size ~1. */
#define TOL 1e-12
/* Round trips through atan2/sqrt chains: still far below anything single precision could hold. */
#define TOL_RT 1e-11
/* Bounds for results a handful of roundings from exact (DBL_EPSILON ~2.2e-16): ~4.5, ~9 and ~45
 * ulps of a unit-size value; the last for chains of trigonometric calls (acos, sin, exp/log). */
#define ULP_FEW 1e-15
#define ULP_FEW2 2e-15
#define ULP_CHAIN 1e-14
/* Below this angle (rad) the constant-speed check is skipped: the step angle h * ang is then
 * within a few ulps of mr_quat_angle's own rounding near 0. */
#define SPEED_MIN_ANGLE 1e-3

/* --- deterministic random numbers (xorshift64*) --- */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static inline double urand(void) /* [0, 1) */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static inline double srand_(double lo, double hi) { return lo + (hi - lo) * urand(); }

static inline void rand_quat(double q[4])
{
    double n;
    do {
        for (int i = 0; i < 4; i++)
            q[i] = srand_(-1.0, 1.0);
        n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 4; i++)
        q[i] /= n;
}

static inline void rand_axis(double a[3])
{
    double n;
    do {
        for (int i = 0; i < 3; i++)
            a[i] = srand_(-1.0, 1.0);
        n = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 3; i++)
        a[i] /= n;
}

/* --- oracles --- */

/* The elementary rotation about axis (0 = X, 1 = Y, 2 = Z), written out from the definition. */
static inline void axis_rot(int axis, double ang, double m[9])
{
    double c = cos(ang), s = sin(ang);
    mr_mat3_identity(m);
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    m[3 * i + i] = c;
    m[3 * i + j] = -s;
    m[3 * j + i] = s;
    m[3 * j + j] = c;
}

/* Blender's Euler storage (marey.h), written out from its definition: the index in a stored
 * triple of the angle about the k-th letter's axis: that axis for Tait-Bryan orders (stored by
 * axis, x y z), k for proper ones (stored first, middle, last). */
static inline int slot(const char *name, int k)
{
    return name[0] == name[2] ? k : name[k] - 'X';
}

/* The tests reason about the first, middle and last letter's angles (l[0], l[1], l[2]): these
 * move such a triple into storage and back. */
static inline void to_storage(const char *name, const double l[3], double e[3])
{
    for (int k = 0; k < 3; k++)
        e[slot(name, k)] = l[k];
}

static inline void to_letters(const char *name, const double e[3], double l[3])
{
    for (int k = 0; k < 3; k++)
        l[k] = e[slot(name, k)];
}

/* Euler matrix of a stored triple: R_third(c) R_second(b) R_first(a), a b c the letters' angles. */
static inline void euler_oracle(const double e[3], const char *name, double m[9])
{
    double r[9];
    mr_mat3_identity(m);
    for (int k = 0; k < 3; k++) {
        axis_rot(name[k] - 'X', e[slot(name, k)], r);
        mr_mat3_mul(r, m, m);
    }
}

/* Rotate v by the sandwich q [0, v] q* (quaternion products only). */
static inline void sandwich(const double q[4], const double v[3], double out[3])
{
    double p[4] = {0.0, v[0], v[1], v[2]}, c[4], t[4];
    mr_quat_conjugate(q, c);
    mr_quat_mul(q, p, t);
    mr_quat_mul(t, c, t);
    out[0] = t[1]; out[1] = t[2]; out[2] = t[3];
}

/* Matrix of q from the sandwich applied to the basis (column j = q e_j q*). */
static inline void quat_mat_oracle(const double q[4], double m[9])
{
    for (int j = 0; j < 3; j++) {
        double e[3] = {0, 0, 0}, r[3];
        e[j] = 1.0;
        sandwich(q, e, r);
        m[j] = r[0]; m[3 + j] = r[1]; m[6 + j] = r[2];
    }
}

static inline double mat_diff(const double a[9], const double b[9])
{
    double d = 0.0;
    for (int i = 0; i < 9; i++)
        d = fmax(d, fabs(a[i] - b[i]));
    return d;
}

/* |q - p| up to sign */
static inline double quat_diff_sign(const double q[4], const double p[4])
{
    double dp = 0.0, dm = 0.0;
    for (int i = 0; i < 4; i++) {
        dp = fmax(dp, fabs(q[i] - p[i]));
        dm = fmax(dm, fabs(q[i] + p[i]));
    }
    return fmin(dp, dm);
}

#endif /* MAREY_TESTS_ROTATION_ORACLE_H */
