/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_object.h -- private to the binding: what the IK files share.
 *
 *   ik.c         the IK type (a workspace built once per goal set) and Skeleton.ik()
 *   ik_args.c    goal dicts and keyword options -> mr_ik_goal / mr_ik_opts, and the messages
 *                for what the core refuses
 *   ik_result.c  the read-only result types SolveResult and FramesResult
 *
 * The binding converts types only; every rule on a goal or an option is the core's
 * (mr_ik_create, mr_ik_check_opts). When the core refuses a goal set or options, the binding
 * finds the culprit by asking the core about one field at a time, so the message names it.
 */
#ifndef MAREY_PY_IK_OBJECT_H
#define MAREY_PY_IK_OBJECT_H

#include "common.h"

#include "ik.h"
#include "skeleton_object.h"

/* --- options (ik_args.c) ------------------------------------------------------------------- */

/* The keyword options of Skeleton.ik(), IK.solve(), IK.solve_frames(), in IK_OPTIONS order. */
#define MRPY_IK_N_OPTIONS 14
extern const char *const mrpy_ik_option_names[MRPY_IK_N_OPTIONS + 1];
enum { MRPY_IK_OPT_PREFER = 5 }; /* the index of "prefer" */

/* A call's keywords split into its options (borrowed from `held`, NULL when not given) and
 * the remaining keywords `rest` (for mrpy_parse_args with kwlist, the call's parameters); a
 * keyword that is neither is a TypeError. Release with mrpy_ik_options_clear. */
typedef struct mrpy_ik_options {
    PyObject *value[MRPY_IK_N_OPTIONS];
    PyObject *held; /* dict owning the values, or NULL */
    PyObject *rest; /* the other keywords (a new dict), or NULL */
} mrpy_ik_options;

int mrpy_ik_options_split(const char *func, PyObject *kwds, char **kwlist, mrpy_ik_options *a);
void mrpy_ik_options_clear(mrpy_ik_options *a);

/* A pose buffer given as prefer=, held for the duration of a call. */
typedef struct mrpy_prefer_hold {
    Py_buffer view;
    int have;
} mrpy_prefer_hold;

/* Converts the given options onto *o (which holds the defaults), then asks the core
 * (mr_ik_check_opts on ik) whether they are valid: a refused value is a ValueError naming the
 * option. A prefer pose is held in `hold` (released by the caller with PyBuffer_Release when
 * hold->have). */
int mrpy_ik_options_apply(const char *func, SkeletonObject *skel, const mr_ik *ik,
                          const mrpy_ik_options *a, mr_ik_opts *o, mrpy_prefer_hold *hold);

/* IK.options: a dict of every option's value in o. */
PyObject *mrpy_ik_options_dict(const mr_ik_opts *o);

/* --- goals (ik_args.c) ----------------------------------------------------------------------- */

/* The goal dicts of `goals_o` -> a new mr_ik workspace on skel (*out) and its goal count; the
 * core validates; a goal it refuses is a ValueError naming the goal and the key. */
int mrpy_ik_build(const char *func, SkeletonObject *skel, PyObject *goals_o, mr_ik **out,
                  size_t *n_goals);

/* ValueError for a frame of targets the core refused: names the goal. `where` prefixes it. */
PyObject *mrpy_ik_raise_targets(const char *func, mr_status st, const char *where, size_t goal);

/* --- results (ik_result.c) ----------------------------------------------------------------- */

/* A SolveResult owning `pose` (a reference is stolen) with the per-goal errors goal_err
 * (n_goals x 2); NULL with an exception set (pose released then too). */
PyObject *mrpy_solve_result_new(mrpy_module_state *st, PyObject *pose, const mr_ik_result *r,
                                const double *goal_err, size_t n_goals);

/* A FramesResult of n_frames frames: out, out_pose (may be NULL: None) and stats (n_frames x
 * MR_IK_STATS_STRIDE, holding `stats_data`) are referenced, not stolen. */
PyObject *mrpy_frames_result_new(mrpy_module_state *st, const mr_ik_summary *sum, PyObject *out,
                                 PyObject *out_pose, PyObject *stats, const double *stats_data,
                                 size_t n_frames);

#endif /* MAREY_PY_IK_OBJECT_H */
