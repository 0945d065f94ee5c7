/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bvh_scan_internal.h -- the scanning of the BVH reader (bvh.c, its only includer): whitespace,
 * numbers and whole frame lines, as pure functions on byte ranges (no parser state, no error
 * text). Private: static functions, so that bvh.c's hot loop inlines them.
 *
 * Numbers: the syntax is checked here, and a number whose significand has at most 19 digits,
 * fits 2^53 and has a decimal exponent within +-22 (every number of every BVH file seen so far)
 * is exactly m * 10^e or m / 10^e in one IEEE operation on two exact doubles: correctly rounded
 * (Clinger's fast path). Any other number goes to strtod (correctly rounded in glibc and the
 * Microsoft CRT) on a copy whose '.' is the C locale's decimal point, so the result never
 * depends on setlocale(). Three tiers, each falling back to the next on anything it does not
 * take, all giving the same value where they apply: classified_number (frame lines, from SSE2
 * byte classes) / scan_number (SWAR, eight digits at a time, little-endian GCC/clang),
 * scan_number_scalar (a digit loop),
 * scan_number_careful (every case and every error).
 */
#ifndef MAREY_BVH_SCAN_INTERNAL_H
#define MAREY_BVH_SCAN_INTERNAL_H

#include <locale.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static inline int is_hspace(unsigned c)
{
    return c == ' ' || c == '\t' || c == '\v' || c == '\f';
}

static inline int is_space(unsigned c)
{
    return is_hspace(c) || c == '\n' || c == '\r';
}

static inline unsigned lower(unsigned c)
{
    return (c >= 'A' && c <= 'Z') ? c + ('a' - 'A') : c;
}

/* Outcome of scanning one number. */
enum { NUM_OK = 0, NUM_SYNTAX, NUM_NONFINITE };

