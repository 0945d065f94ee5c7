/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bvh.c -- the BVH reader (see bvh.h for the format read, the decisions and the error kinds).
 *
 * One pass over the bytes with a cursor, no recursion (an explicit stack of open joints), no
 * copy of the input. The hierarchy goes into growing scratch arrays (parser); once it is
 * complete they become the result's arrays, and the motion buffer is allocated once, at its
 * exact size (or the caller's: mr_bvh_parse_header + mr_bvh_parse_motion), when "Frames:" is
 * known. Every failure takes the same path: mr_bvh_parse frees the
 * scratch arrays and everything of the result, so *out is either complete or zeroed.
 * Numbers and frame lines are scanned by bvh_scan_internal.h (how, and why it is exact, there);
 * a frame line the fast path does not take goes through the general loop of motion_values,
 * which also writes every error message.
 */
#include "bvh.h"
#include "bvh_scan_internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const channel_names[MR_BVH_CHANNEL_KINDS] = {
    "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation",
};
/* The same in lower case, for case-insensitive matching; every name has CHANNEL_NAME_LEN bytes. */
static const char *const channel_lower[MR_BVH_CHANNEL_KINDS] = {
    "xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation",
};
#define CHANNEL_NAME_LEN 9

const char *mr_bvh_channel_name(int kind)
{
    return (kind >= 0 && kind < MR_BVH_CHANNEL_KINDS) ? channel_names[kind] : NULL;
}

/* ---------------------------------------------------------------------------------------------
 * Scratch state
 * ------------------------------------------------------------------------------------------- */

typedef struct joint_rec {
    size_t name_at;   /* offset of its name in the name pool */
    long line;        /* line of its ROOT/JOINT keyword, for messages */
    int parent;
    int chan_start;
    double offset[3];
} joint_rec;

typedef struct end_rec {
    int parent;
    double offset[3];
} end_rec;

typedef struct parser {
    const unsigned char *begin, *p, *end;
    long line;                 /* 1-based line of *p */
    mr_bvh_error *err;
    joint_rec *joints;
    size_t joint_count, joint_cap;
    end_rec *ends;
    size_t end_count, end_cap;
    unsigned char *kinds;      /* channel kinds of all joints so far */
    size_t kind_count, kind_cap;
    char *pool;                /* names, each NUL-terminated */
    size_t pool_len, pool_cap;
    int *stack;                /* indices of the open joints, innermost last */
    size_t depth, stack_cap;
} parser;

static void parser_free(parser *ps)
{
    free(ps->joints);
    free(ps->ends);
    free(ps->kinds);
    free(ps->pool);
    free(ps->stack);
}

/* Room for `need` elements of `size` bytes at *data (capacity *cap): doubles the capacity, checks
 * every product against SIZE_MAX. Returns 0, or -1 with *data untouched. */
static int reserve(void **data, size_t *cap, size_t need, size_t size)
{
    if (need <= *cap)
        return 0;
    size_t nc = *cap ? *cap : 16;
    while (nc < need) {
        if (nc > SIZE_MAX / 2)
            return -1;
        nc *= 2;
    }
    if (nc > SIZE_MAX / size)
        return -1;
    void *nd = realloc(*data, nc * size);
    if (nd == NULL)
        return -1;
    *data = nd;
    *cap = nc;
    return 0;
}

/* reserve() for a typed pointer (void ** may not alias int ** etc.). */
#define RESERVE(ptr, cap, need)                                                              \
    (tmp_ = (void *)(ptr), reserve(&tmp_, &(cap), (need), sizeof *(ptr)) == 0                \
                               ? ((ptr) = tmp_, 0)                                           \
                               : -1)

/* ---------------------------------------------------------------------------------------------
 * Errors
 * ------------------------------------------------------------------------------------------- */

/* Appends s[0..n) to dst (capacity cap, always NUL-terminated) as printable ASCII: other bytes,
 * and the quote and backslash, become \xNN; more than `shown` bytes end in "...". */
static void put_escaped(char *dst, size_t cap, const unsigned char *s, size_t n, size_t shown)
{
    size_t len = strlen(dst);
    for (size_t i = 0; i < n && i < shown && len + 5 < cap; i++) {
        unsigned c = s[i];
        if (c >= 0x20 && c < 0x7f && c != '\'' && c != '\\')
            dst[len++] = (char)c;
        else
            len += (size_t)snprintf(dst + len, cap - len, "\\x%02X", c);
    }
    if (n > shown && len + 4 < cap) {
        memcpy(dst + len, "...", 3);
        len += 3;
    }
    dst[len] = '\0';
}

