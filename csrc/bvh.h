/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bvh.h -- the BVH motion-capture reader: a file in memory -> a skeleton and one float64 motion buffer.
 *
 * Contents
 *   mr_bvh_parse         parse a whole BVH file held in memory (validated; all or nothing)
 *   mr_bvh_parse_header  the same up to "Frame Time:", motion left NULL (for a caller that
 *   mr_bvh_parse_motion  owns the motion buffer: then the frame lines, into that buffer)
 *   mr_bvh_free          free what mr_bvh_parse allocated (NULL-safe, idempotent)
 *   mr_bvh_channel_name  "Xposition" ... "Zrotation" for an mr_bvh_channel
 *   mr_bvh_basis         the motion as the basis of pose bones of given rest rotations
 *                        (bvh_pose.c)
 *
 * What is read (the format as written by CMU, Rokoko, MotionBuilder, bvh-toolbox and Blender):
 *
 *   HIERARCHY
 *   ROOT <name>                   name = the rest of the line, trimmed (may hold spaces)
 *   {
 *     OFFSET x y z
 *     CHANNELS n c1 .. cn         optional (no line = 0 channels); n = 0..6 distinct kinds of
 *                                 X/Y/Z position/rotation, in any order, at any joint
 *     JOINT <name> { ... }        any number of children, nested to any depth (no recursion here)
 *     End Site { OFFSET x y z }   any number; anything after "End Site" on its line is ignored
 *   }
 *   ROOT ...                      more roots are allowed (each gets parent -1)
 *   MOTION
 *   Frames: F                     a whole number, 0 allowed
 *   Frame Time: t                 finite, > 0
 *   F lines of C numbers          C = the sum of all joints' channel counts, one frame per line
 *
 * Lexical rules: tokens are separated by any whitespace (space, tab, CR, LF, VT, FF), and newlines
 * matter only where stated (names, and one frame per line); a line ends at LF, CR LF or a lone CR;
 * keywords and channel names are case-insensitive (as in Blender's importer); a UTF-8 byte order
 * mark is skipped; "{" may close a ROOT/JOINT/End Site line. Numbers are decimal
 * ([+-] digits [. digits] [(e|E) [+-] digits], "5." and ".5" too), converted correctly rounded
 * (as Python's float()), independent of the C locale. Blank lines between frames are skipped.
 *
 * Decisions:
 *   - End Sites are not joints (they have no channels and no name): they are listed apart, each
 *     with the joint it belongs to and its offset, in file order.
 *   - Joint names must be unique (every consumer keys bones by name), valid UTF-8 and free of
 *     control characters; Blender's importer instead joins multi-word names with '_' and lets a
 *     duplicate silently replace the first joint.
 *   - The declared frame count is exact: fewer lines is "truncated motion", more is an error too
 *     (either one means the header or the data is wrong). Blender's importer ignores "Frames:".
 *   - NaN and infinity are refused, whatever their spelling (nan, inf, 1.#IND, 1.#INF, or an
 *     exponent that overflows), in offsets, the frame time and the motion.
 *
 * Sizes: at most MR_BVH_MAX_JOINTS joints (so every int count and product below is far from
 * INT_MAX); frames x channels x 8 must fit size_t (else MR_ERR_RANGE), and the motion buffer
 * never holds more values than the rest of the file can (k values take at least 2k - 1 bytes:
 * a digit each, a separator between), so a lying "Frames:" line cannot make the reader allocate
 * more than about 4 bytes per byte of input: such a file fails as truncated motion, on its last
 * line.
 *
 * Speed: one pass; frame lines of plain numbers ("-161.6986", and "-9.23872e-007",
 * "0.000186352") go through SSE2/SWAR fast paths (bvh_scan_internal.h) that give the same values
 * and defer every error to the general path. On the quiet 2-core machine (AMD EPYC, ~3 GHz):
 * the C parse of the 12000-value shared file in 0.12 ms (about 9.3 ns, ~115 instructions, per
 * value: callgrind; the processor runs them at ~4 per cycle, so fewer instructions, not
 * shorter dependency chains, is what makes it faster -- reading two lines at once measured
 * slower). Through tests/bench/bench_bvh.py (both parsers the same number of runs, Blender
 * 3.4.1): 15 to 26 times io_anim_bvh's parser (the 57 kB file, 0.092 ms, is the worst: about
 * 20 us of its time is the file's open/read and the Python result, not the parse), 29 to 39
 * times 5.3.1's.
 *
 * Errors: the status (MR_ERR_PARSE for anything malformed: a keyword, brace, name, channel or
 * number that is not what the format expects there, truncated motion, a channel count mismatch on
 * a frame line, unexpected end of file; MR_ERR_NONFINITE for NaN/inf; MR_ERR_RANGE for a frame time
 * <= 0 or a file too large for the limits; MR_ERR_NOMEM; MR_ERR_ARG for a NULL argument) plus an
 * mr_bvh_error: the 1-based line of the problem (always a line of the file: an error at the end
 * of the file names its last line) and an English sentence saying what was expected and what was
 * found. Messages are printable ASCII (other bytes are written \xNN), so they can go anywhere.
 * On any error *out is left zeroed: never a partial result.
 */
#ifndef MAREY_BVH_H
#define MAREY_BVH_H

#include <stddef.h>

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

/* At most this many joints (ROOT + JOINT entries) in one file: ten thousand times a full-body
 * skeleton with fingers, and small enough that 6 * MR_BVH_MAX_JOINTS + 1 fits an int. */
#define MR_BVH_MAX_JOINTS 1000000

/* The six channel kinds, in the order of the first three then last three letters of their names. */
typedef enum mr_bvh_channel {
    MR_BVH_XPOSITION = 0,
    MR_BVH_YPOSITION,
    MR_BVH_ZPOSITION,
    MR_BVH_XROTATION,
    MR_BVH_YROTATION,
    MR_BVH_ZROTATION,
    MR_BVH_CHANNEL_KINDS
} mr_bvh_channel;

/* A parsed file. Every array is owned by the struct (mr_bvh_free releases them). */
typedef struct mr_bvh {
    int joint_count;             /* >= 1 after a successful parse */
    const char **names;          /* joint_count NUL-terminated UTF-8 names, unique */
    int *parents;                /* joint_count; -1 for a root, else parents[j] < j */
    double *offsets;             /* joint_count x 3: OFFSET, in the parent's frame, file units */
    int *channel_start;          /* joint_count + 1: joint j's channels are columns
                                  * channel_start[j] .. channel_start[j+1]-1 of each frame */
    unsigned char *channels;     /* channel_count mr_bvh_channel values, each joint's in file order */
    int channel_count;           /* channel_start[joint_count] */
    int end_site_count;
    int *end_site_parents;       /* end_site_count joint indices */
    double *end_site_offsets;    /* end_site_count x 3 */
    size_t frame_count;          /* "Frames:" */
    double frame_time;           /* "Frame Time:", seconds, finite and > 0 */
    double *motion;              /* frame_count x channel_count values as in the file (rotations in
                                  * degrees); NULL when that product is 0 */
    char *name_pool_;            /* private: the storage of names[] */
    size_t motion_at_;           /* private (mr_bvh_parse_header): where the frame lines start */
    long motion_line_;           /* private: and their first line */
} mr_bvh;

/* What went wrong, for messages: line is 1-based (0 only for a NULL-argument error). */
typedef struct mr_bvh_error {
    mr_status status;
    long line;
    char message[200];
} mr_bvh_error;

/* Parses `len` bytes at `text` (need not be NUL-terminated; a NUL byte is an error like any other
 * stray byte). On MR_OK fills *out (free it with mr_bvh_free) and, if err is not NULL, sets
 * err->status = MR_OK, line 0, message "". On failure *out is zeroed and *err (when not NULL)
 * says why. text may be NULL only when len is 0. */
mr_status mr_bvh_parse(const char *text, size_t len, mr_bvh *out, mr_bvh_error *err);

/* Two steps for a caller that owns the motion buffer (the binding writes straight into the
 * array it returns: one buffer of frames x channels instead of two). mr_bvh_parse_header reads
 * and checks everything up to "Frame Time:" like mr_bvh_parse, leaving motion NULL; it also
 * fails, exactly as mr_bvh_parse would, when "Frames:" claims more values than the rest of the
 * file can hold (so the caller never allocates for a lying count). mr_bvh_parse_motion then
 * reads the frame lines of the same text into motion (frame_count x channel_count doubles; may
 * be NULL when that is 0); on failure *err says why, as mr_bvh_parse would, and motion holds
 * garbage: discard it (and free *bvh as always). */
mr_status mr_bvh_parse_header(const char *text, size_t len, mr_bvh *out, mr_bvh_error *err);
mr_status mr_bvh_parse_motion(const char *text, size_t len, const mr_bvh *bvh, double *motion,
                              mr_bvh_error *err);

/* Frees every array of *bvh and zeroes it; NULL or an already freed/zeroed struct is fine. */
void mr_bvh_free(mr_bvh *bvh);

/* The canonical name ("Xposition", ..., "Zrotation") of a channel kind; NULL if out of range. */
const char *mr_bvh_channel_name(int kind);

/* The motion as the basis of pose bones (10 numbers per bone and frame: location, quaternion
 * w x y z, scale 1 1 1), for bones whose armature-space rest rotation is rest_q[j] (unit, w x y
 * z) and whose heads sit at the joints (bvh_pose.c derives it): per frame f and joint j,
 * R = the product of j's rotation channels in file order (degrees), B = rest_q^-1 R rest_q,
 * sign-continuous over the frames (each frame's quaternion on the previous one's side);
 * location rest_q^-1 (scale * (position - offset)), position = the offset with the position
 * channels written over it (so 0 for a joint without them). The layout is mr_bvh's: joint j's
 * channels[channel_start[j] .. channel_start[j+1]-1] are the columns of motion's rows
 * (frame_count rows of channel_start[joint_count] values); out holds frame_count x joint_count
 * x 10 doubles. Errors, nothing written: MR_ERR_ARG (NULL, a bad layout), MR_ERR_RANGE (scale
 * not finite and > 0), MR_ERR_NONFINITE (offsets, or frame *bad_index of motion),
 * MR_ERR_NOT_UNIT / MR_ERR_NONFINITE (rest_q of joint *bad_index: offsets then rest then
 * motion are checked, in that order). */
mr_status mr_bvh_basis(int joint_count, const int *channel_start, const unsigned char *channels,
                       const double *offsets, const double *rest_q, double scale,
                       size_t frame_count, const double *motion, double *out, size_t *bad_index);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_BVH_H */
