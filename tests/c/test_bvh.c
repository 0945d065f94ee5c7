/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_bvh.c -- the BVH reader (csrc/bvh.h): every feature and every error kind on small files
 * written here, numbers against the C library's strtod (an oracle this file did not write), and
 * a fuzz pass over the shared files (../shared/data/bvh beside the repository, or
 * $MAREY_BVH_DIR): prefixes and single-byte corruptions, each parse either a consistent success
 * or a failure with a status and a line inside the file, under ASan + UBSan (no crash, no leak,
 * no undefined behaviour). What the fuzz pass covers is printed and described at fuzz_file().
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bvh.h"
#include "check.h"

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static uint64_t rnd(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}
static unsigned rnd_below(unsigned n) { return (unsigned)(rnd() >> 33) % n; }

/* Whether s[i] ends a line: LF, or a CR not followed by LF (CR LF ends at its LF). */
static int ends_line(const char *s, size_t n, size_t i)
{
    return s[i] == '\n' || (s[i] == '\r' && !(i + 1 < n && s[i + 1] == '\n'));
}

/* Lines of a buffer as the reader counts them: 1 + the line ends before the last byte (memchr
 * when there is no CR: this runs once per fuzz parse). */
static long count_lines(const char *s, size_t n)
{
    long lines = 1;
    if (n == 0)
        return 1;
    if (memchr(s, '\r', n) == NULL) {
        for (const char *p = s, *last = s + n - 1; (p = memchr(p, '\n', (size_t)(last - p))); p++)
            lines++;
        return lines;
    }
    for (size_t i = 0; i + 1 < n; i++)
        lines += ends_line(s, n, i);
    return lines;
}

/* The line of byte i (1-based; a line end belongs to the line it ends). */
static long line_of(const char *s, size_t n, size_t i)
{
    long line = 1;
    for (size_t j = 0; j < i; j++)
        line += ends_line(s, n, j);
    return line;
}

static int all_zero(const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++)
        if (c[i])
            return 0;
    return 1;
}

/* Every invariant a successful parse promises (bvh.h); returns 1 if all hold. */
static int consistent(const mr_bvh *b)
{
    if (b->joint_count < 1 || !b->names || !b->parents || !b->offsets || !b->channel_start ||
        b->channel_start[0] != 0 || b->channel_start[b->joint_count] != b->channel_count ||
        !(b->frame_time > 0.0) || !isfinite(b->frame_time))
        return 0;
    for (int j = 0; j < b->joint_count; j++) {
        if (b->parents[j] < -1 || b->parents[j] >= j || !b->names[j] || !b->names[j][0])
            return 0;
        int n = b->channel_start[j + 1] - b->channel_start[j];
        if (n < 0 || n > 6)
            return 0;
        unsigned seen = 0;
        for (int c = b->channel_start[j]; c < b->channel_start[j + 1]; c++) {
            if (b->channels[c] >= MR_BVH_CHANNEL_KINDS || (seen >> b->channels[c] & 1u))
                return 0;
            seen |= 1u << b->channels[c];
        }
        for (int k = 0; k < 3; k++)
            if (!isfinite(b->offsets[3 * j + k]))
                return 0;
        for (int i = 0; i < j; i++)
            if (strcmp(b->names[i], b->names[j]) == 0)
                return 0;
    }
    for (int e = 0; e < b->end_site_count; e++)
        if (b->end_site_parents[e] < 0 || b->end_site_parents[e] >= b->joint_count)
            return 0;
    size_t total = b->frame_count * (size_t)b->channel_count;
    if ((total == 0) != (b->motion == NULL))
        return 0;
    for (size_t i = 0; i < total; i++)
        if (!isfinite(b->motion[i]))
            return 0;
    return 1;
}

/* A failure as promised: a file status, a line inside the file, a printable message, *out zeroed. */
static int proper_failure(mr_status st, const mr_bvh_error *e, const mr_bvh *b, long lines)
{
    if (!(st == MR_ERR_PARSE || st == MR_ERR_NONFINITE || st == MR_ERR_RANGE) ||
        e->status != st || e->line < 1 || e->line > lines || !e->message[0] ||
        !all_zero(b, sizeof *b))
        return 0;
    for (const char *m = e->message; *m; m++)
        if (*m < 0x20 || *m > 0x7e)
            return 0;
    return 1;
}

static mr_status parse(const char *text, mr_bvh *b, mr_bvh_error *e)
{
    return mr_bvh_parse(text, strlen(text), b, e);
}

/* mr_bvh_parse_header then mr_bvh_parse_motion into a buffer of our own (b->motion set to it on
 * success, so that mr_bvh_free frees it; freed on failure). */
static mr_status two_step(const char *text, size_t len, mr_bvh *b, mr_bvh_error *e)
{
    mr_status st = mr_bvh_parse_header(text, len, b, e);
    if (st)
        return st;
    size_t total = b->frame_count * (size_t)b->channel_count;
    double *m = total ? malloc(total * sizeof *m) : NULL;
    if (total && !m)
        return MR_ERR_NOMEM;
    st = mr_bvh_parse_motion(text, len, b, m, e);
    if (st) {
        free(m);
        mr_bvh_free(b);
        return st;
    }
    b->motion = m;
    return MR_OK;
}

/* Expects text to fail with `st` on `line`, the message containing `part`. */
#define CHECK_FAILS(text, st, line, part) check_fails(__LINE__, text, st, line, part)
static void check_fails(int at, const char *text, mr_status want, long line, const char *part)
{
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = parse(text, &b, &e);
    int ok = st == want && e.line == line && strstr(e.message, part) != NULL &&
             proper_failure(st, &e, &b, count_lines(text, strlen(text)));
    CHECK_MSG(ok, "case at line %d: got status %d line %ld \"%s\", want %d line %ld \"...%s...\"",
              at, (int)st, e.line, e.message, (int)want, line, part);
    if (st == MR_OK)
        mr_bvh_free(&b);
    /* the two-step reading (header, then the frames into the caller's buffer) fails the same */
    mr_bvh_error e2;
    mr_status st2 = two_step(text, strlen(text), &b, &e2);
    CHECK_MSG(st2 == st && e2.line == e.line && strcmp(e2.message, e.message) == 0,
              "case at line %d, two steps: status %d line %ld \"%s\"", at, (int)st2, e2.line,
              e2.message);
    mr_bvh_free(&b);
}