/* The line of the cursor for a message: at the end of the file, the last line of the file (not
 * the empty "line" after a final newline). */
static long here(const parser *ps)
{
    if (ps->p >= ps->end && ps->end > ps->begin && (ps->end[-1] == '\n' || ps->end[-1] == '\r'))
        return ps->line > 1 ? ps->line - 1 : 1;
    return ps->line;
}

/* "'word'" (the whitespace-delimited word at the cursor, escaped) or "end of file". */
static void found(const parser *ps, char *buf, size_t cap)
{
    if (ps->p >= ps->end) {
        snprintf(buf, cap, "end of file");
        return;
    }
    const unsigned char *q = ps->p;
    while (q < ps->end && !is_space(*q))
        q++;
    buf[0] = '\'';
    buf[1] = '\0';
    put_escaped(buf, cap - 1, ps->p, (size_t)(q - ps->p), 24);
    strcat(buf, "'");
}

/* Records the first error (status, line, message) and returns its status. */
static mr_status fail(parser *ps, mr_status st, long line, const char *fmt, ...)
{
    mr_bvh_error *e = ps->err;
    if (e->status != MR_OK)
        return e->status;
    e->status = st;
    e->line = line;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->message, sizeof e->message, fmt, ap);
    va_end(ap);
    return st;
}

/* fail() with "expected <what>, found <the word at the cursor>" at the cursor's line. */
static mr_status expected(parser *ps, const char *what)
{
    char f[128];
    found(ps, f, sizeof f);
    return fail(ps, MR_ERR_PARSE, here(ps), "expected %s, found %s", what, f);
}

static mr_status nomem(parser *ps)
{
    return fail(ps, MR_ERR_NOMEM, here(ps), "out of memory");
}

/* A joint's name for messages (escaped, shortened). */
static void joint_label(const parser *ps, size_t j, char *buf, size_t cap)
{
    const char *name = ps->pool + ps->joints[j].name_at;
    buf[0] = '\'';
    buf[1] = '\0';
    put_escaped(buf, cap - 1, (const unsigned char *)name, strlen(name), 32);
    strcat(buf, "'");
}

/* ---------------------------------------------------------------------------------------------
 * Lexing
 * ------------------------------------------------------------------------------------------- */

/* Skips whitespace and newlines, counting lines (LF, CR LF and a lone CR each end one). */
static void skip_space(parser *ps)
{
    const unsigned char *p = ps->p, *end = ps->end;
    while (p < end) {
        unsigned c = *p;
        if (is_hspace(c)) {
            p++;
        } else if (c == '\n') {
            ps->line++;
            p++;
        } else if (c == '\r') {
            ps->line++;
            p++;
            if (p < end && *p == '\n')
                p++;
        } else {
            break;
        }
    }
    ps->p = p;
}

static void skip_hspace(parser *ps)
{
    while (ps->p < ps->end && is_hspace(*ps->p))
        ps->p++;
}

/* Whether the bytes at the cursor start with kw[0..n) (lower case), case-insensitively. */
static int at_prefix_n(const parser *ps, const char *kw, size_t n)
{
    if ((size_t)(ps->end - ps->p) < n)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (lower(ps->p[i]) != (unsigned char)kw[i])
            return 0;
    return 1;
}

/* Skips whitespace; if the next word is kw[0..n) (lower case; a whole word: followed by
 * whitespace or the end), consumes it and returns 1. */
static int take_word_n(parser *ps, const char *kw, size_t n)
{
    skip_space(ps);
    if (!at_prefix_n(ps, kw, n))
        return 0;
    if (ps->p + n < ps->end && !is_space(ps->p[n]))
        return 0;
    ps->p += n;
    return 1;
}

/* For string literals (the length known at compile time: this runs for every keyword). */
#define at_prefix(ps, kw) at_prefix_n((ps), (kw), sizeof(kw) - 1)
#define take_word(ps, kw) take_word_n((ps), (kw), sizeof(kw) - 1)

/* The rest of the cursor's line after a keyword, trimmed, as [*s, *s + *n); a final "{" word is
 * taken off and reported in *brace. The cursor stops at the line's end (not consumed). */