/* Exact powers of ten as doubles (10^22 is the largest exact one: 5^22 < 2^53). */
static const double pow10_exact[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

/* The slow path: strtod on a NUL-terminated copy of [s, e) with '.' replaced by the current C
 * locale's decimal point (the syntax was checked by the caller). */
static int slow_number(const unsigned char *s, const unsigned char *e, double *out)
{
    char small[128], *buf = small;
    size_t n = (size_t)(e - s);
    if (n + 1 > sizeof small) {
        buf = malloc(n + 1);
        if (buf == NULL)
            return -1;
    }
    const char *dp = localeconv()->decimal_point;
    char point = (dp != NULL && dp[0] != '\0' && dp[1] == '\0') ? dp[0] : '.';
    for (size_t i = 0; i < n; i++)
        buf[i] = (s[i] == '.') ? point : (char)s[i];
    buf[n] = '\0';
    char *stop = NULL;
    double v = strtod(buf, &stop);
    int whole = (stop == buf + n);
    if (buf != small)
        free(buf);
    if (!whole)
        return -1;
    *out = v;
    return 0;
}

/* One more digit of a significand m with sig significant digits (leading zeros are not): taken
 * into m while it has fewer than 19 (so m stays exact in a uint64), else refused (returns 0). */
static inline int take_digit(unsigned d, uint64_t *m, int *sig)
{
    if (*sig >= 19)
        return 0;
    if (*m || d) {
        *m = *m * 10 + d;
        (*sig)++;
    }
    return 1;
}

/* Scans the number at *pp (no leading whitespace) up to whitespace or the end. On NUM_OK *pp is
 * past it and *out holds it; on failure *pp is unchanged. Every case: long significands,
 * leading zeros, exponents out of the fast range, NaN/inf spellings, syntax errors. */
static int scan_number_careful(const unsigned char **pp, const unsigned char *end, double *out)
{
    const unsigned char *s = *pp, *p = s;
    int neg = 0;
    if (p < end && (*p == '+' || *p == '-'))
        neg = (*p++ == '-');
    uint64_t m = 0;
    int sig = 0;          /* significant digits in m (leading zeros are not) */
    int inexact = 0;      /* a non-zero digit beyond the 19th was dropped */
    int any = 0;
    int64_t e10 = 0;      /* value = m * 10^e10 (before the exponent part) */
    const int64_t e_cap = 1000000; /* far beyond any double's range: saturate, never overflow */
    while (p < end && *p >= '0' && *p <= '9') {
        unsigned d = *p++ - '0';
        any = 1;
        if (!take_digit(d, &m, &sig)) {
            inexact |= (d != 0);
            if (e10 < e_cap)
                e10++;
        }
    }
    if (p < end && *p == '.') {
        p++;
        while (p < end && *p >= '0' && *p <= '9') {
            unsigned d = *p++ - '0';
            any = 1;
            if (take_digit(d, &m, &sig)) {
                if (e10 > -e_cap)
                    e10--;
            } else {
                inexact |= (d != 0);
            }
        }
    }
    if (!any) {
        /* nan, inf, infinity (any case, signed): refused as non-finite, not as junk. */
        size_t n = 0;
        while (p + n < end && !is_space(p[n]))
            n++;
        static const char *const words[] = {"nan", "inf", "infinity"};
        for (size_t w = 0; w < 3; w++) {
            size_t wl = strlen(words[w]);
            if (n == wl) {
                size_t i = 0;
                while (i < wl && lower(p[i]) == (unsigned char)words[w][i])
                    i++;
                if (i == wl)
                    return NUM_NONFINITE;
            }
        }
        return NUM_SYNTAX;
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
        p++;
        int eneg = 0;
        if (p < end && (*p == '+' || *p == '-'))
            eneg = (*p++ == '-');
        if (!(p < end && *p >= '0' && *p <= '9'))
            return NUM_SYNTAX;
        int64_t x = 0;
        while (p < end && *p >= '0' && *p <= '9') {
            if (x < e_cap)
                x = x * 10 + (*p - '0');
            p++;
        }
        e10 += eneg ? -x : x;
    }
    if (p < end && !is_space(*p))
        return (*p == '#') ? NUM_NONFINITE : NUM_SYNTAX; /* 1.#IND, -1.#INF00, 1.#QNAN (MSVC) */
    double v;
    if (m == 0) {
        v = 0.0;
    } else if (!inexact && m <= (UINT64_C(1) << 53) && e10 >= -22 && e10 <= 22) {
        v = (double)m;
        v = (e10 < 0) ? v / pow10_exact[-e10] : v * pow10_exact[e10];
    } else {
        if (slow_number(s, p, &v) != 0)
            return NUM_SYNTAX;
        v = fabs(v);
    }
    if (!isfinite(v))
        return NUM_NONFINITE; /* overflowed to infinity */
    *out = neg ? -v : v;
    *pp = p;
    return NUM_OK;
}

/* The common case, fast: [+-] digits [. digits] [e [+-] digits] with at most 19 digits in all (so
 * the significand m accumulates exactly in a uint64: 10^19 < 2^64), m <= 2^53 and a decimal
 * exponent within +-22, followed by whitespace or the end: one branch-light pass, one IEEE
 * operation (correctly rounded, as in scan_number_careful). Anything else -- including every
 * error -- goes to scan_number_careful, which gives the same value where both apply. */
static inline int scan_number_scalar(const unsigned char **pp, const unsigned char *end,
                                     double *out)
{
    const unsigned char *p = *pp;
    int neg = 0;
    if (p < end && (*p == '-' || *p == '+'))
        neg = (*p++ == '-');
    const unsigned char *d0 = p;
    uint64_t m = 0; /* wraps harmlessly (unsigned) past 19 digits; such numbers are refused below */
    while (p < end && (unsigned)(*p - '0') < 10u)
        m = m * 10 + (unsigned)(*p++ - '0');
    ptrdiff_t digits = p - d0, frac = 0;
    if (p < end && *p == '.') {
        const unsigned char *f0 = ++p;
        while (p < end && (unsigned)(*p - '0') < 10u)
            m = m * 10 + (unsigned)(*p++ - '0');
        frac = p - f0;
        digits += frac;
    }
    ptrdiff_t e10 = -frac;
    if (p < end && (*p == 'e' || *p == 'E')) {
        const unsigned char *q = p + 1;
        int eneg = 0;
        if (q < end && (*q == '-' || *q == '+'))
            eneg = (*q++ == '-');
        const unsigned char *x0 = q;
        int x = 0;
        while (q < end && (unsigned)(*q - '0') < 10u && q - x0 < 4)
            x = x * 10 + (*q++ - '0');
        if (q == x0 || (q < end && (unsigned)(*q - '0') < 10u))
            return scan_number_careful(pp, end, out);
        e10 += eneg ? -x : x;
        p = q;
    }
    if (digits == 0 || digits > 19 || (p < end && !is_space(*p)) || m > (UINT64_C(1) << 53) ||
        e10 < -22 || e10 > 22)
        return scan_number_careful(pp, end, out);
    double v = (double)m;
    v = (e10 < 0) ? v / pow10_exact[-e10] : v * pow10_exact[e10];
    *out = neg ? -v : v;
    *pp = p;
    return NUM_OK;
}

/* MAREY_BVH_PORTABLE (a test build) keeps only the portable paths, as on a big-endian machine or
 * with a compiler other than GCC/clang, so that they are tested too. */
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && \
    __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__ && (defined(__GNUC__) || defined(__clang__)) && \
    !defined(MAREY_BVH_PORTABLE)
/* Eight digits at a time (SWAR: one 64-bit word; little-endian, so the first byte is the lowest).
 * A number's digits otherwise cost a loop whose exit, at a length that varies from number to
 * number, the processor mispredicts. */

/* Non-zero bits in each byte of v that is not an ASCII digit: byte b is a digit iff its high
 * nibble is 3 and b + 6 keeps it 3 (b <= '9'). Adding 6 to every byte at once can carry out of a
 * byte >= 0xFA into the next one: only into bytes after a non-digit, which never count. */
static inline uint64_t nondigit_bytes(uint64_t v)
{
    const uint64_t hi = 0xF0F0F0F0F0F0F0F0u, threes = 0x3030303030303030u;
    return ((v & hi) ^ threes) | (((v + 0x0606060606060606u) & hi) ^ threes);
}

/* The value of the n (1..8) ASCII digits in the first bytes of v. */
static inline uint64_t digits_value(uint64_t v, int n)
{
    /* digit values in the first n bytes (no borrow there: they are >= '0'), moved to the top so
     * that the bytes below are leading zeros: the 8-digit number then is the n-digit one. */
    uint64_t d = (v - 0x3030303030303030u) << (8 * (8 - n));
    /* bytes b0..b7 (b0 the first digit): byte 2i becomes 10 b(2i) + b(2i+1) <= 99 (no carry) */
    d = d * 10 + (d >> 8);
    /* pairs P0, P2 at bytes 0, 4 and P1, P3 at bytes 2, 6: the high 32 bits of the two products
     * are 10^6 P0 + 10^2 P2 and 10^4 P1 + P3 (< 10^8 < 2^32; the low halves, 100 P0 and P1,
     * cannot carry into them) */
    const uint64_t pairs = 0x000000FF000000FFu;
    return (((d & pairs) * (100 + (UINT64_C(1000000) << 32))) +
            (((d >> 16) & pairs) * (1 + (UINT64_C(10000) << 32)))) >> 32;
}

/* The leading digits of the 8 bytes at p: their count k (0..8) in *k, their value returned. */
static inline uint64_t swar_digits(const unsigned char *p, int *k)
{
    uint64_t v;
    memcpy(&v, p, 8);
    uint64_t nondigit = nondigit_bytes(v);
    int n = nondigit ? __builtin_ctzll(nondigit) / 8 : 8;
    *k = n;
    if (n == 0)
        return 0;
    return digits_value(v, n);
}

static const uint64_t pow10_u64[8] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000};
#define scan_number_swar_available 1

