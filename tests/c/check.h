/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * check.h -- the tiny test harness of marey's C tests (one plain C program per area).
 *
 *   CHECK(cond)                 cond must hold
 *   CHECK_NEAR(x, y, tol)       |x - y| <= tol (NaN never passes)
 *   CHECK_STATUS(expr, status)  expr (an mr_status) equals status
 *   CHECK_MSG(cond, fmt, ...)   cond must hold; the failure line is the caller's printf message
 *   CHECK_SUMMARY()             prints exactly "N passed, N failed" and returns the exit code
 *   check_quat_diff(q, p)       max |q[i] - p[i]| of two quaternions (a helper for CHECK)
 *
 * Each failure prints file:line and the values; counting goes on, so one run lists every failure.
 * The counters are static: include this header in exactly one translation unit per test program.
 */
#ifndef MAREY_TESTS_CHECK_H
#define MAREY_TESTS_CHECK_H

#include <math.h>
#include <stdio.h>

static long check_passed_ = 0;
static long check_failed_ = 0;

#define CHECK(cond)                                                                         \
    do {                                                                                    \
        if (cond) {                                                                         \
            check_passed_++;                                                                \
        } else {                                                                            \
            check_failed_++;                                                                \
            fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond);        \
        }                                                                                   \
    } while (0)

#define CHECK_NEAR(x, y, tol)                                                               \
    do {                                                                                    \
        double cx_ = (double)(x), cy_ = (double)(y), ct_ = (double)(tol);                   \
        if (fabs(cx_ - cy_) <= ct_) {                                                       \
            check_passed_++;                                                                \
        } else {                                                                            \
            check_failed_++;                                                                \
            fprintf(stderr, "%s:%d: CHECK_NEAR(%s, %s, %s) failed: %.17g vs %.17g (diff %.3g)\n", \
                    __FILE__, __LINE__, #x, #y, #tol, cx_, cy_, fabs(cx_ - cy_));             \
        }                                                                                   \
    } while (0)

#define CHECK_STATUS(expr, status)                                                          \
    do {                                                                                    \
        int cs_got_ = (int)(expr), cs_want_ = (int)(status);                                \
        if (cs_got_ == cs_want_) {                                                          \
            check_passed_++;                                                                \
        } else {                                                                            \
            check_failed_++;                                                                \
            fprintf(stderr, "%s:%d: CHECK_STATUS(%s, %s) failed: got %d, want %d\n",        \
                    __FILE__, __LINE__, #expr, #status, cs_got_, cs_want_);                 \
        }                                                                                   \
    } while (0)

/* Counts one pass or one failure with a caller's message (for checks inside loops that report
 * their own context). */
#define CHECK_MSG(cond, ...)                                                                \
    do {                                                                                    \
        if (cond) {                                                                         \
            check_passed_++;                                                                \
        } else {                                                                            \
            check_failed_++;                                                                \
            fprintf(stderr, "%s:%d: ", __FILE__, __LINE__);                                 \
            fprintf(stderr, __VA_ARGS__);                                                   \
            fputc('\n', stderr);                                                            \
        }                                                                                   \
    } while (0)

/* max_i |q[i] - p[i]| of two quaternions (component-wise, no sign folding), for CHECK(... <= tol).
 * fmax drops a NaN difference, so pair it with a finiteness check where NaN can occur. */
static inline double check_quat_diff(const double q[4], const double p[4])
{
    double d = 0.0;
    for (int i = 0; i < 4; i++)
        d = fmax(d, fabs(q[i] - p[i]));
    return d;
}

#define CHECK_SUMMARY()                                                                     \
    (printf("%ld passed, %ld failed\n", check_passed_, check_failed_),                     \
     check_failed_ == 0 ? 0 : 1)

#endif /* MAREY_TESTS_CHECK_H */