/* ---------------------------------------------------------------------------------------------
 * Features
 * ------------------------------------------------------------------------------------------- */

static const char *const SMALL =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "  OFFSET 1 2 3\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT Chest\n"
    "  {\n"
    "    OFFSET 0 5.5 -0.25\n"
    "    CHANNELS 3 Yrotation Xrotation Zrotation\n"
    "    End Site\n"
    "    {\n"
    "      OFFSET 0 1 0\n"
    "    }\n"
    "  }\n"
    "  JOINT Leg\n"
    "  {\n"
    "    OFFSET 1e0 -2E1 .5\n"
    "    CHANNELS 6 Zrotation Yposition Xrotation Xposition Yrotation Zposition\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.0333333\n"
    "1 2 3 4 5 6 7 8 9 10 11 12 13 14 15\n"
    "-1 -2 -3 -4 -5 -6 -7 -8 -9 -10 -11 -12 -13 -14 1.5e-3\n";

static void test_small_file(void)
{
    mr_bvh b;
    mr_bvh_error e;
    CHECK_STATUS(parse(SMALL, &b, &e), MR_OK);
    CHECK(e.status == MR_OK && e.line == 0 && e.message[0] == '\0');
    CHECK(consistent(&b));
    CHECK(b.joint_count == 3 && b.channel_count == 15 && b.end_site_count == 1);
    CHECK(!strcmp(b.names[0], "Hips") && !strcmp(b.names[1], "Chest") && !strcmp(b.names[2], "Leg"));
    CHECK(b.parents[0] == -1 && b.parents[1] == 0 && b.parents[2] == 0);
    const double off[9] = {1, 2, 3, 0, 5.5, -0.25, 1, -20, 0.5};
    for (int i = 0; i < 9; i++)
        CHECK(b.offsets[i] == off[i]);
    CHECK(b.channel_start[0] == 0 && b.channel_start[1] == 6 && b.channel_start[2] == 9 &&
          b.channel_start[3] == 15);
    const unsigned char kinds[15] = {0, 1, 2, 5, 3, 4, 4, 3, 5, 5, 1, 3, 0, 4, 2};
    CHECK(memcmp(b.channels, kinds, 15) == 0);
    CHECK(b.end_site_parents[0] == 1 && b.end_site_offsets[0] == 0 && b.end_site_offsets[1] == 1 &&
          b.end_site_offsets[2] == 0);
    CHECK(b.frame_count == 2 && b.frame_time == 0.0333333);
    for (int i = 0; i < 15; i++)
        CHECK(b.motion[i] == i + 1);
    for (int i = 0; i < 14; i++)
        CHECK(b.motion[15 + i] == -(i + 1));
    CHECK(b.motion[29] == 1.5e-3);
    CHECK(!strcmp(mr_bvh_channel_name(b.channels[3]), "Zrotation"));
    CHECK(mr_bvh_channel_name(6) == NULL && mr_bvh_channel_name(-1) == NULL);
    mr_bvh_free(&b);
    CHECK(all_zero(&b, sizeof b));
    mr_bvh_free(&b); /* idempotent */
    mr_bvh_free(NULL);
}

/* The same file with other whitespace, line ends and letter case gives the same result. */
static void test_whitespace_and_case(void)
{
    mr_bvh ref, b;
    CHECK_STATUS(parse(SMALL, &ref, NULL), MR_OK);
    const char *const seps[] = {"\r\n", "\r", "\n\n", " \t\n", "\n\f\v"};
    for (size_t s = 0; s < sizeof seps / sizeof *seps; s++) {
        char buf[4096] = "";
        size_t n = strlen(SMALL), k = 0;
        for (size_t i = 0; i < n; i++) {
            if (SMALL[i] == '\n') {
                strcpy(buf + k, seps[s]);
                k += strlen(seps[s]);
            } else if (SMALL[i] == ' ' && (i + 1) % 3 == 0) {
                buf[k++] = '\t'; /* tabs between some words */
            } else {
                buf[k++] = (s % 2 && SMALL[i] >= 'A' && SMALL[i] <= 'Z') ? SMALL[i] + 32 : SMALL[i];
            }
        }
        buf[k] = '\0';
        /* lower-casing the keywords also lower-cased the names: compare them so */
        mr_bvh_error e;
        mr_status st = parse(buf, &b, &e);
        CHECK_MSG(st == MR_OK, "separator %zu: %s (line %ld)", s, e.message, e.line);
        if (st)
            continue;
        CHECK(b.joint_count == ref.joint_count && b.channel_count == ref.channel_count &&
              b.frame_count == ref.frame_count);
        CHECK(memcmp(b.channels, ref.channels, 15) == 0);
        CHECK(memcmp(b.motion, ref.motion, 30 * sizeof(double)) == 0);
        CHECK(memcmp(b.offsets, ref.offsets, 9 * sizeof(double)) == 0);
        mr_bvh_free(&b);
    }
    /* a UTF-8 byte order mark, and a lone CR: errors still name the right line */
    CHECK_STATUS(parse("\xEF\xBB\xBFHIERARCHY\rROOT a\r{\rOFFSET 0 0 0\r}\rMOTION\rFrames: 0\r"
                       "Frame Time: 1\r", &b, NULL), MR_OK);
    mr_bvh_free(&b);
    CHECK_FAILS("HIERARCHY\rROOT a\r\n{\r\rOFFSET 0 0 x\n}", MR_ERR_PARSE, 5, "z of OFFSET");
    mr_bvh_free(&ref);
}

