/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * simd.h -- private to the rotation core (rotation.c and its batch loops): the fast scalar trig
 * (fast_sincos, fast_atan_pos: polynomials in place of libm, ~1 ulp) and the four-lane vector
 * machinery of the batch functions (GCC/Clang vector extensions: v4d / v4u, loads and stores of
 * packed quaternions, triples and matrices as lane-wise vectors, the lane kernels, and the AVX2
 * clones chosen at load time). Not a public header: nothing outside csrc/ includes it.
 *
 * Every lane kernel performs the IEEE operations of its scalar twin in the same order, so the
 * batch results are bit-identical to the scalar functions on every machine (tests/c checks).
 *
 * Table of contents
 *   scalar      FAST_TRIG_MAX, FAST_TRIG_OK, fast_sincos, fast_atan_pos
 *   vectors     MR_HAVE_V4, v4d, v4u, v4_sqrt, V4_ABS, V4_ALL, V4_SHUF, v4_transpose,
 *               v4_load_quats, v4_store_quats, v4_load_triples, v4_store_mat3s, v4_unit_mask,
 *               V4_TRIG_SMALL, fast_sincos4_core, fast_atan_01_4
 *   dispatch    MR_BATCH_CLONES, MR_ALWAYS_INLINE
 */
#ifndef MAREY_SIMD_H
#define MAREY_SIMD_H

#include <math.h>
#include <string.h>

#include "marey.h"

/* sin and cos of x together, for the hot loops (Euler -> quaternion, slerp), without libm's
 * call overhead and with one range reduction for both. Accurate to ~1 ulp:
 *   reduction: k = round(x 2/pi), r = x - k pi/2 with pi/2 split in three (Cody-Waite, fdlibm's
 *   constants: PIO2_1 and PIO2_2 carry 33 bits, so k PIO2_1 and k PIO2_2 are exact for
 *   |k| < 2^20, i.e. |x| < FAST_TRIG_MAX), |r| <= pi/4;
 *   sin r = r + r^3 S(u), cos r = 1 - u/2 + u^2 C(u), u = r^2 in [0, (pi/4)^2]: S and C of
 *   degree 5, interpolating (sin r - r)/r^3 and (cos r - 1 + u/2)/u^2 at the six Chebyshev nodes
 *   of that interval (computed in long double from the Taylor series, then rounded to double;
 *   tests/c has no generator, the derivation is this paragraph). Near-minimax: the weighted
 *   errors |u (S - s)| and |u^2 (C - c)| are <= 1.8e-17 and <= 8.7e-19, i.e. <= 0.16 ulp of
 *   the results, where Taylor series need two more terms for sin and one for cos (degree 13
 *   and 14 instead of 17 and 16: fewer operations in every batch loop). Evaluated by Estrin's
 *   scheme (independent pairs, then u^2, u^4), half Horner's dependency chain. Measured on
 *   440000 points of [-pi/4, pi/4] against long double: <= 0.83 ulp (sin), <= 1.24 ulp (cos;
 *   most of it is the rounding of 1 - u/2), as the Taylor forms gave (0.76, 1.22);
 *   quadrant k mod 4 rotates (sin, cos) by multiples of 90 degrees.
 * Beyond FAST_TRIG_MAX (no animation angle is there) libm's sin and cos. */
#define FAST_TRIG_MAX 1e5
#define PIO2_1 1.57079632673412561417e+00
#define PIO2_2 6.07710050630396597660e-11
#define PIO2_2T 2.02226624879595063154e-21
#define ROUND_MAGIC 6755399441055744.0 /* 1.5 * 2^52: x + M - M rounds x to an integer */
/* S(u) and C(u) above, u2 = u^2, u4 = u^4 (macros so the scalar and lane-wise code are the same
 * arithmetic) */
#define SIN_POLY(u, u2, u4) \
    ((-0.16666666666666666 + 0.008333333333330948 * (u)) + \
     (-0.00019841269836758351 + 2.7557316102578549e-06 * (u)) * (u2) + \
     (-2.5051131864897378e-08 + 1.5918131262687226e-10 * (u)) * (u4))
