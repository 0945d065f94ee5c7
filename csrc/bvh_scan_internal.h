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
 * take, all giving the same value where they apply: line_number (frame lines, SSE2 byte classes
 * of each number, its digits eight at a time; token_cold for exponents and long ones) /
 * scan_number (SWAR, eight digits at a time, little-endian GCC/clang),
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

/* 10^0 .. 10^8 as integers (a fraction of up to 8 digits). */
static const uint64_t pow10_u64_9[9] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000,
                                        100000000};

/* The value of the k (0..8) digits in the first bytes of the 8 bytes at p (digits_value, and
 * 0 for k = 0, where its shift by 64 would be undefined). */
static inline uint64_t digits_at(const unsigned char *p, unsigned k)
{
    uint64_t w;
    memcpy(&w, p, 8);
    return k ? digits_value(w, (int)k) : 0;
}

/* Bits of the 16 bytes at p, a bit per byte: digits (b + 0x50 maps '0'..'9' to -128..-119 as
 * signed bytes, nothing else below -118), points, and whitespace (' ', or 9..13: b + 0x77 maps
 * them to -128..-124, nothing else below -123). */
static inline unsigned digit_bits(__m128i v)
{
    return (unsigned)_mm_movemask_epi8(
        _mm_cmplt_epi8(_mm_add_epi8(v, _mm_set1_epi8(0x50)), _mm_set1_epi8(-118)));
}

static inline unsigned point_bits(__m128i v)
{
    return (unsigned)_mm_movemask_epi8(_mm_cmpeq_epi8(v, _mm_set1_epi8('.')));
}

static inline unsigned space_bits(__m128i v)
{
    return (unsigned)_mm_movemask_epi8(
        _mm_or_si128(_mm_cmpeq_epi8(v, _mm_set1_epi8(' ')),
                     _mm_cmplt_epi8(_mm_add_epi8(v, _mm_set1_epi8(0x77)), _mm_set1_epi8(-123))));
}

/* The token of a frame line at p (before the line's end e, whose LF is not horizontal
 * whitespace; 32 bytes readable past e) that frame_line_fast's common case does not take:
 * "[+-]" then 1 to 15 digits with at most one point (m <= 2^53), optionally an exponent
 * "(e|E)[+-]" of 1 to 3 digits (|decimal exponent| <= 22), then whitespace or e. Its value
 * into *out (m / 10^k or m * 10^e: one correctly rounded operation on exact doubles, the value
 * scan_number_careful gives); returns the next token's start (or a position >= e at the
 * line's end), or NULL for anything else. Out of line: the hot loop stays small. */
__attribute__((noinline)) static const unsigned char *
token_cold(const unsigned char *p, const unsigned char *e, double *out)
{
    int neg = (*p == '-');
    const unsigned char *q = p + (neg | (*p == '+'));
    __m128i v = _mm_loadu_si128((const __m128i *)(const void *)q);
    unsigned pm = point_bits(v);
    unsigned len = (unsigned)__builtin_ctz(~(digit_bits(v) | pm)); /* 0..16 */
    unsigned pl = pm & ((1u << len) - 1), nd = len - (pl != 0);
    if ((pl & (pl - 1)) != 0 || nd == 0 || len == 16)
        return NULL;
    uint64_t w0, w1;
    memcpy(&w0, q, 8);
    memcpy(&w1, q + 8, 8);
    unsigned k = pl ? (unsigned)__builtin_ctz(pl) : len; /* digits before the point */
    unsigned kf = nd - (pl ? k : nd);
    /* the point squeezed out of the 16 bytes w0 (first) w1 */
    if (pl && k < 8) {
        uint64_t below = (UINT64_C(1) << (8 * k)) - 1;
        w0 = (w0 & below) | ((w0 >> 8) & ~below) | (w1 << 56);
        w1 >>= 8;
    } else if (pl) {
        uint64_t below = (UINT64_C(1) << (8 * (k - 8))) - 1;
        w1 = (w1 & below) | ((w1 >> 8) & ~below);
    }
    uint64_t m = nd <= 8 ? digits_value(w0, (int)nd)
                         : digits_value(w0, 8) * pow10_u64_9[nd - 8] +
                               (nd > 8 ? digits_value(w1, (int)(nd - 8)) : 0);
    if (m > (UINT64_C(1) << 53))
        return NULL;
    const unsigned char *t = q + len;
    double val = (double)m;
    if ((*t | 0x20) == 'e') {
        const unsigned char *r = t + 1;
        int eneg = (*r == '-');
        r += eneg | (*r == '+');
        unsigned x = 0, n = 0;
        while (n < 4 && (unsigned)(*r - '0') <= 9) {
            x = x * 10 + (unsigned)(*r++ - '0');
            n++;
        }
        int e10 = (eneg ? -(int)x : (int)x) - (int)kf;
        if (n == 0 || n == 4 || e10 < -22 || e10 > 22)
            return NULL; /* four or more exponent digits, or out of the exact range */
        val = (e10 < 0) ? val / pow10_exact[-e10] : val * pow10_exact[e10];
        t = r;
    } else {
        val = val / pow10_exact[kf];
    }
    if (t < e && !is_hspace(*t))
        return NULL; /* junk right after the number */
    while (t < e && is_hspace(*t))
        t++;
    *out = neg ? -val : val;
    return t;
}