static void rest_of_line(parser *ps, const unsigned char **s, size_t *n, int *brace)
{
    skip_hspace(ps);
    const unsigned char *a = ps->p, *b = ps->p;
    while (b < ps->end && *b != '\n' && *b != '\r')
        b++;
    ps->p = b;
    while (b > a && is_hspace(b[-1]))
        b--;
    *brace = 0;
    if (b > a && b[-1] == '{' && (b - 1 == a || is_hspace(b[-2]))) {
        *brace = 1;
        b--;
        while (b > a && is_hspace(b[-1]))
            b--;
    }
    *s = a;
    *n = (size_t)(b - a);
}

/* Whether s[0..n) is well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF). */
static int utf8_valid(const unsigned char *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        unsigned c = s[i];
        size_t len;
        uint32_t cp, min;
        if (c < 0x80) {
            i++;
            continue;
        } else if ((c & 0xE0) == 0xC0) {
            len = 2, cp = c & 0x1F, min = 0x80;
        } else if ((c & 0xF0) == 0xE0) {
            len = 3, cp = c & 0x0F, min = 0x800;
        } else if ((c & 0xF8) == 0xF0) {
            len = 4, cp = c & 0x07, min = 0x10000;
        } else {
            return 0;
        }
        if (n - i < len)
            return 0;
        for (size_t k = 1; k < len; k++) {
            if ((s[i + k] & 0xC0) != 0x80)
                return 0;
            cp = (cp << 6) | (s[i + k] & 0x3Fu);
        }
        if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
            return 0;
        i += len;
    }
    return 1;
}

/* A whole number (digits only) at the cursor after whitespace, at most `max`. */
static int scan_count(parser *ps, size_t max, size_t *out)
{
    skip_space(ps);
    const unsigned char *p = ps->p;
    size_t v = 0;
    if (!(p < ps->end && *p >= '0' && *p <= '9'))
        return -1;
    while (p < ps->end && *p >= '0' && *p <= '9') {
        size_t d = (size_t)(*p - '0');
        if (v > (max - d) / 10)
            return -2;
        v = v * 10 + d;
        p++;
    }
    if (p < ps->end && !is_space(*p))
        return -1;
    ps->p = p;
    *out = v;
    return 0;
}

/* One number after whitespace, for the header (OFFSET, Frame Time); `what` names it. */
static mr_status header_number(parser *ps, const char *what, double *out)
{
    skip_space(ps);
    int r = scan_number(&ps->p, ps->end, out);
    if (r == NUM_OK)
        return MR_OK;
    char f[128];
    found(ps, f, sizeof f);
    if (r == NUM_NONFINITE)
        return fail(ps, MR_ERR_NONFINITE, here(ps), "expected a finite number for %s, found %s",
                    what, f);
    return fail(ps, MR_ERR_PARSE, here(ps), "expected a number for %s, found %s", what, f);
}

/* ---------------------------------------------------------------------------------------------
 * Hierarchy
 * ------------------------------------------------------------------------------------------- */

/* "{" after the line of `keyword` (ROOT, JOINT: joint j; "End Site": j < 0), unless that line
 * already ended with it. Messages are built only on failure (this runs once per joint). */
static mr_status open_brace(parser *ps, int brace_on_line, const char *keyword, long j)
{
    if (brace_on_line || take_word(ps, "{"))
        return MR_OK;
    char label[160] = "", what[240];
    if (j >= 0)
        joint_label(ps, (size_t)j, label, sizeof label);
    snprintf(what, sizeof what, "'{' after %s%s%s", keyword, j >= 0 ? " " : "", label);
    return expected(ps, what);
}

/* OFFSET x y z of joint j (j < 0: of an End Site). */
static mr_status offset_line(parser *ps, double v[3], long j)
{
    if (!take_word(ps, "offset")) {
        char label[160] = "End Site", what[200];
        if (j >= 0)
            joint_label(ps, (size_t)j, label, sizeof label);
        snprintf(what, sizeof what, "OFFSET in %s", label);
        return expected(ps, what);
    }
    static const char *const axis[3] = {"x of OFFSET", "y of OFFSET", "z of OFFSET"};
    for (int i = 0; i < 3; i++) {
        mr_status st = header_number(ps, axis[i], &v[i]);
        if (st)
            return st;
    }
    return MR_OK;
}

/* The channel kind named by the word at the cursor (case-insensitively one of channel_lower,
 * a whole word), or -1. Its first letter is the axis and its second tells position from
 * rotation, so one name is compared, not six (this runs for every channel of every joint). */