/* scan_number for "[+-]ddd[.ddd]" + whitespace with fewer than 8 digits on each side of the
 * point and 16 bytes left (every number of the motion of typical files); others go on. */
static inline int scan_number(const unsigned char **pp, const unsigned char *end, double *out)
{
    const unsigned char *p = *pp;
    if (end - p < 17) /* the reads below reach p[16] at most */
        return scan_number_scalar(pp, end, out);
    int neg = (*p == '-');
    p += neg | (*p == '+');
    int k, kf = 0;
    uint64_t m = swar_digits(p, &k);
    p += k;
    if (k == 8)
        return scan_number_scalar(pp, end, out);
    if (*p == '.') {
        uint64_t f = swar_digits(p + 1, &kf);
        m = m * pow10_u64[kf & 7] + f;
        if (kf == 8)
            return scan_number_scalar(pp, end, out);
        p += 1 + kf;
    }
    if (k + kf == 0 || !is_space(*p))
        return scan_number_scalar(pp, end, out); /* long, exponent, junk or end: all of it */
    double v = (double)m / pow10_exact[kf]; /* m < 10^14 < 2^53: exact; then one division */
    /* the sign by flipping the sign bit, not a branch: signs alternate unpredictably in motion
     * data, and a mispredicted branch here costs as much as the rest of the number */
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    bits ^= (uint64_t)neg << 63;
    memcpy(out, &bits, sizeof bits);
    *pp = p;
    return NUM_OK;
}
#else
#define scan_number scan_number_scalar
#endif