#define COS_POLY(u, u2, u4) \
    ((0.041666666666666664 + -0.0013888888888887395 * (u)) + \
     (2.4801587298763514e-05 + -2.7557317270780174e-07 * (u)) * (u2) + \
     (2.0876146112220965e-09 + -1.1382623676156845e-11 * (u)) * (u4))
/* The rounding trick needs arithmetic in plain double (SSE2, NEON); with x87 extended
 * evaluation (32-bit x86) every call goes to libm instead. */
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#define FAST_TRIG_OK 0
#else
#define FAST_TRIG_OK 1
#endif
static inline void fast_sincos(double x, double *sn, double *cs)
{
    if (!FAST_TRIG_OK || !(fabs(x) < FAST_TRIG_MAX)) {
        *sn = sin(x);
        *cs = cos(x);
        return;
    }
    double k = (x * 0.63661977236758134308 + ROUND_MAGIC) - ROUND_MAGIC;
    double r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_2T;
    double r2 = r * r, r4 = r2 * r2;
    double sp = r + r * r2 * SIN_POLY(r2, r4, r4 * r4);
    double cp = 1.0 - 0.5 * r2 + r2 * r2 * COS_POLY(r2, r4, r4 * r4);
    unsigned long quad = (unsigned long)(long)k & 3u;
    double s = (quad & 1u) ? cp : sp;
    double c = (quad & 1u) ? sp : cp;
    *sn = (quad & 2u) ? -s : s;
    *cs = ((quad + 1u) & 2u) ? -c : c;
}

/* atan(x) for x >= 0 (x = +inf gives pi/2), for slerp's angle, ~1 ulp, no libm call:
 *   x > 1: atan x = pi/2 - atan(1/x);  x > tan(pi/8): atan x = pi/4 + atan((x-1)/(x+1));
 *   then |y| <= tan(pi/8) and atan y = y + y s g(s), s = y^2, with g(s) = (atan(y)/y - 1)/s
 *   replaced by its degree-10 Chebyshev interpolant on [0, tan^2(pi/8)] (80 nodes, computed in
 *   long double, converted to the monomial coefficients of ATAN_POLY; g's singularity at s = -1 makes
 *   the coefficients fall by ~25x per degree), evaluated by Estrin's scheme. Measured against
 *   long double atan, in double with exactly this arithmetic: <= 0.72 ulp on [0, tan(pi/8)],
 *   and with the pi/4 reduction <= 2.3 ulp (<= 1.6e-16 absolute) on [0, 1].
 * Written with selects (both sides computed) so the four-lane version is the same arithmetic. */
#define TAN_PI_8 0.41421356237309504880
#define ATAN_POLY(s, s2, s4, s8) \
    (((-0.3333333333333332 + 0.19999999999989546 * (s)) + \
      (-0.14285714283915252 + 0.11111110972081785 * (s)) * (s2)) + \
     ((-0.09090903215232889 + 0.07692157326963237 * (s)) + \
      (-0.06664203702636354 + 0.058558358422753067 * (s)) * (s2)) * (s4) + \
     ((-0.050747863044534436 + 0.038956425677409715 * (s)) + -0.018872327680011576 * (s2)) * (s8))
static inline double fast_atan_pos(double x)
{
    double xi = 1.0 / x;
    double x1 = x > 1.0 ? xi : x;
    double yr = (x1 - 1.0) / (x1 + 1.0);
    double y = x1 > TAN_PI_8 ? yr : x1;
    double s = y * y, s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;
    double a = (y + y * s * ATAN_POLY(s, s2, s4, s8)) + (x1 > TAN_PI_8 ? 0.78539816339744830962 : 0.0);
    return x > 1.0 ? 1.57079632679489661923 - a : a;
}

/* Four lanes at once, for the batch loops, with GCC/Clang vector extensions (SSE2/AVX on x86-64,
 * NEON on arm64; no intrinsics, no flags needed): the lane-wise sincos and atan below are the
 * same IEEE operations in the same order as fast_sincos and fast_atan_pos, so every lane is
 * bit-identical to the scalar functions (the tests check batch == scalar exactly). The quadrant
 * is read from the low bits of x 2/pi + M (whose last mantissa bits hold the rounded integer),
 * the swaps and sign flips are bit selects. */