static int channel_kind(const parser *ps)
{
    if ((size_t)(ps->end - ps->p) < CHANNEL_NAME_LEN)
        return -1;
    unsigned axis = lower(ps->p[0]) - 'x';
    if (axis > 2)
        return -1;
    int k = (lower(ps->p[1]) == 'p' ? MR_BVH_XPOSITION : MR_BVH_XROTATION) + (int)axis;
    const char *want = channel_lower[k];
    for (size_t i = 1; i < CHANNEL_NAME_LEN; i++)
        if (lower(ps->p[i]) != (unsigned char)want[i])
            return -1;
    if (ps->p + CHANNEL_NAME_LEN != ps->end && !is_space(ps->p[CHANNEL_NAME_LEN]))
        return -1;
    return k;
}

/* CHANNELS n k1 .. kn (optional) of joint j. */
static mr_status channels_line(parser *ps, size_t j)
{
    void *tmp_;
    if (!take_word(ps, "channels"))
        return MR_OK;
    char label[160];
    size_t n;
    int r = scan_count(ps, 1000, &n);
    if (r == -1)
        return expected(ps, "a channel count (0 to 6) after CHANNELS");
    if (r == -2 || n > MR_BVH_CHANNEL_KINDS) {
        char count[32];
        if (r == 0)
            snprintf(count, sizeof count, "%zu", n);
        else
            snprintf(count, sizeof count, "above 1000");
        joint_label(ps, j, label, sizeof label);
        return fail(ps, MR_ERR_PARSE, here(ps), "expected at most 6 channels in joint %s, found "
                    "CHANNELS %s", label, count);
    }
    if (RESERVE(ps->kinds, ps->kind_cap, ps->kind_count + n) != 0)
        return nomem(ps);
    unsigned seen = 0;
    for (size_t i = 0; i < n; i++) {
        skip_space(ps);
        int kind = channel_kind(ps);
        if (kind < 0) {
            char what[160];
            snprintf(what, sizeof what,
                     "channel %zu of %zu (Xposition, Yposition, Zposition, Xrotation, Yrotation "
                     "or Zrotation)", i + 1, n);
            return expected(ps, what);
        }
        if (seen & (1u << kind)) {
            joint_label(ps, j, label, sizeof label);
            return fail(ps, MR_ERR_PARSE, here(ps), "expected each channel once in joint %s, "
                        "found %s twice", label, channel_names[kind]);
        }
        seen |= 1u << kind;
        ps->p += CHANNEL_NAME_LEN;
        ps->kinds[ps->kind_count++] = (unsigned char)kind;
    }
    return MR_OK;
}

/* ROOT or JOINT (the keyword consumed, on line `line`): name, "{", OFFSET, CHANNELS; pushes it. */
static mr_status joint_header(parser *ps, const char *keyword, long line)
{
    void *tmp_;
    const unsigned char *name;
    size_t n;
    int brace;
    rest_of_line(ps, &name, &n, &brace);
    if (n == 0) {
        char what[48];
        snprintf(what, sizeof what, "a joint name after %s", keyword);
        return fail(ps, MR_ERR_PARSE, line, "expected %s, found %s", what,
                    brace ? "'{'" : "the end of the line");
    }
    for (size_t i = 0; i < n; i++) {
        if (name[i] < 0x20 || name[i] == 0x7f) {
            char shown[160] = "";
            put_escaped(shown, sizeof shown, name, n, 32);
            return fail(ps, MR_ERR_PARSE, line,
                        "expected a joint name without control characters, found '%s'", shown);
        }
    }
    if (!utf8_valid(name, n)) {
        char shown[160] = "";
        put_escaped(shown, sizeof shown, name, n, 32);
        return fail(ps, MR_ERR_PARSE, line, "expected a UTF-8 joint name, found '%s'", shown);
    }
    if (ps->joint_count >= MR_BVH_MAX_JOINTS)
        return fail(ps, MR_ERR_RANGE, line, "expected at most %d joints, found more",
                    MR_BVH_MAX_JOINTS);
    if (n >= SIZE_MAX - ps->pool_len || RESERVE(ps->pool, ps->pool_cap, ps->pool_len + n + 1) ||
        RESERVE(ps->joints, ps->joint_cap, ps->joint_count + 1) ||
        RESERVE(ps->stack, ps->stack_cap, ps->depth + 1))
        return nomem(ps);
    size_t j = ps->joint_count++;
    joint_rec *jr = &ps->joints[j];
    jr->name_at = ps->pool_len;
    jr->line = line;
    jr->parent = ps->depth ? ps->stack[ps->depth - 1] : -1;
    jr->chan_start = (int)ps->kind_count;
    memcpy(ps->pool + ps->pool_len, name, n);
    ps->pool[ps->pool_len + n] = '\0';
    ps->pool_len += n + 1;
    ps->stack[ps->depth++] = (int)j;

    mr_status st = open_brace(ps, brace, keyword, (long)j);
    if (!st)
        st = offset_line(ps, ps->joints[j].offset, (long)j);
    if (!st)
        st = channels_line(ps, j);
    return st;
}