#if defined(__SSE2__) && defined(scan_number_swar_available)
#include <emmintrin.h>
#define FAST_LINES 1

/* Bit i set where byte blk[i] is whitespace, or lies at or past the line's end e: ' ', or 9..13
 * (tab, VT, FF; no LF or CR inside a line): b + 0x77 maps 9..13 to -128..-124 as signed bytes,
 * and nothing else below -123. Reads blk[0..16). */
static inline unsigned ws_mask(const unsigned char *blk, const unsigned char *e)
{
    if (blk >= e)
        return 0xFFFFu;
    __m128i v = _mm_loadu_si128((const __m128i *)(const void *)blk);
    __m128i ws = _mm_or_si128(_mm_cmpeq_epi8(v, _mm_set1_epi8(' ')),
                              _mm_cmplt_epi8(_mm_add_epi8(v, _mm_set1_epi8(0x77)),
                                             _mm_set1_epi8(-123)));
    unsigned m = (unsigned)_mm_movemask_epi8(ws);
    if (e - blk < 16)
        m |= 0xFFFFu << (e - blk);
    return m;
}

/* The classes of the 16 bytes at blk, a bit per byte (bytes at or past the line's end e count
 * as whitespace and nothing else): whitespace (as ws_mask), '.', '+' or '-', and any other
 * byte that is not a digit. Digits: b + 0x50 maps '0'..'9' to -128..-119 as signed bytes, and
 * nothing else below -118. */
typedef struct byte_classes {
    uint32_t ws, point, sign, other;
} byte_classes;

static inline byte_classes classes_of(const unsigned char *blk, const unsigned char *e)
{
    byte_classes k;
    if (blk >= e) {
        k.ws = 0xFFFFu;
        k.point = k.sign = k.other = 0;
        return k;
    }
    __m128i v = _mm_loadu_si128((const __m128i *)(const void *)blk);
    __m128i ws = _mm_or_si128(_mm_cmpeq_epi8(v, _mm_set1_epi8(' ')),
                              _mm_cmplt_epi8(_mm_add_epi8(v, _mm_set1_epi8(0x77)),
                                             _mm_set1_epi8(-123)));
    __m128i pt = _mm_cmpeq_epi8(v, _mm_set1_epi8('.'));
    __m128i sg = _mm_or_si128(_mm_cmpeq_epi8(v, _mm_set1_epi8('-')),
                              _mm_cmpeq_epi8(v, _mm_set1_epi8('+')));
    __m128i dg = _mm_cmplt_epi8(_mm_add_epi8(v, _mm_set1_epi8(0x50)), _mm_set1_epi8(-118));
    __m128i known = _mm_or_si128(_mm_or_si128(ws, pt), _mm_or_si128(sg, dg));
    uint32_t past = (e - blk < 16) ? (0xFFFFu << (e - blk)) & 0xFFFFu : 0;
    k.ws = (uint32_t)_mm_movemask_epi8(ws) | past;
    k.point = (uint32_t)_mm_movemask_epi8(pt) & ~past;
    k.sign = (uint32_t)_mm_movemask_epi8(sg) & ~past;
    k.other = ~(uint32_t)_mm_movemask_epi8(known) & 0xFFFFu & ~past;
    return k;
}