static void test_channel_layouts(void)
{
    /* 0 channels (written and omitted), 1, 2, 4, 5 and 6 channels at non-root joints, several roots,
     * a name with spaces, "{" on the name line, a named End Site, Frames: without a space. */
    const char *text =
        "HIERARCHY\nROOT first root {\nOFFSET 0 0 0\nCHANNELS 0\n"
        "JOINT a {\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n}\n"
        "JOINT b\n{\nOFFSET 0 1 0\nCHANNELS 2 Yposition Xrotation\n"
        "  End Site tip {\n OFFSET 1 1 1\n }\n  End Site\n{\nOFFSET 2 2 2\n}\n}\n}\n"
        "ROOT second\n{\nOFFSET 5 5 5\n"
        "JOINT c\n{\nOFFSET 0 0 0\nCHANNELS 4 Xrotation Yrotation Zrotation Zposition\n}\n"
        "JOINT d\n{\nOFFSET 0 0 0\nCHANNELS 5 xposition YPOSITION Zposition Xrotation Yrotation\n}\n"
        "JOINT e\n{\nOFFSET 0 0 0\nCHANNELS 6 Xrotation Xposition Yrotation Yposition Zrotation "
        "Zposition\n}\n}\n"
        "MOTION\nFrames:1\nFrame Time:\t1e-2\n"
        "1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18";
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = parse(text, &b, &e);
    CHECK_MSG(st == MR_OK, "%s (line %ld)", e.message, e.line);
    if (st)
        return;
    CHECK(consistent(&b));
    CHECK(b.joint_count == 7 && b.channel_count == 18 && b.end_site_count == 2);
    CHECK(!strcmp(b.names[0], "first root") && !strcmp(b.names[3], "second"));
    const int parents[7] = {-1, 0, 0, -1, 3, 3, 3}, starts[8] = {0, 0, 1, 3, 3, 7, 12, 18};
    for (int j = 0; j < 7; j++)
        CHECK(b.parents[j] == parents[j]);
    for (int j = 0; j < 8; j++)
        CHECK(b.channel_start[j] == starts[j]);
    CHECK(b.end_site_parents[0] == 2 && b.end_site_parents[1] == 2 && b.end_site_offsets[3] == 2);
    CHECK(b.channels[7] == MR_BVH_XPOSITION && b.channels[8] == MR_BVH_YPOSITION);
    CHECK(b.frame_time == 1e-2 && b.frame_count == 1 && b.motion[17] == 18);
    mr_bvh_free(&b);
}

/* Frames: 0, blank lines between frames, a missing final newline, no channels at all. */
static void test_frame_counts(void)
{
    mr_bvh b;
    const char *head = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation "
                       "Zrotation\n}\nMOTION\n";
    char buf[512];
    snprintf(buf, sizeof buf, "%sFrames: 0\nFrame Time: 0.5\n\n  \n", head);
    CHECK_STATUS(parse(buf, &b, NULL), MR_OK);
    CHECK(b.frame_count == 0 && b.motion == NULL && b.channel_count == 3 && consistent(&b));
    mr_bvh_free(&b);
    snprintf(buf, sizeof buf, "%sFrames: 3\nFrame Time: 0.5\n1 2 3\n\n4 5 6\n \t\n7 8 9", head);
    CHECK_STATUS(parse(buf, &b, NULL), MR_OK);
    CHECK(b.frame_count == 3 && b.motion[8] == 9 && consistent(&b));
    mr_bvh_free(&b);
    /* no channels: frames have no lines, so only whitespace may follow */
    CHECK_STATUS(parse("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 7\nFrame Time: 1\n\n",
                       &b, NULL), MR_OK);
    CHECK(b.frame_count == 7 && b.channel_count == 0 && b.motion == NULL && consistent(&b));
    mr_bvh_free(&b);
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 7\nFrame Time: 1\n1\n",
                MR_ERR_PARSE, 9, "no joint has channels");
}

/* Numbers: the reader's value is strtod's (correctly rounded; an oracle not written here). */
enum { NUM_FRAMES = 400, NUM_COLS = 6, NUM_LEN = 48 };

/* Any shape: up to 25 digits, any point position, exponents near 0 and near the limits. */
static void long_number(char *s)
{
    size_t n = 0;
    unsigned sign = rnd_below(3);
    if (sign)
        s[n++] = sign == 1 ? '-' : '+';
    unsigned digits = 1 + rnd_below(25), point = rnd_below(digits + 2);
    for (unsigned d = 0; d < digits; d++) {
        if (d == point)
            s[n++] = '.';
        s[n++] = (char)('0' + rnd_below(10));
    }
    if (point == digits)
        s[n++] = '.';
    unsigned ek = rnd_below(4);
    if (ek == 1)
        n += (size_t)sprintf(s + n, "e%d", (int)rnd_below(61) - 30);
    else if (ek == 2)
        n += (size_t)sprintf(s + n, "E%+d", (int)rnd_below(40) + (rnd_below(2) ? 280 : -330));
    s[n] = '\0';
    if (!isfinite(strtod(s, NULL)))
        strcpy(s, "1e308");
}

/* The shapes motion data is written in ("-161.6986", "0.0000", "5.", ".5", "+42"): the
 * reader's fastest path. */
static void short_number(char *s)
{
    size_t n = 0;
    unsigned sign = rnd_below(4);
    if (sign)
        s[n++] = sign == 3 ? '+' : '-';
    unsigned in = rnd_below(5), fr = rnd_below(9), point = rnd_below(8) > 0;
    if (in + fr == 0)
        in = 1;
    for (unsigned d = 0; d < in; d++)
        s[n++] = (char)('0' + rnd_below(10));
    if (point || fr) {
        s[n++] = '.';
        for (unsigned d = 0; d < fr; d++)
            s[n++] = (char)('0' + rnd_below(10));
    }
    s[n] = '\0';
}

/* The shapes of printf's %g and of exporters that write exponents ("-9.23872e-007",
 * "1.61026e-005", "0.000186352", "4E+2"): 1 to 15 significant bytes, then (most of the time) an
 * exponent of 1 to 3 digits, beyond the exactly representable range too ("1e-40"). */
static void exponent_number(char *s)
{
    size_t n = 0;
    unsigned sign = rnd_below(3);
    if (sign)
        s[n++] = sign == 2 ? '+' : '-';
    unsigned in = rnd_below(4), fr = rnd_below(12);
    if (in + fr == 0)
        in = 1;
    for (unsigned d = 0; d < in; d++)
        s[n++] = (char)('0' + rnd_below(10));
    if (fr) {
        s[n++] = '.';
        for (unsigned d = 0; d < fr; d++)
            s[n++] = (char)('0' + rnd_below(10));
    }
    if (rnd_below(4)) {
        s[n++] = rnd_below(2) ? 'e' : 'E';
        unsigned es = rnd_below(3);
        if (es)
            s[n++] = es == 2 ? '+' : '-';
        unsigned nd = 1 + rnd_below(3);
        for (unsigned d = 0; d < nd; d++)
            s[n++] = (char)('0' + (d + 1 < nd ? rnd_below(2) : rnd_below(10)));
    }
    s[n] = '\0';
}