#if defined(__GNUC__) && !defined(MR_NO_VECTOR)
#define MR_HAVE_V4 1
typedef double v4d __attribute__((vector_size(32)));
typedef unsigned long long v4u __attribute__((vector_size(32)));
#define V4_SIGN 0x8000000000000000ull
/* lane-wise sqrt: *out = sqrt(*x) in each lane (pointers, not values, because passing 32-byte
 * vectors by value changes the ABI between SSE2 and AVX code, -Wpsabi). Where GCC targets
 * x86-64, the same correctly rounded square roots (so the same bits) by SSE2's sqrtpd, two
 * lanes at a time: libm's sqrt cannot be vectorized while it may set errno (the build keeps
 * -fmath-errno), and four scalar calls with their NaN checks were a tenth of batch slerp's
 * instructions. (SSE2 is part of x86-64, so every clone has it.) */
#if defined(__x86_64__) && !defined(__clang__)
typedef double v2d __attribute__((vector_size(16)));
static inline __attribute__((always_inline)) void v4_sqrt(const v4d *x, v4d *out)
{
    v2d lo = {(*x)[0], (*x)[1]}, hi = {(*x)[2], (*x)[3]};
    lo = __builtin_ia32_sqrtpd(lo);
    hi = __builtin_ia32_sqrtpd(hi);
    *out = (v4d){lo[0], lo[1], hi[0], hi[1]};
}
#else
static inline __attribute__((always_inline)) void v4_sqrt(const v4d *x, v4d *out)
{
    *out = (v4d){sqrt((*x)[0]), sqrt((*x)[1]), sqrt((*x)[2]), sqrt((*x)[3])};
}
#endif
#define MR_ALWAYS_INLINE __attribute__((always_inline))
/* |x| lane-wise (clear the sign bits) */
#define V4_ABS(x) ((v4d)((v4u)(x) & ~(v4u){V4_SIGN, V4_SIGN, V4_SIGN, V4_SIGN}))
/* 1 when every lane of a comparison mask is all ones */
#define V4_ALL(m) (((m)[0] & (m)[1] & (m)[2] & (m)[3]) != 0)
/* Two-source lane shuffles with constant indices (0-3 pick from a, 4-7 from b): GCC's
 * __builtin_shuffle, Clang's __builtin_shufflevector; both become unpck/perm2f128/blend
 * instructions, which is what makes the packed <-> lane-wise transposes below cheap. */
#if defined(__clang__)
#define V4_SHUF(a, b, i, j, k, l) __builtin_shufflevector((a), (b), i, j, k, l)
#else
#define V4_SHUF(a, b, i, j, k, l) __builtin_shuffle((a), (b), (v4u){i, j, k, l})
#endif

/* The batch loops read packed elements (quaternion i at q[4i .. 4i+3]) and compute lane-wise
 * (vector k holds component k of four elements), so blocks of four are transposed on the way
 * in and out: a 4x4 transpose is 8 shuffles, against 16 scalar loads and inserts. Loads and
 * stores go through memcpy (unaligned, no aliasing questions; compiled to vmovupd). */
static inline MR_ALWAYS_INLINE void v4_transpose(v4d r[4])
{
    v4d t0 = V4_SHUF(r[0], r[1], 0, 4, 2, 6), t1 = V4_SHUF(r[0], r[1], 1, 5, 3, 7);
    v4d t2 = V4_SHUF(r[2], r[3], 0, 4, 2, 6), t3 = V4_SHUF(r[2], r[3], 1, 5, 3, 7);
    r[0] = V4_SHUF(t0, t2, 0, 1, 4, 5);
    r[1] = V4_SHUF(t1, t3, 0, 1, 4, 5);
    r[2] = V4_SHUF(t0, t2, 2, 3, 6, 7);
    r[3] = V4_SHUF(t1, t3, 2, 3, 6, 7);
}

