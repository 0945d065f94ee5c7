/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * fuzz_bvh.c -- a libFuzzer target for the BVH reader (csrc/bvh.h). Optional, not run in CI.
 *
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -Icsrc tests/fuzz/fuzz_bvh.c csrc/bvh.c \
 *         csrc/status.c -lm -o fuzz_bvh && ./fuzz_bvh -dict=tests/fuzz/bvh.dict ../shared/data/bvh
 *
 * Without clang, the same body replays files (a corpus, crashes) under gcc's sanitizers:
 *
 *   cc -std=c11 -g -O1 -fsanitize=address,undefined -DFUZZ_BVH_MAIN -Icsrc tests/fuzz/fuzz_bvh.c \
 *      csrc/bvh.c csrc/status.c -lm -o fuzz_bvh && ./fuzz_bvh FILE...
 *
 * Each input is parsed in one step and in two (header, then frames into our buffer); both must
 * agree (status, line, message, sizes, every value bit for bit), a success must be consistent
 * and a failure must name a line inside the input: otherwise abort(), which the fuzzer reports.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"

static long lines_of(const uint8_t *d, size_t n)
{
    long lines = 1;
    for (size_t i = 0; i + 1 < n; i++)
        lines += d[i] == '\n' || (d[i] == '\r' && d[i + 1] != '\n');
    return lines;
}

static void require(int ok, const char *what)
{
    if (!ok) {
        fprintf(stderr, "fuzz_bvh: %s\n", what);
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *text = (const char *)data;
    mr_bvh a, b;
    mr_bvh_error ea, eb;
    mr_status sa = mr_bvh_parse(text, size, &a, &ea);
    mr_status sb = mr_bvh_parse_header(text, size, &b, &eb);
    double *motion = NULL;
    if (sb == MR_OK) {
        size_t total = b.frame_count * (size_t)b.channel_count;
        motion = total ? malloc(total * sizeof *motion) : NULL;
        require(!total || motion, "out of memory");
        sb = mr_bvh_parse_motion(text, size, &b, motion, &eb);
    }
    require(sa == sb && ea.line == eb.line && strcmp(ea.message, eb.message) == 0,
            "one step and two steps disagree");
    if (sa == MR_OK) {
        size_t total = a.frame_count * (size_t)a.channel_count;
        require(a.joint_count >= 1 && a.channel_start[a.joint_count] == a.channel_count &&
                    a.frame_time > 0.0 && a.joint_count == b.joint_count &&
                    a.frame_count == b.frame_count && a.channel_count == b.channel_count,
                "inconsistent sizes");
        for (int j = 0; j < a.joint_count; j++)
            require(a.parents[j] >= -1 && a.parents[j] < j && strcmp(a.names[j], b.names[j]) == 0,
                    "bad parent or name");
        require(total == 0 || memcmp(a.motion, motion, total * sizeof *motion) == 0,
                "motion differs between one and two steps");
        mr_bvh_free(&a);
    } else {
        require(ea.line >= 1 && ea.line <= lines_of(data, size) && ea.message[0] != '\0',
                "a failure without a line inside the input");
    }
    free(motion);
    mr_bvh_free(&b);
    return 0;
}

#ifdef FUZZ_BVH_MAIN
int main(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        FILE *f = fopen(argv[i], "rb");
        if (!f) {
            perror(argv[i]);
            return 2;
        }
        size_t cap = 1 << 16, n = 0, got;
        uint8_t *buf = malloc(cap);
        while (buf && (got = fread(buf + n, 1, cap - n, f)) > 0) {
            n += got;
            if (n == cap) {
                uint8_t *nb = realloc(buf, cap *= 2);
                if (!nb)
                    free(buf);
                buf = nb;
            }
        }
        fclose(f);
        if (!buf)
            return 2;
        LLVMFuzzerTestOneInput(buf, n);
        free(buf);
        printf("fuzz_bvh: %s ok\n", argv[i]);
    }
    return 0;
}
#endif