/* A file of NUM_FRAMES lines of NUM_COLS numbers made by `make` (lines ended by eol: LF takes the
 * fast frame lines, CR LF the general path), parsed and compared with strtod value by value. */
static void check_numbers(void (*make)(char *), const char *eol, const char *what)
{
    static char text[NUM_FRAMES * NUM_COLS * (NUM_LEN + 2) + 512];
    static char nums[NUM_FRAMES * NUM_COLS][NUM_LEN];
    size_t k = (size_t)snprintf(text, sizeof text,
                                "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition "
                                "Yposition Zposition Xrotation Yrotation Zrotation\n}\n"
                                "MOTION\nFrames: %d\nFrame Time: 1\n", NUM_FRAMES);
    for (int i = 0; i < NUM_FRAMES * NUM_COLS; i++) {
        make(nums[i]);
        const char *sep = (i % NUM_COLS == NUM_COLS - 1) ? eol : (i % 3 ? " " : "\t ");
        k += (size_t)sprintf(text + k, "%s%s", nums[i], sep);
    }
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = mr_bvh_parse(text, k, &b, &e);
    CHECK_MSG(st == MR_OK, "%s: %s (line %ld)", what, e.message, e.line);
    if (st)
        return;
    long bad = 0;
    for (int i = 0; i < NUM_FRAMES * NUM_COLS; i++) {
        double want = strtod(nums[i], NULL);
        if (memcmp(&want, &b.motion[i], sizeof want) != 0 && bad++ < 5)
            fprintf(stderr, "number '%s': got %.17g, strtod %.17g\n", nums[i], b.motion[i], want);
    }
    CHECK_MSG(bad == 0, "%s: %ld of %d numbers differ from strtod", what, bad,
              NUM_FRAMES * NUM_COLS);
    mr_bvh_free(&b);
}

static void test_numbers_match_strtod(void)
{
    check_numbers(long_number, "\n", "long numbers, LF");
    check_numbers(short_number, "\n", "short numbers, LF");
    check_numbers(short_number, "\r\n", "short numbers, CR LF");
    check_numbers(exponent_number, "\n", "exponent numbers, LF");
    check_numbers(exponent_number, "\r\n", "exponent numbers, CR LF");
    mr_bvh b;
    mr_bvh_error e;
    mr_status st;
    /* the edges of the fast path, and beyond */
    const char *const edge[] = {"9007199254740993", "9007199254740992e-22", "1e22", "1e23",
                                "123456789012345678901234567890", "0.1000000000000000055511151231257827",
                                "4.9406564584124654e-324", "2.4703282292062328e-324", "1e-400",
                                "1.7976931348623157e308", "-0", "00000000000000000000000012.5000",
                                "5.", ".5", "-.5e+1"};
    for (size_t i = 0; i < sizeof edge / sizeof *edge; i++) {
        char t[512];
        snprintf(t, sizeof t, "HIERARCHY\nROOT r\n{\nOFFSET %s 0 0\n}\nMOTION\nFrames: 0\n"
                 "Frame Time: 1\n", edge[i]);
        st = parse(t, &b, &e);
        double want = strtod(edge[i], NULL);
        CHECK_MSG(st == MR_OK && memcmp(&b.offsets[0], &want, sizeof want) == 0,
                  "'%s': status %d, got %.17g, strtod %.17g", edge[i], (int)st,
                  st ? 0.0 : b.offsets[0], want);
        mr_bvh_free(&b);
    }
}

/* Fast frame lines against the general path: random tokens over the bytes numbers are made of
 * ("0123456789.-+eE", lengths 1 to 14: valid numbers and near misses such as "1-2", "--1",
 * "1..2", ".", "-.", "1e", "+.e5"), among short numbers or (every other round) exponent
 * numbers, on LF lines, which take the fast line readers, and the same
 * text with CR LF, which the general loop reads. Both must give the same status, line and
 * message, and on success the same bits for every value. */
static void hostile_token(char *s)
{
    static const char alphabet[] = "0123456789.-+eE";
    size_t n = 1 + rnd_below(14);
    for (size_t i = 0; i < n; i++) {
        /* digits most of the time, so that many tokens are valid numbers */
        unsigned r = rnd_below(40);
        s[i] = r < 30 ? (char)('0' + r % 10) : alphabet[10 + (r - 30) % 5];
    }
    s[n] = '\0';
}

static void test_fast_lines_equal_the_general_path(void)
{
    enum { LINES = 30, COLS = 6, ROUNDS = 400 };
    static char lf[LINES * COLS * 24 + 512], crlf[LINES * COLS * 25 + 1024];
    long same_ok = 0, same_err = 0;
    for (int round = 0; round < ROUNDS; round++) {
        const char *head = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition "
                           "Zposition Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 30\n"
                           "Frame Time: 1\n";
        size_t a = (size_t)sprintf(lf, "%s", head);
        /* one bad token per round at most, in a random place (else nearly every round fails
         * on its first line) */
        int bad_at = (int)rnd_below(LINES * COLS * 2);
        for (int i = 0; i < LINES * COLS; i++) {
            char tok[32];
            if (i == bad_at)
                hostile_token(tok);
            else if (round & 1) /* exponents and long fractions: the fast path's slower case */
                exponent_number(tok);
            else
                short_number(tok);
            a += (size_t)sprintf(lf + a, "%s%s", tok, (i % COLS == COLS - 1) ? "\n" : " ");
        }
        size_t b = 0;
        for (size_t i = 0; i < a; i++) {
            if (lf[i] == '\n')
                crlf[b++] = '\r';
            crlf[b++] = lf[i];
        }
        mr_bvh x, y;
        mr_bvh_error ex, ey;
        mr_status sx = mr_bvh_parse(lf, a, &x, &ex), sy = mr_bvh_parse(crlf, b, &y, &ey);
        int same = sx == sy && ex.line == ey.line && strcmp(ex.message, ey.message) == 0;
        if (same && sx == MR_OK)
            same = memcmp(x.motion, y.motion, LINES * COLS * sizeof *x.motion) == 0;
        CHECK_MSG(same, "round %d: LF %d line %ld '%s', CR LF %d line %ld '%s'", round, (int)sx,
                  ex.line, ex.message, (int)sy, ey.line, ey.message);
        if (same && sx == MR_OK)
            same_ok++;
        else if (same)
            same_err++;
        mr_bvh_free(&x);
        mr_bvh_free(&y);
    }
    /* both kinds happened, so both were compared */
    CHECK_MSG(same_ok > 20 && same_err > 20, "%ld rounds parsed, %ld failed alike", same_ok,
              same_err);
}