/* End Site (the word "End" consumed): "Site", the rest of the line, "{", OFFSET, "}". */
static mr_status end_site(parser *ps)
{
    void *tmp_;
    if (!take_word(ps, "site"))
        return expected(ps, "'Site' after 'End'");
    if (ps->depth == 0)
        return fail(ps, MR_ERR_PARSE, here(ps), "expected %s, found End Site outside any joint",
                    ps->joint_count ? "ROOT or MOTION" : "ROOT");
    const unsigned char *rest;
    size_t n;
    int brace;
    rest_of_line(ps, &rest, &n, &brace); /* a name some exporters write there: ignored */
    if (ps->end_count >= MR_BVH_MAX_JOINTS)
        return fail(ps, MR_ERR_RANGE, here(ps), "expected at most %d End Sites, found more",
                    MR_BVH_MAX_JOINTS);
    if (RESERVE(ps->ends, ps->end_cap, ps->end_count + 1))
        return nomem(ps);
    end_rec *e = &ps->ends[ps->end_count];
    e->parent = ps->stack[ps->depth - 1];
    mr_status st = open_brace(ps, brace, "End Site", -1);
    if (!st)
        st = offset_line(ps, e->offset, -1);
    if (st)
        return st;
    if (!take_word(ps, "}"))
        return expected(ps, "'}' closing the End Site");
    ps->end_count++;
    return MR_OK;
}

/* From HIERARCHY to MOTION (consumed). */
static mr_status hierarchy(parser *ps)
{
    if (ps->end - ps->p >= 3 && ps->p[0] == 0xEF && ps->p[1] == 0xBB && ps->p[2] == 0xBF)
        ps->p += 3; /* UTF-8 byte order mark */
    if (!take_word(ps, "hierarchy"))
        return expected(ps, "HIERARCHY at the start of a BVH file");
    char label[160], what[240];
    for (;;) {
        skip_space(ps);
        long line = ps->line;
        mr_status st;
        if (ps->depth == 0) {
            if (take_word(ps, "root")) {
                st = joint_header(ps, "ROOT", line);
            } else if (ps->joint_count > 0 && take_word(ps, "motion")) {
                return MR_OK;
            } else if (ps->p >= ps->end) {
                return fail(ps, MR_ERR_PARSE, here(ps), "unexpected end of file: expected %s",
                            ps->joint_count ? "ROOT or MOTION" : "ROOT");
            } else if (take_word(ps, "end")) {
                st = end_site(ps);
            } else {
                return expected(ps, ps->joint_count ? "ROOT or MOTION" : "ROOT");
            }
        } else {
            size_t top = (size_t)ps->stack[ps->depth - 1];
            if (take_word(ps, "joint")) {
                st = joint_header(ps, "JOINT", line);
            } else if (take_word(ps, "end")) {
                st = end_site(ps);
            } else if (take_word(ps, "}")) {
                ps->depth--;
                st = MR_OK;
            } else {
                joint_label(ps, top, label, sizeof label);
                if (ps->p >= ps->end)
                    return fail(ps, MR_ERR_PARSE, here(ps), "unexpected end of file: expected "
                                "'}' closing joint %s of line %ld", label, ps->joints[top].line);
                snprintf(what, sizeof what, "JOINT, End Site or '}' in joint %s of line %ld",
                         label, ps->joints[top].line);
                return expected(ps, what);
            }
        }
        if (st)
            return st;
    }
}

/* Sorting (name, index) pairs to find a repeated name in O(n log n). */
typedef struct name_ref {
    const char *name;
    int index;
} name_ref;

