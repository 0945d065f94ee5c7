/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_ccd.c -- cyclic coordinate descent (one attempt; see ik.c).
 */
#include "ik_internal.h"

/* CCD: pairs accumulation for a hinge about w through o */
static void ccd_pair(const double o[3], const double w[3], const double p[3], const double t[3],
                     double c, double *Sn, double *Cs)
{
    double a[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    double b[3] = {t[0] - o[0], t[1] - o[1], t[2] - o[2]};
    double wa[3];
    mr_vec3_cross(w, a, wa);
    *Sn += c * mr_vec3_dot(b, wa);
    *Cs += c * (mr_vec3_dot(a, b) - mr_vec3_dot(w, a) * mr_vec3_dot(w, b));
}

void mr_ik_attempt_ccd(mr_ik *ik, const mr_ik_opts *o, double tol_o, attempt_out *ao)
{
    double *pose = ik->pose_w;
    double e2 = mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    int it = 0, stall = 0, kicks = 0;
    double kick_e2 = INFINITY;
    double *col = ik->tmp; /* one Jacobian column (m) */
    for (; it < o->max_iter; it++) {
        if (mr_ik_converged(ik, ik->gerr, o->tol, tol_o) || mr_ik_out_of_time(ik, it))
            break;
        /* a target beyond the stretched reach: the stretch DOFs first (ik_step.c; mats is the
         * FK of pose here) */
        if (mr_ik_stretch_to_reach(ik, pose, ik->mats, 0.1 * o->tol))
            e2 = mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
        for (size_t ci = ik->nA; ci-- > 0;) {
            size_t b = (size_t)ik->col_bone[ci];
            int kind = ik->col_kind[ci];
            mr_skel_fk_unchecked(ik->s, pose, ik->mats);
            double d = 0.0;
            if (kind == MR_JOINT_SPHERICAL || kind == MR_JOINT_REVOLUTE) {
                const double *M = ik->mats + 16 * b;
                double rot[9], w[3], o3[3] = {M[3], M[7], M[11]};
                mr_mat4_rotation(M, rot);
                if (kind == MR_JOINT_SPHERICAL) {
                    int a = ik->col_axis[ci];
                    w[0] = rot[a], w[1] = rot[3 + a], w[2] = rot[6 + a];
                } else {
                    const double *ax = mr_skel_joint(ik->s, b)->axis;
                    for (int i = 0; i < 3; i++)
                        w[i] = rot[3 * i] * ax[0] + rot[3 * i + 1] * ax[1] + rot[3 * i + 2] * ax[2];
                }
                mr_vec3_normalize_min(w, MR_IK_DIR_EPS * MR_IK_DIR_EPS, w);
                double Sn = 0.0, Cs = 0.0;
                for (size_t g = 0; g < ik->G; g++) {
                    if (!ik->moves[g * ik->n + b])
                        continue;
                    const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
                    double p[3], wg = ik->goals[g].weight;
                    mr_skel_point(ik->mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
                    ccd_pair(o3, w, p, t, wg * wg, &Sn, &Cs);
                    if (ik->orient[g]) {
                        double re[9], rt[9], L = ik->goal_len[g], ow = ik->goals[g].orient_weight;
                        mr_mat4_rotation(ik->mats + 16 * ik->eff_bone[g], re);
                        double qt[4] = {t[3], t[4], t[5], t[6]};
                        mr_quat_normalize_unchecked(qt, qt);
                        /* target frame columns from its quaternion */
                        double ww = qt[0], x = qt[1], y = qt[2], z = qt[3];
                        rt[0] = 1 - 2 * (y * y + z * z), rt[1] = 2 * (x * y - ww * z), rt[2] = 2 * (x * z + ww * y);
                        rt[3] = 2 * (x * y + ww * z), rt[4] = 1 - 2 * (x * x + z * z), rt[5] = 2 * (y * z - ww * x);
                        rt[6] = 2 * (x * z - ww * y), rt[7] = 2 * (y * z + ww * x), rt[8] = 1 - 2 * (x * x + y * y);
                        for (int k = 0; k < 3; k++) {
                            double pk[3] = {p[0] + L * re[k], p[1] + L * re[3 + k], p[2] + L * re[6 + k]};
                            double tk[3] = {t[0] + L * rt[k], t[1] + L * rt[3 + k], t[2] + L * rt[6 + k]};
                            ccd_pair(o3, w, pk, tk, ow * ow, &Sn, &Cs);
                        }
                    }
                }
                if (Sn == 0.0 && Cs == 0.0)
                    continue;
                /* the exact optimum can be a half turn: clamp like every other method's step */
                d = mr_clamp(atan2(Sn, Cs), -o->max_step, o->max_step) * ik->col_w[ci];
            } else {
                /* prismatic / stretch: linear least squares along the column */
                mr_skel_jacobian(ik->s, pose, ik->mats, ik->G, ik->eff_bone, ik->eff_local,
                                 ik->orient, 1, &ik->cols[ci], col);
                mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
                double num = 0.0, den = 0.0;
                for (size_t r = 0; r < ik->m; r++) {
                    double jr = col[r] * ik->row_w[r];
                    num += jr * ik->E[r];
                    den += jr * jr;
                }
                if (!(den > 0.0))
                    continue;
                d = num / den * ik->col_w[ci];
                double lim = kind == MR_DOF_STRETCH ? MR_IK_MAX_STRETCH_STEP
                                                    : o->max_step * (ik->reach > 0 ? ik->reach : 1.0);
                d = mr_clamp(d, -lim, lim);
            }
            mr_skel_apply_step(ik->s, pose, 1, &ik->cols[ci], &d);
            mr_ik_clamp_bone(mr_skel_joint(ik->s, b), pose + b * MR_POSE_STRIDE);
        }
        double e2n = mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
        stall = (e2 - e2n) <= MR_IK_STALL_REL * e2 ? stall + 1 : 0;
        e2 = e2n;
        if (stall >= MR_IK_STALL_COUNT && !mr_ik_converged(ik, ik->gerr, o->tol, tol_o)) {
            /* a straight chain with the target on its line gives every hinge a zero turn */
            if (mr_ik_kick(ik, o, &kicks, &kick_e2, &e2)) {
                stall = 0;
                pose = ik->pose_w;
                continue;
            }
            it++;
            break;
        }
    }
    if (kicks > 0 && kick_e2 < e2) {
        memcpy(ik->pose_w, ik->pose_kick, sizeof(double) * ik->n * MR_POSE_STRIDE);
        memcpy(ik->gerr, ik->gerr_kick, sizeof(double) * 2 * ik->G);
        e2 = kick_e2;
    }
    ao->iterations = it;
    ao->e2 = e2;
}