/* ---------------------------------------------------------------------------------------------
 * Errors: one case (at least) per kind, each with its line and the words of its message
 * ------------------------------------------------------------------------------------------- */

#define HEAD1 "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
#define MOTION2 "MOTION\nFrames: 2\nFrame Time: 0.1\n"

static void test_errors(void)
{
    /* not a BVH file, empty, unexpected end of file at every stage */
    CHECK_FAILS("", MR_ERR_PARSE, 1, "expected HIERARCHY");
    CHECK_FAILS("\n\n", MR_ERR_PARSE, 2, "found end of file");
    CHECK_FAILS("HIERARCHIES\n", MR_ERR_PARSE, 1, "found 'HIERARCHIES'");
    CHECK_FAILS("HIERARCHY\n", MR_ERR_PARSE, 1, "unexpected end of file: expected ROOT");
    CHECK_FAILS("HIERARCHY\nROOT r\n", MR_ERR_PARSE, 2, "'{' after ROOT 'r'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\n", MR_ERR_PARSE, 3, "expected OFFSET in 'r'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 1 2", MR_ERR_PARSE, 4, "z of OFFSET, found end");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 1 2 3\n\n", MR_ERR_PARSE, 5,
                "unexpected end of file: expected '}' closing joint 'r' of line 2");
    CHECK_FAILS(HEAD1, MR_ERR_PARSE, 6, "unexpected end of file: expected ROOT or MOTION");
    CHECK_FAILS(HEAD1 "MOTION\n", MR_ERR_PARSE, 7, "'Frames:' after MOTION");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2\n", MR_ERR_PARSE, 8, "'Frame Time:'");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2\nFrame Time:", MR_ERR_PARSE, 9, "Frame Time, found end");
    /* truncated motion, extra frames, channel count mismatch on a frame line */
    CHECK_FAILS(HEAD1 MOTION2, MR_ERR_PARSE, 9, "truncated motion: expected 2 frames");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n", MR_ERR_PARSE, 10, "found 1 before the end");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n4 5\n", MR_ERR_PARSE, 11,
                "channel count mismatch: expected 3 values on frame 2's line, found 2");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3 4\n4 5 6\n", MR_ERR_PARSE, 10, "found 4");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n4 5 6\n7 8 9\n", MR_ERR_PARSE, 12,
                "the end of the file after the 2 frames of 'Frames: 2', found '7'");
    /* channels: unknown, repeated, too many, not a count, fewer names than the count */
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrot Zrotation\n",
                MR_ERR_PARSE, 5, "channel 2 of 3 (Xposition");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation xROTATION\n",
                MR_ERR_PARSE, 5, "found Xrotation twice");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 7 Xrotation\n", MR_ERR_PARSE, 5,
                "at most 6 channels in joint 'r', found CHANNELS 7");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 99999999999999999999999\n",
                MR_ERR_PARSE, 5, "CHANNELS above 1000");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS three\n", MR_ERR_PARSE, 5,
                "channel count (0 to 6)");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation\n"
                "JOINT j\n", MR_ERR_PARSE, 6, "channel 3 of 3");
    /* numbers: junk, NaN and infinity however spelled, overflow */
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 1.2.3 0\n", MR_ERR_PARSE, 4, "y of OFFSET, found '1.2.3'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 1e 0\n", MR_ERR_PARSE, 4, "found '1e'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 --1 0\n", MR_ERR_PARSE, 4, "found '--1'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 . 0\n", MR_ERR_PARSE, 4, "found '.'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 inf\n", MR_ERR_NONFINITE, 4, "finite number");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 -Infinity\n", MR_ERR_NONFINITE, 4, "finite");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 1e999 0 0\n", MR_ERR_NONFINITE, 4, "x of OFFSET");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n4 NaN 6\n", MR_ERR_NONFINITE, 11,
                "finite number for value 2 of frame 2, found 'NaN'");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 -1.#IND00\n", MR_ERR_NONFINITE, 10, "value 3 of frame 1");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 1.#INF\n", MR_ERR_NONFINITE, 10, "finite");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n4 5 6x\n", MR_ERR_PARSE, 11, "found '6x'");
    CHECK_FAILS(HEAD1 MOTION2 "1 2 3\n4 5 \0016\n", MR_ERR_PARSE, 11, "found '\\x016'");
    /* frame time and frame count */
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2\nFrame Time: 0\n", MR_ERR_RANGE, 9, "frame time > 0, found '0'");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2\nFrame Time: -0.03\n", MR_ERR_RANGE, 9, "found '-0.03'");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2\nFrame Time: nan\n", MR_ERR_NONFINITE, 9, "Frame Time");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: -2\nFrame Time: 1\n", MR_ERR_PARSE, 8, "whole number of frames");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 2.0\nFrame Time: 1\n", MR_ERR_PARSE, 8, "found '2.0'");
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 999999999999999999999999\nFrame Time: 1\n", MR_ERR_RANGE,
                8, "fits in memory");
    /* frames x channels overflowing size_t: refused before any allocation */
    char big[512];
    snprintf(big, sizeof big, HEAD1 "MOTION\nFrames: %zu\nFrame Time: 1\n1 2 3\n", SIZE_MAX / 2);
    CHECK_FAILS(big, MR_ERR_RANGE, 9, "fits in memory");
    /* a lying count that fits: the buffer is bounded by the file, the error is the truncation */
    CHECK_FAILS(HEAD1 "MOTION\nFrames: 100000000000\nFrame Time: 1\n1 2 3\n", MR_ERR_PARSE, 10,
                "truncated motion: expected 100000000000 frames");
    /* nesting */
    CHECK_FAILS("HIERARCHY\nJOINT j\n", MR_ERR_PARSE, 2, "expected ROOT, found 'JOINT'");
    CHECK_FAILS("HIERARCHY\nROOT r\nOFFSET 0 0 0\n", MR_ERR_PARSE, 3, "'{' after ROOT 'r', found 'OFFSET'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nROOT s\n", MR_ERR_PARSE, 5,
                "JOINT, End Site or '}' in joint 'r' of line 2, found 'ROOT'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nJOINT j\n{\nOFFSET 0 0 0\n}\nMOTION\n",
                MR_ERR_PARSE, 9, "in joint 'r' of line 2, found 'MOTION'");
    CHECK_FAILS(HEAD1 "}\n", MR_ERR_PARSE, 7, "expected ROOT or MOTION, found '}'");
    CHECK_FAILS("HIERARCHY\nEnd Site\n", MR_ERR_PARSE, 2, "End Site outside any joint");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nEnd Sight\n", MR_ERR_PARSE, 5, "'Site' after 'End'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nEnd Site\n{\nOFFSET 0 0 0\nJOINT j\n",
                MR_ERR_PARSE, 8, "'}' closing the End Site, found 'JOINT'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nEnd Site\nOFFSET 0 0 0\n", MR_ERR_PARSE, 6,
                "'{' after End Site");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nCHANNELS 0\n", MR_ERR_PARSE, 4, "OFFSET in 'r', found 'CHANNELS'");
    CHECK_FAILS("HIERARCHY\nROOT r\n{{\n", MR_ERR_PARSE, 3, "found '{{'");
    /* names */
    CHECK_FAILS("HIERARCHY\nROOT\n{\n", MR_ERR_PARSE, 2, "a joint name after ROOT, found the end");
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nJOINT {\n", MR_ERR_PARSE, 5,
                "joint name after JOINT, found '{'");
    CHECK_FAILS("HIERARCHY\nROOT a\001b\n", MR_ERR_PARSE, 2, "without control characters, found 'a\\x01b'");
    CHECK_FAILS("HIERARCHY\nROOT caf\xC3\n", MR_ERR_PARSE, 2, "UTF-8 joint name, found 'caf\\xC3'");
    CHECK_FAILS("HIERARCHY\nROOT \xC0\xAF\n", MR_ERR_PARSE, 2, "UTF-8"); /* overlong '/' */
    CHECK_FAILS("HIERARCHY\nROOT \xED\xA0\x80\n", MR_ERR_PARSE, 2, "UTF-8"); /* a surrogate */
    CHECK_FAILS("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nJOINT a\n{\nOFFSET 0 0 0\n}\nJOINT b\n{\n"
                "OFFSET 0 0 0\n}\nJOINT a\n{\nOFFSET 0 0 0\n}\n}\nMOTION\nFrames: 0\nFrame Time: 1\n",
                MR_ERR_PARSE, 13, "unique joint names, found 'a' again (first on line 5)");
    mr_bvh b;
    CHECK_STATUS(parse("HIERARCHY\nROOT caf\xC3\xA9 \xF0\x9F\x98\x80\n{\nOFFSET 0 0 0\n}\nMOTION\n"
                       "Frames: 0\nFrame Time: 1\n", &b, NULL), MR_OK);
    CHECK(b.joint_count == 1 && !strcmp(b.names[0], "caf\xC3\xA9 \xF0\x9F\x98\x80"));
    mr_bvh_free(&b);
    /* NULL arguments; text NULL with length 0 is an empty file */
    mr_bvh_error e;
    CHECK_STATUS(mr_bvh_parse("x", 1, NULL, &e), MR_ERR_ARG);
    CHECK(e.status == MR_ERR_ARG && e.line == 0);
    CHECK_STATUS(mr_bvh_parse(NULL, 3, &b, &e), MR_ERR_ARG);
    CHECK_STATUS(mr_bvh_parse(NULL, 0, &b, &e), MR_ERR_PARSE);
    CHECK(e.line == 1 && all_zero(&b, sizeof b));
    /* a NUL byte inside the given length is a stray byte, not the end */
    static const char with_nul[] = HEAD1 "MOTION\nFrames: 0\nFrame Time: 1\n\0";
    CHECK_STATUS(mr_bvh_parse(with_nul, sizeof with_nul - 1, &b, &e), MR_ERR_PARSE);
    CHECK_MSG(e.line == 10 && strstr(e.message, "found '\\x00'") != NULL, "%ld %s", e.line, e.message);
}