static int cmp_name_ref(const void *a, const void *b)
{
    const name_ref *x = a, *y = b;
    int c = strcmp(x->name, y->name);
    return c ? c : (x->index > y->index) - (x->index < y->index);
}

static mr_status unique_names(parser *ps)
{
    size_t n = ps->joint_count;
    if (n < 2)
        return MR_OK;
    name_ref *refs = malloc(n * sizeof *refs); /* n <= MR_BVH_MAX_JOINTS: no overflow */
    if (refs == NULL)
        return nomem(ps);
    for (size_t j = 0; j < n; j++) {
        refs[j].name = ps->pool + ps->joints[j].name_at;
        refs[j].index = (int)j;
    }
    qsort(refs, n, sizeof *refs, cmp_name_ref);
    mr_status st = MR_OK;
    for (size_t i = 1; i < n && !st; i++) {
        if (strcmp(refs[i - 1].name, refs[i].name) == 0) {
            char label[160];
            const joint_rec *a = &ps->joints[refs[i - 1].index], *b = &ps->joints[refs[i].index];
            joint_label(ps, (size_t)refs[i].index, label, sizeof label);
            st = fail(ps, MR_ERR_PARSE, b->line, "expected unique joint names, found %s again "
                      "(first on line %ld)", label, a->line);
        }
    }
    free(refs);
    return st;
}