/* One number of a frame line at *pp (before the line's end e, at its LF; 32 bytes readable
 * past e) into *out: the 16 bytes at its first byte are classified at once; the token is a
 * leading sign, then digits and points (its length: the first byte of neither class), and the
 * next token starts after the run of whitespace bits behind it (two bit scans: the only work
 * the next number waits for). The common case -- at most 8 bytes of digits and one point,
 * then whitespace -- is one 64-bit word: the point squeezed out by masks, the digits converted
 * at once (digits_value), then m / 10^kf, one correctly rounded division (m < 10^8 and 10^kf
 * exact: the value scan_number_careful gives); anything else goes to token_cold. Every read
 * stays below e + 32: a token starts before e, and at most 17 bytes from its start are read
 * (22 by token_cold: 16 classified, then an exponent of up to 4 digits and its sign).
 * Returns 0 (more on the line), 1 (the line ended after it) or -1 (not a number: the general
 * path then reparses the line and reports exactly what is wrong). */
__attribute__((always_inline)) static inline int line_number(const unsigned char **pp,
                                                             const unsigned char *e, double *out)
{
    const unsigned char *p = *pp;
    unsigned c0 = *p;
    uint64_t neg = (uint64_t)(c0 == '-') << 63;
    unsigned sg = (c0 == '-') | (c0 == '+');
    __m128i v = _mm_loadu_si128((const __m128i *)(const void *)p);
    unsigned pm = point_bits(v), ws = space_bits(v);
    unsigned len = (unsigned)__builtin_ctz(~(digit_bits(v) | pm | sg)); /* 0..16 */
    unsigned pl = (pm & ((1u << len) - 1)) >> sg; /* the token's points, from its digits */
    unsigned body = len - sg, nd = body - (pl != 0);
    unsigned after = ws >> len; /* bit 0: the byte after the token */
    if ((pl & (pl - 1)) != 0 || nd - 1 >= 8 || body > 8 || !(after & 1u)) {
        p = token_cold(p, e, out);
        if (p == NULL)
            return -1;
    } else {
        uint64_t w;
        memcpy(&w, p + sg, 8);
        unsigned kf = 0;
        if (pl) {
            unsigned k = (unsigned)__builtin_ctz(pl); /* digits before the point */
            uint64_t below = (UINT64_C(1) << (8 * k)) - 1;
            w = (w & below) | ((w >> 8) & ~below);
            kf = nd - k;
        }
        /* m < 10^8: exact; one correctly rounded division */
        double val = (double)digits_value(w, (int)nd) / pow10_exact[kf];
        /* the sign by flipping the sign bit, not a branch: signs alternate unpredictably in
         * motion data, and a mispredicted branch costs as much as the rest of the number */
        uint64_t bits;
        memcpy(&bits, &val, sizeof bits);
        bits ^= neg;
        memcpy(out, &bits, sizeof bits);
        unsigned run = (unsigned)__builtin_ctz(~after); /* whitespace, up to bit 15 */
        p += len + run;
        if (len + run >= 16) /* the run may go on past the 16 bytes */
            while (p < e && is_hspace(*p))
                p++;
    }
    *pp = p;
    return p >= e; /* the whitespace reached the LF at e: the line's end */
}

/* The frame line [s, e) (s at its first number, e at its LF; the file has no CR; 32 bytes
 * readable past e) holding exactly nc numbers into out[0..nc): 0, or -1 for anything else. */
static int frame_line_fast(const unsigned char *s, const unsigned char *e, size_t nc,
                           double *out)
{
    const unsigned char *p = s;
    for (size_t c = 0; c < nc; c++) {
        int r = line_number(&p, e, &out[c]);
        if (r != 0)
            return (r == 1 && c + 1 == nc) ? 0 : -1;
    }
    return -1; /* more than nc numbers */
}
#endif

#endif /* MAREY_BVH_SCAN_INTERNAL_H */