/* More than MR_BVH_MAX_JOINTS joints: refused (a 25 MB file, written once). */
static void test_too_many_joints(void)
{
    const char head[] = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n";
    const char joint[] = "JOINT a\n{\nOFFSET 0 0 0\n}\n";
    size_t n = sizeof head - 1 + (size_t)MR_BVH_MAX_JOINTS * (sizeof joint - 1);
    char *text = malloc(n);
    if (!text) {
        CHECK_MSG(0, "cannot allocate the %zu-byte test file", n);
        return;
    }
    memcpy(text, head, sizeof head - 1);
    for (size_t k = 0, at = sizeof head - 1; k < MR_BVH_MAX_JOINTS; k++, at += sizeof joint - 1)
        memcpy(text + at, joint, sizeof joint - 1);
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = mr_bvh_parse(text, n, &b, &e);
    CHECK_MSG(st == MR_ERR_RANGE && e.line == 1 + 4L * MR_BVH_MAX_JOINTS &&
                  strstr(e.message, "at most 1000000 joints"),
              "got %d line %ld: %s", (int)st, e.line, e.message);
    CHECK(all_zero(&b, sizeof b));
    free(text);
}

/* ---------------------------------------------------------------------------------------------
 * Fuzz pass over the shared files
 * ------------------------------------------------------------------------------------------- */

/* What SOURCES.txt beside the files states about them (counted by another reader). */
typedef struct known_file {
    const char *name;
    int joints, channels, end_sites;
    size_t frames;
    double frame_time;
} known_file;

static const known_file KNOWN[] = {
    {"bvhtoolbox_walk01.bvh", 19, 60, 5, 101, 0.0416667},
    {"cmu31_jumping_jacks.bvh", 31, 96, 7, 125, .03333},
    {"fair1_dab.bvh", 27, 84, 7, 339, 0.0333333},
    {"rokoko_jesse_dance.bvh", 60, 183, 13, 1007, 0.010000},
};