/* The result's skeleton arrays from the scratch arrays (the pool and kinds change owner). */
static mr_status build_skeleton(parser *ps, mr_bvh *b)
{
    size_t n = ps->joint_count, ne = ps->end_count;
    b->names = malloc(n * sizeof *b->names);
    b->parents = malloc(n * sizeof *b->parents);
    b->offsets = malloc(n * 3 * sizeof *b->offsets);
    b->channel_start = malloc((n + 1) * sizeof *b->channel_start);
    if (ne) {
        b->end_site_parents = malloc(ne * sizeof *b->end_site_parents);
        b->end_site_offsets = malloc(ne * 3 * sizeof *b->end_site_offsets);
    }
    if (!b->names || !b->parents || !b->offsets || !b->channel_start ||
        (ne && (!b->end_site_parents || !b->end_site_offsets)))
        return nomem(ps);
    b->name_pool_ = ps->pool;
    ps->pool = NULL;
    b->channels = ps->kinds;
    ps->kinds = NULL;
    for (size_t j = 0; j < n; j++) {
        const joint_rec *jr = &ps->joints[j];
        b->names[j] = b->name_pool_ + jr->name_at;
        b->parents[j] = jr->parent;
        memcpy(b->offsets + 3 * j, jr->offset, sizeof jr->offset);
        b->channel_start[j] = jr->chan_start;
    }
    b->channel_start[n] = (int)ps->kind_count;
    for (size_t e = 0; e < ne; e++) {
        b->end_site_parents[e] = ps->ends[e].parent;
        memcpy(b->end_site_offsets + 3 * e, ps->ends[e].offset, sizeof ps->ends[e].offset);
    }
    b->joint_count = (int)n;
    b->channel_count = (int)ps->kind_count;
    b->end_site_count = (int)ne;
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Motion
 * ------------------------------------------------------------------------------------------- */

/* Number of whitespace-separated words from the cursor to the end of its line. */
static size_t words_left_on_line(const parser *ps)
{
    size_t n = 0;
    const unsigned char *p = ps->p;
    while (p < ps->end && *p != '\n' && *p != '\r') {
        while (p < ps->end && is_hspace(*p))
            p++;
        if (p < ps->end && *p != '\n' && *p != '\r') {
            n++;
            while (p < ps->end && !is_space(*p))
                p++;
        }
    }
    return n;
}

/* MOTION (consumed), "Frames:", "Frame Time:" into b, with the size checks. */
static mr_status motion_header(parser *ps, mr_bvh *b)
{
    skip_space(ps);
    if (!at_prefix(ps, "frames:"))
        return expected(ps, "'Frames:' after MOTION");
    ps->p += 7;
    size_t frames;
    int r = scan_count(ps, SIZE_MAX, &frames);
    if (r == -2)
        return fail(ps, MR_ERR_RANGE, here(ps), "expected a frame count that fits in memory, "
                    "found a larger one");
    if (r != 0)
        return expected(ps, "a whole number of frames after 'Frames:'");
    if (!take_word(ps, "frame"))
        return expected(ps, "'Frame Time:' after the frame count");
    skip_space(ps);
    if (!at_prefix(ps, "time:"))
        return expected(ps, "'Time:' after 'Frame'");
    ps->p += 5;
    double dt;
    skip_space(ps);
    parser at = *ps; /* the number's position, for the message */
    mr_status st = header_number(ps, "Frame Time", &dt);
    if (st)
        return st;
    if (!(dt > 0.0)) {
        char f[128];
        found(&at, f, sizeof f);
        return fail(ps, MR_ERR_RANGE, here(&at), "expected a frame time > 0, found %s", f);
    }
    b->frame_time = dt;
    b->frame_count = frames;

    size_t nc = (size_t)b->channel_count;
    if (nc && frames && (frames > SIZE_MAX / nc || frames * nc > SIZE_MAX / sizeof(double)))
        return fail(ps, MR_ERR_RANGE, here(ps), "expected a frame count that fits in "
                    "memory, found %zu frames x %zu channels", frames, nc);
    return MR_OK;
}

/* k values need at least 2k - 1 bytes (a digit each, a separator between): the most values
 * the rest of the file can hold. A larger "Frames:" is certainly truncated, and is found so
 * without allocating what it claims (the scan still reports the true line). */
static size_t motion_bound(const parser *ps)
{
    return (size_t)(ps->end - ps->p) / 2 + 1;
}

/* The frame lines (after "Frame Time:") into out, which holds cap values: the declared
 * frames x channels, or fewer when that exceeds motion_bound (then the scan fails before cap
 * is reached). */
static mr_status motion_values(parser *ps, const mr_bvh *b, double *out, size_t cap)
{
    size_t nc = (size_t)b->channel_count, frames = b->frame_count;
    size_t stored = 0;
#ifdef FAST_LINES
    /* Lines of nc plain numbers go through frame_line_fast (LF-only files: a line is found with
     * memchr); any other line, or any line it does not accept, through the general loop below,
     * which gives the same values and every error message. */
    int fast = nc && frames && memchr(ps->p, '\r', (size_t)(ps->end - ps->p)) == NULL;
    size_t fast_misses = 0;
#endif
    for (size_t f = 0; nc && f < frames; f++) {
        skip_space(ps); /* blank lines between frames are fine */
        if (ps->p >= ps->end)
            return fail(ps, MR_ERR_PARSE, here(ps), "truncated motion: expected %zu frames "
                        "('Frames: %zu'), found %zu before the end of the file",
                        frames, frames, f);
        long line = ps->line;
#ifdef FAST_LINES
        if (fast && cap - stored >= nc) {
            const unsigned char *e = memchr(ps->p, '\n', (size_t)(ps->end - ps->p));
            if (e == NULL)
                e = ps->end;
            if (ps->end - e >= 32 && frame_line_fast(ps->p, e, nc, out + stored) == 0) {
                stored += nc;
                ps->p = e;
                continue;
            }
            /* a file written in another style (exponents, long fractions) would pay for both
             * paths on every line: after a few misses more than hits, stop trying */
            if (++fast_misses > 4 && fast_misses > f / 2)
                fast = 0;
        }
#endif
        for (size_t c = 0; c < nc; c++) {
            if (ps->p >= ps->end || *ps->p == '\n' || *ps->p == '\r')
                return fail(ps, MR_ERR_PARSE, line, "channel count mismatch: expected %zu "
                            "values on frame %zu's line, found %zu", nc, f + 1, c);
            if (stored >= cap) /* impossible by the bound above; kept as the memory guard */
                return fail(ps, MR_ERR_PARSE, line, "truncated motion");
            int rn = scan_number(&ps->p, ps->end, &out[stored]);
            if (rn != NUM_OK) {
                char fw[128];
                found(ps, fw, sizeof fw);
                return fail(ps, rn == NUM_NONFINITE ? MR_ERR_NONFINITE : MR_ERR_PARSE, line,
                            "expected a %snumber for value %zu of frame %zu, found %s",
                            rn == NUM_NONFINITE ? "finite " : "", c + 1, f + 1, fw);
            }
            stored++;
            skip_hspace(ps);
        }
        if (ps->p < ps->end && *ps->p != '\n' && *ps->p != '\r')
            return fail(ps, MR_ERR_PARSE, line, "channel count mismatch: expected %zu values "
                        "on frame %zu's line, found %zu", nc, f + 1, nc + words_left_on_line(ps));
    }
    skip_space(ps);
    if (ps->p < ps->end) {
        char what[96];
        if (nc)
            snprintf(what, sizeof what, "the end of the file after the %zu frames of "
                     "'Frames: %zu'", frames, frames);
        else
            snprintf(what, sizeof what, "the end of the file (no joint has channels, so frames "
                     "have no lines)");
        return expected(ps, what);
    }
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Entry points
 * ------------------------------------------------------------------------------------------- */

void mr_bvh_free(mr_bvh *b)
{
    if (b == NULL)
        return;
    free((void *)b->names);
    free(b->parents);
    free(b->offsets);
    free(b->channel_start);
    free(b->channels);
    free(b->end_site_parents);
    free(b->end_site_offsets);
    free(b->motion);
    free(b->name_pool_);
    memset(b, 0, sizeof *b);
}

/* The shared start of the entry points: arguments checked, err set up, a parser over the text. */
static mr_status begin(const char *text, size_t len, const void *out, mr_bvh_error **err,
                       mr_bvh_error *local, parser *ps)
{
    if (*err == NULL)
        *err = local;
    (*err)->status = MR_OK;
    (*err)->line = 0;
    (*err)->message[0] = '\0';
    if (out == NULL || (text == NULL && len > 0)) {
        (*err)->status = MR_ERR_ARG;
        snprintf((*err)->message, sizeof (*err)->message, "%s is NULL", out ? "text" : "out");
        return MR_ERR_ARG;
    }
    const unsigned char *t = text ? (const unsigned char *)text : (const unsigned char *)"";
    memset(ps, 0, sizeof *ps);
    ps->begin = ps->p = t;
    ps->end = t + len;
    ps->line = 1;
    ps->err = *err;
    return MR_OK;
}

/* Hierarchy and motion header into *b (zeroed on failure); `full` also reads the motion. */
static mr_status parse(parser *ps, mr_bvh *b, int full)
{
    memset(b, 0, sizeof *b);
    mr_status st = hierarchy(ps);
    if (!st)
        st = unique_names(ps);
    if (!st)
        st = build_skeleton(ps, b);
    if (!st)
        st = motion_header(ps, b);
    size_t total = b->frame_count * (size_t)b->channel_count, bound = motion_bound(ps);
    if (!st && (full || total > bound) && total) {
        size_t cap = total < bound ? total : bound;
        b->motion = malloc(cap * sizeof *b->motion);
        st = b->motion ? motion_values(ps, b, b->motion, cap) : nomem(ps);
    } else if (!st && (full || total == 0)) {
        st = motion_values(ps, b, NULL, 0);
    }
    if (!st && !full) {
        b->motion_at_ = (size_t)(ps->p - ps->begin);
        b->motion_line_ = ps->line;
    }
    parser_free(ps);
    if (st)
        mr_bvh_free(b);
    return st;
}

static mr_status parse_entry(const char *text, size_t len, mr_bvh *out, mr_bvh_error *err,
                             int full)
{
    mr_bvh_error local;
    parser ps;
    mr_status st = begin(text, len, out, &err, &local, &ps);
    return st ? st : parse(&ps, out, full);
}

mr_status mr_bvh_parse(const char *text, size_t len, mr_bvh *out, mr_bvh_error *err)
{
    return parse_entry(text, len, out, err, 1);
}

mr_status mr_bvh_parse_header(const char *text, size_t len, mr_bvh *out, mr_bvh_error *err)
{
    return parse_entry(text, len, out, err, 0);
}

mr_status mr_bvh_parse_motion(const char *text, size_t len, const mr_bvh *bvh, double *motion,
                              mr_bvh_error *err)
{
    mr_bvh_error local;
    parser ps;
    mr_status st = begin(text, len, bvh, &err, &local, &ps);
    if (st)
        return st;
    size_t total = bvh->frame_count * (size_t)bvh->channel_count;
    if ((total && motion == NULL) || bvh->motion_at_ > len || bvh->motion_line_ < 1) {
        err->status = MR_ERR_ARG;
        snprintf(err->message, sizeof err->message, "%s", motion ? "bvh is not from "
                 "mr_bvh_parse_header of this text" : "motion is NULL");
        return MR_ERR_ARG;
    }
    ps.p = ps.begin + bvh->motion_at_;
    ps.line = bvh->motion_line_;
    st = motion_values(&ps, bvh, motion, total);
    parser_free(&ps);
    return st;
}