/* four packed quaternions at p -> c[k] = component k of the four */
static inline MR_ALWAYS_INLINE void v4_load_quats(const double *p, v4d c[4])
{
    /* one memcpy per vector: a single 128-byte memcpy is compiled to 16-byte moves through
     * the stack, and the 32-byte reloads then stall on store forwarding */
    v4d r0, r1, r2, r3;
    memcpy(&r0, p, sizeof r0);
    memcpy(&r1, p + 4, sizeof r1);
    memcpy(&r2, p + 8, sizeof r2);
    memcpy(&r3, p + 12, sizeof r3);
    c[0] = r0; c[1] = r1; c[2] = r2; c[3] = r3;
    v4_transpose(c);
}

/* the inverse: c[k] = component k of four quaternions -> packed at p (c is clobbered) */
static inline MR_ALWAYS_INLINE void v4_store_quats(v4d c[4], double *p)
{
    v4_transpose(c);
    v4d r0 = c[0], r1 = c[1], r2 = c[2], r3 = c[3];
    memcpy(p, &r0, sizeof r0);
    memcpy(p + 4, &r1, sizeof r1);
    memcpy(p + 8, &r2, sizeof r2);
    memcpy(p + 12, &r3, sizeof r3);
}

/* four packed triples at p (12 doubles, three loads) -> c[k] = component k of the four */
static inline MR_ALWAYS_INLINE void v4_load_triples(const double *p, v4d c[3])
{
    v4d l0, l1, l2; /* [a0 b0 c0 a1] [b1 c1 a2 b2] [c2 a3 b3 c3] */
    memcpy(&l0, p, sizeof l0);
    memcpy(&l1, p + 4, sizeof l1);
    memcpy(&l2, p + 8, sizeof l2);
    v4d u0 = V4_SHUF(l0, l1, 0, 3, 6, 7); /* a0 a1 a2 b2 */
    v4d u1 = V4_SHUF(l0, l1, 1, 4, 7, 0); /* b0 b1 b2 a0 */
    v4d u2 = V4_SHUF(l0, l1, 2, 5, 0, 0); /* c0 c1 .. .. */
    c[0] = V4_SHUF(u0, l2, 0, 1, 2, 5);
    c[1] = V4_SHUF(u1, l2, 0, 1, 2, 6);
    c[2] = V4_SHUF(u2, l2, 0, 1, 4, 7);
}

/* m[k] = entry k of four row-major 3x3 matrices -> packed at p (36 doubles): two 4x4
 * transposes give entries 0-3 and 4-7 of each matrix as one vector, entry 8 is stored alone. */
static inline MR_ALWAYS_INLINE void v4_store_mat3s(v4d m[9], double *p)
{
    v4_transpose(m);
    v4_transpose(m + 4);
    /* written out (no loop over lanes) so the vectors stay in registers */
    v4d a0 = m[0], a1 = m[1], a2 = m[2], a3 = m[3], b0 = m[4], b1 = m[5], b2 = m[6], b3 = m[7];
    v4d e = m[8];
    memcpy(p, &a0, sizeof(v4d));
    memcpy(p + 4, &b0, sizeof(v4d));
    p[8] = e[0];
    memcpy(p + 9, &a1, sizeof(v4d));
    memcpy(p + 13, &b1, sizeof(v4d));
    p[17] = e[1];
    memcpy(p + 18, &a2, sizeof(v4d));
    memcpy(p + 22, &b2, sizeof(v4d));
    p[26] = e[2];
    memcpy(p + 27, &a3, sizeof(v4d));
    memcpy(p + 31, &b3, sizeof(v4d));
    p[35] = e[3];
}

/* The unit check of check_unit_quat for four lanes of components, in its arithmetic order
 * ((w^2 + x^2) + y^2) + z^2, so it accepts exactly what the scalar check accepts: all ones
 * where | |q|^2 - 1 | <= 2 MR_UNIT_EPS (false for NaN and infinity, so those fail too). */