/* The bytes replacing one byte of a file: structure, separators, signs, exponents, NaN's first
 * letter, a point, a digit and NUL. */
static const char HOSTILE[] = {'\0', '{', '}', '\n', '-', 'e', 'n', '.', '7', ' '};
#define N_HOSTILE ((int)sizeof HOSTILE)

/* Sampling of the parts too large to do exhaustively under ASan (see fuzz_file). */
#define MOTION_PREFIXES 200  /* prefix lengths spread evenly over the motion part */
#define TAIL_PREFIXES 16     /* and every one of the last bytes */
#define WINDOWS 6            /* motion lines corrupted inside a 3-frame window file */
#define WINDOW_STRIDE 3      /* every 3rd byte of such a line */
#define FULL_CORRUPTIONS 4   /* bytes of the motion corrupted in the whole file */

typedef struct fuzz_stats {
    long parses, ok, broken;
} fuzz_stats;

/* One parse of buf[0..n): a consistent success, or a proper failure on a line >= min_line (a
 * corruption on line L cannot be reported before L: everything before it parsed as the original). */
static void fuzz_one(const char *buf, size_t n, long min_line, fuzz_stats *fs, const char *what,
                     size_t where, int must_fail)
{
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = mr_bvh_parse(buf, n, &b, &e);
    fs->parses++;
    int good;
    if (st == MR_OK) {
        fs->ok++;
        good = !must_fail && consistent(&b);
        mr_bvh_free(&b);
    } else {
        good = proper_failure(st, &e, &b, count_lines(buf, n)) && e.line >= min_line;
    }
    if (!good) {
        fs->broken++;
        if (fs->broken <= 5)
            fprintf(stderr, "fuzz: %s at byte %zu (of %zu): status %d, line %ld (min %ld, of %ld): %s\n",
                    what, where, n, (int)st, e.line, min_line, count_lines(buf, n), e.message);
    }
}

/* Every single-byte corruption by HOSTILE of buf[from..to) with the given stride. */
static void corrupt_range(char *buf, size_t n, size_t from, size_t to, size_t stride,
                          fuzz_stats *fs, const char *what, long *count)
{
    long line = line_of(buf, n, from); /* then kept up to date: line_of is O(n) */
    for (size_t i = from; i < to; i += stride) {
        char orig = buf[i];
        for (int h = 0; h < N_HOSTILE; h++) {
            if (HOSTILE[h] == orig)
                continue;
            buf[i] = HOSTILE[h];
            fuzz_one(buf, n, line, fs, what, i, 0);
            (*count)++;
        }
        buf[i] = orig;
        for (size_t j = i; j < i + stride && j < n; j++)
            line += ends_line(buf, n, j);
    }
}

/* A file made of the header with "Frames: <frames>" and the motion lines [first, first+frames). */
static char *small_copy(const char *data, size_t frames_at, size_t time_at, size_t header_end,
                        const size_t *line_starts, size_t first, size_t frames, size_t *len)
{
    char fl[32];
    int fn = snprintf(fl, sizeof fl, "Frames: %zu\n", frames);
    size_t body = line_starts[first + frames] - line_starts[first];
    size_t n = frames_at + (size_t)fn + (header_end - time_at) + body;
    char *s = malloc(n);
    if (!s)
        return NULL;
    memcpy(s, data, frames_at);
    memcpy(s + frames_at, fl, (size_t)fn);
    memcpy(s + frames_at + fn, data + time_at, header_end - time_at);
    memcpy(s + frames_at + fn + (header_end - time_at), data + line_starts[first], body);
    *len = n;
    return s;
}

/*
 * One shared file. Covered:
 *   1. the whole file parses, with the sizes SOURCES.txt states;
 *   2. every prefix from 0 bytes to the end of the first motion line (each must fail), then
 *      MOTION_PREFIXES lengths evenly spread over the motion and each of the last TAIL_PREFIXES;
 *   3. the "mini" file = the header verbatim but "Frames: 2", and the first 2 motion lines: every
 *      prefix, and every byte replaced by each HOSTILE byte (so every header byte is corrupted in
 *      every way; the original frame count's digits are the one header part replaced by "2");
 *   4. WINDOWS motion lines spread evenly over the file, each the middle of a 3-frame window file
 *      (header with "Frames: 3" and lines k-1, k, k+1): every WINDOW_STRIDE-th byte of line k
 *      replaced by each HOSTILE byte;
 *   5. FULL_CORRUPTIONS bytes spread over the motion part corrupted in the whole file (each
 *      HOSTILE byte): the parse of a full-size corrupted file.
 */