/* The number of a frame line at t, len bytes (1..31), whose bytes' classes are given (bit 0 =
 * t[0]): "[+-]" then at most 8 bytes of digits and at most one point, known from the classes
 * alone -- no byte of it is looked at again to check it. One 64-bit word holds the digits:
 * the point is squeezed out by masks and the digits converted at once (digits_value), then
 * m / 10^k, one correctly rounded division (m < 10^8 and 10^k exact: the value
 * scan_number_careful gives). Nothing depends on the previous number, so the processor
 * overlaps consecutive ones. Returns 0 and *out, or -1 for any other token (the digit loop
 * then takes it, or the general path the whole line). */
static inline int classified_number(const unsigned char *t, size_t len, uint32_t point,
                                    uint32_t sign, uint32_t other, double *out)
{
    uint32_t s = sign & 1u;
    size_t n = len - s;
    /* a sign after the first byte, a second point, a letter, more than 8 bytes, no digit */
    if ((other | (sign >> 1) | (point & (point - 1))) != 0 || n - 1 >= 8 || n == (point != 0))
        return -1;
    int neg = (t[0] == '-');
    uint64_t w;
    memcpy(&w, t + s, 8);
    size_t nd = n, kf = 0;
    if (point) {
        size_t k = (size_t)__builtin_ctz(point) - s; /* digits before the point */
        uint64_t below = (UINT64_C(1) << (8 * k)) - 1;
        w = (w & below) | ((w >> 8) & ~below);
        nd = n - 1;
        kf = nd - k;
    }
    uint64_t m = digits_value(w, (int)nd); /* nd digits at the bottom; the bytes above drop */
    double v = (double)m / pow10_exact[kf]; /* m < 10^8: exact; one correctly rounded division */
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    bits ^= (uint64_t)neg << 63;
    memcpy(out, &bits, sizeof bits);
    return 0;
}

/* The frame line [s, e) (s at its first number, e at its LF; the file has no CR; 32 bytes
 * readable past e) holding exactly nc numbers into out[0..nc): 0, or -1 for anything else (then
 * the general path reparses the line and reports exactly what is wrong). The bytes are
 * classified 16 at a time (SSE2), a bit per byte and class: a number starts at a non-space
 * after a space and ends at the next space bit of this block and the next, so no branch
 * depends on where a number ends and no number waits for the one before it; a number of
 * digits, one point and a leading sign is then read from its class bits without checking its
 * bytes again (classified_number), any other through the digit loop. */
static int frame_line_fast(const unsigned char *s, const unsigned char *e, size_t nc,
                           double *out)
{
    size_t c = 0;
    unsigned prev_ws = 1; /* s follows whitespace */
    byte_classes cur = classes_of(s, e);
    for (const unsigned char *blk = s; blk < e; blk += 16) {
        byte_classes next = classes_of(blk + 16, e);
        uint32_t ws = cur.ws | next.ws << 16, point = cur.point | next.point << 16;
        uint32_t sign = cur.sign | next.sign << 16, other = cur.other | next.other << 16;
        unsigned starts = ~cur.ws & (cur.ws << 1 | prev_ws) & 0xFFFFu;
        for (; starts; starts &= starts - 1) {
            int i = __builtin_ctz(starts);
            uint32_t after = ws >> i;         /* bit 0: the number's first byte (not space) */
            if (after == 0 || c >= nc)
                return -1;                    /* longer than 16 + bytes, or too many numbers */
            const unsigned char *t = blk + i, *q = t;
            size_t len = (size_t)__builtin_ctz(after); /* 1..31 */
            uint32_t mine = (UINT32_C(1) << len) - 1;
            /* what classified_number refuses (exponents, long fractions): the digit loop */
            if (classified_number(t, len, (point >> i) & mine, (sign >> i) & mine,
                                  (other >> i) & mine, &out[c]) != 0 &&
                (scan_number_scalar(&q, e, &out[c]) != NUM_OK || q != t + len))
                return -1; /* not even the digit loop reads it to its end: the general path */
            c++;
        }
        prev_ws = (cur.ws >> 15) & 1u;
        cur = next;
    }
    return c == nc ? 0 : -1;
}
#endif

#endif /* MAREY_BVH_SCAN_INTERNAL_H */