static inline MR_ALWAYS_INLINE void v4_unit_mask(const v4d c[4], v4u *mask)
{
    v4d n2 = ((c[0] * c[0] + c[1] * c[1]) + c[2] * c[2]) + c[3] * c[3];
    *mask = (v4u)(V4_ABS(n2 - 1.0) <= 2.0 * MR_UNIT_EPS);
}
/* All ones in the lanes where fast_sincos takes its polynomial path (|x| < FAST_TRIG_MAX; NaN
 * compares false). The callers test this once for all the angles of a block. */
#define V4_TRIG_SMALL(x) ((v4u)(V4_ABS(x) < FAST_TRIG_MAX))

/* The lane-wise kernels, written once for any vector width VD (doubles) / VU (the same width of
 * 64-bit integers): fast_sincos's polynomial path for |x| < FAST_TRIG_MAX (V4_TRIG_SMALL) with
 * FAST_TRIG_OK, the caller having checked; and fast_atan_pos for 0 <= x <= 1 (where x1 = x:
 * the 1/x branch is skipped, the arithmetic on the selected values is the same). Both are the
 * IEEE operations of the scalar functions in the same order, so every lane is bit-identical to
 * them. A macro so another width is one line (eight lanes were tried: as AVX2 halves and as
 * AVX-512 they were no faster here than four, see mr_slerp_n's pairs instead). */
#define MR_DEFINE_LANE_KERNELS(VD, VU, SFX)                                                    \
    static inline MR_ALWAYS_INLINE void fast_sincos##SFX##_core(const VD *xp, VD *sn, VD *cs)  \
    {                                                                                          \
        VD x = *xp;                                                                            \
        VD kk = x * 0.63661977236758134308 + ROUND_MAGIC;                                      \
        VU quad = (VU)kk;                                                                      \
        VD k = kk - ROUND_MAGIC;                                                               \
        VD r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_2T;                                  \
        VD r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;                                             \
        VD sp = r + r * r2 * SIN_POLY(r2, r4, r8);                                             \
        VD cp = 1.0 - 0.5 * r2 + r2 * r2 * COS_POLY(r2, r4, r8);                               \
        VU odd = -(quad & 1u); /* all ones in odd quadrants */                                 \
        VU spb = (VU)sp, cpb = (VU)cp;                                                         \
        VU s = (spb & ~odd) | (cpb & odd);                                                     \
        VU c = (cpb & ~odd) | (spb & odd);                                                     \
        s ^= (quad << 62) & V4_SIGN;        /* bit 1 of k: sin negated */                      \
        c ^= ((quad + 1u) << 62) & V4_SIGN; /* bit 1 of k + 1: cos negated */                  \
        *sn = (VD)s;                                                                           \
        *cs = (VD)c;                                                                           \
    }                                                                                          \
    static inline MR_ALWAYS_INLINE void fast_atan_01_##SFX(const VD *xp, VD *out)              \
    {                                                                                          \
        VD x1 = *xp;                                                                           \
        VD yr = (x1 - 1.0) / (x1 + 1.0);                                                       \
        VU red = (VU)(x1 > TAN_PI_8);                                                          \
        VD y = (VD)(((VU)x1 & ~red) | ((VU)yr & red));                                         \
        VD s = y * y, s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;                                  \
        VD quarter = (VD)((VU)(x1 * 0.0 + 0.78539816339744830962) & red);                      \
        *out = (y + y * s * ATAN_POLY(s, s2, s4, s8)) + quarter;                               \
    }
MR_DEFINE_LANE_KERNELS(v4d, v4u, 4)


/* The batch loops are also compiled for AVX2 and picked at load time by the dynamic linker
 * (GCC's target_clones, an ELF ifunc): the four-lane vectors then fill one register instead of
 * two. Same IEEE operations either way (no FMA: AVX2 does not enable it, and the build uses
 * -ffp-contract=off), so results do not depend on the machine. */
#if !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define MR_BATCH_CLONES __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef MR_BATCH_CLONES
#define MR_BATCH_CLONES
#endif
#ifndef MR_ALWAYS_INLINE
#define MR_ALWAYS_INLINE /* no vector code to keep inside the clones */
#endif

#endif /* MAREY_SIMD_H */