static void fuzz_file(const char *dir, const char *name)
{
    char path[8192 + 256];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "rb");
    CHECK_MSG(f != NULL, "cannot open %s", path);
    if (!f)
        return;
    char *data = NULL;
    size_t n = 0, cap = 0;
    for (;;) {
        if (n == cap) {
            cap = cap ? 2 * cap : 1 << 16;
            char *d = realloc(data, cap);
            if (!d)
                break;
            data = d;
        }
        size_t got = fread(data + n, 1, cap - n, f);
        n += got;
        if (got == 0)
            break;
    }
    fclose(f);
    clock_t t0 = clock();
    fuzz_stats fs = {0, 0, 0};

    /* 1. the whole file */
    mr_bvh b;
    mr_bvh_error e;
    mr_status st = mr_bvh_parse(data, n, &b, &e);
    CHECK_MSG(st == MR_OK, "%s: %s (line %ld)", name, e.message, e.line);
    if (st) {
        free(data);
        return;
    }
    CHECK(consistent(&b));
    for (size_t k = 0; k < sizeof KNOWN / sizeof *KNOWN; k++) {
        const known_file *kf = &KNOWN[k];
        if (strcmp(kf->name, name) == 0)
            CHECK_MSG(b.joint_count == kf->joints && b.channel_count == kf->channels &&
                          b.end_site_count == kf->end_sites && b.frame_count == kf->frames &&
                          b.frame_time == kf->frame_time,
                      "%s: %d joints, %d channels, %d End Sites, %zu frames, frame time %g",
                      name, b.joint_count, b.channel_count, b.end_site_count, b.frame_count,
                      b.frame_time);
    }
    size_t frames = b.frame_count;
    mr_bvh b2;
    st = two_step(data, n, &b2, &e);
    CHECK_MSG(st == MR_OK && b2.frame_count == frames && b2.channel_count == b.channel_count &&
                  memcmp(b2.motion, b.motion, frames * (size_t)b.channel_count * sizeof(double)) == 0,
              "%s: the two-step reading differs (%s)", name, e.message);
    if (st == MR_OK)
        mr_bvh_free(&b2);
    mr_bvh_free(&b);

    /* where the header parts and the motion lines are */
    const char *fr = strstr(data, "Frames:"), *ft = fr ? strstr(fr, "Frame Time:") : NULL;
    const char *he = ft ? strchr(ft, '\n') : NULL;
    CHECK_MSG(he != NULL && frames >= 4, "%s: no 'Frames:' / 'Frame Time:' lines found", name);
    if (!he || frames < 4) {
        free(data);
        return;
    }
    size_t frames_at = (size_t)(fr - data), time_at = (size_t)(ft - data);
    size_t header_end = (size_t)(he - data) + 1;
    size_t *starts = malloc((frames + 1) * sizeof *starts), nl = 0;
    for (size_t i = header_end; i < n && nl <= frames; i++)
        if (i == header_end || data[i - 1] == '\n')
            starts[nl++] = i;
    if (nl == frames)
        starts[nl++] = n;
    CHECK_MSG(nl == frames + 1, "%s: %zu motion lines, want %zu", name, nl, frames);
    if (nl != frames + 1) {
        free(starts);
        free(data);
        return;
    }

    /* 2. prefixes of the whole file */
    long prefixes = 0, corruptions = 0;
    for (size_t k = 0; k <= starts[1]; k++, prefixes++)
        fuzz_one(data, k, 1, &fs, "prefix", k, 1);
    for (size_t s = 1; s <= MOTION_PREFIXES; s++, prefixes++) {
        size_t k = starts[1] + (n - starts[1]) * s / (MOTION_PREFIXES + 1);
        fuzz_one(data, k, 1, &fs, "prefix", k, 0);
    }
    for (size_t k = n - TAIL_PREFIXES; k <= n; k++, prefixes++)
        fuzz_one(data, k, 1, &fs, "prefix", k, 0);

    /* 3. the mini file: every prefix, every byte corrupted */
    size_t mn;
    char *mini = small_copy(data, frames_at, time_at, header_end, starts, 0, 2, &mn);
    if (mini) {
        for (size_t k = 0; k <= mn; k++, prefixes++)
            fuzz_one(mini, k, 1, &fs, "mini prefix", k, 0);
        corrupt_range(mini, mn, 0, mn, 1, &fs, "mini corruption", &corruptions);
        free(mini);
    }

    /* 4. motion windows */
    for (size_t w = 0; w < WINDOWS; w++) {
        size_t k = 1 + (frames - 3) * w / (WINDOWS - 1); /* 1 .. frames-2 */
        size_t wn;
        char *win = small_copy(data, frames_at, time_at, header_end, starts, k - 1, 3, &wn);
        if (!win)
            continue;
        size_t line_k = wn - (starts[k + 2] - starts[k]);
        corrupt_range(win, wn, line_k, line_k + (starts[k + 1] - starts[k]), WINDOW_STRIDE, &fs,
                      "window corruption", &corruptions);
        free(win);
    }

    /* 5. the whole file corrupted in the motion part */
    for (size_t c = 0; c < FULL_CORRUPTIONS; c++) {
        size_t i = header_end + (n - header_end) * (2 * c + 1) / (2 * FULL_CORRUPTIONS);
        corrupt_range(data, n, i, i + 1, 1, &fs, "file corruption", &corruptions);
    }

    double secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
    printf("fuzz %s: %zu bytes (header %zu): %ld parses = %ld prefixes + %ld corruptions; "
           "%ld ok, %ld failed properly, %ld broken; %.1f s\n", name, n, header_end, fs.parses,
           prefixes, corruptions, fs.ok, fs.parses - fs.ok - fs.broken, fs.broken, secs);
    CHECK_MSG(fs.broken == 0, "%s: %ld parses broke the promise", name, fs.broken);
    free(starts);
    free(data);
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(const char *const *)a, *(const char *const *)b);
}

static void fuzz_shared_files(const char *argv0)
{
    char dir[4096];
    const char *env = getenv("MAREY_BVH_DIR");
    if (env && env[0]) {
        snprintf(dir, sizeof dir, "%s", env);
    } else {
        /* argv0 is <repo>/tests/c/bin/test_bvh: the data is <repo>/../shared/data/bvh */
        const char *slash = strrchr(argv0, '/');
        int len = slash ? (int)(slash - argv0) : 1;
        snprintf(dir, sizeof dir, "%.*s/../../../../shared/data/bvh", len, slash ? argv0 : ".");
    }
    DIR *d = opendir(dir);
    if (!d) {
        printf("fuzz: SKIPPED, no BVH files at %s (set MAREY_BVH_DIR or put shared/data/bvh "
               "beside the repository)\n", dir);
        return;
    }
    char *names[64];
    size_t count = 0;
    struct dirent *ent;
    while ((ent = readdir(d)) != NULL && count < 64) {
        size_t l = strlen(ent->d_name);
        if (l > 4 && strcmp(ent->d_name + l - 4, ".bvh") == 0)
            names[count++] = strdup(ent->d_name);
    }
    closedir(d);
    qsort(names, count, sizeof *names, cmp_str);
    if (count == 0)
        printf("fuzz: SKIPPED, no .bvh file in %s\n", dir);
    for (size_t i = 0; i < count; i++) {
        fuzz_file(dir, names[i]);
        free(names[i]);
    }
}

int main(int argc, char **argv)
{
    (void)argc;
    test_small_file();
    test_whitespace_and_case();
    test_channel_layouts();
    test_frame_counts();
    test_numbers_match_strtod();
    test_fast_lines_equal_the_general_path();
    test_errors();
    test_too_many_joints();
    fuzz_shared_files(argv[0]);
    return CHECK_SUMMARY();
}
