/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_ik_analytic.c -- the closed form inside the IK workspace (csrc/ik_analytic.c): which goals
 * it takes, and that mr_ik_solve / mr_ik_solve_frames with analytic on give what the iterative
 * solver (analytic off, pinv to a tight tolerance) gives on the same workspace, with Blender's
 * pole semantics (an oracle of its pre-solve pole rotation written here), limits, reach, stretch,
 * mixed goal sets, the per-frame base start, the previous frame's plane and the fallback.
 */
#include "ik_oracle.h"
#include "twobone_fixtures.h"

/* Reachable agreement with the iterative solver, as a fraction of the chain: the bar. */
#define AGREE_TOL 1e-9
/* Properties of the closed form itself (rounding of a few rotations and one FK). */
#define EXACT_TOL 1e-12

enum { HINGE_REVOLUTE, HINGE_LOCKED, FREE, N_KINDS };
static const char *const kind_names[N_KINDS] = {"revolute hinge", "lock_ik_y+z hinge", "free"};

typedef struct limb {
    mr_skel *s;
    double l1, l2, L;
    double axis[3]; /* hinge axis in bone 1's local frame */
} limb;

/* A rotation about a unit axis as a quaternion. */
static void axis_q(const double a[3], double ang, double q[4])
{
    q[0] = cos(0.5 * ang), q[1] = a[0] * sin(0.5 * ang), q[2] = a[1] * sin(0.5 * ang), q[3] = a[2] * sin(0.5 * ang);
}

/* 1: rest matrices rounded to float, as Blender stores bone.matrix_local (orthonormal only within
 * ~1e-7): the closed form's write is then exact only after its second pass (ik_analytic.c). */
static int float_rest = 0;

static void set_rest(double *M, const double q[4], const double head[3])
{
    double R[9];
    mr_quat_to_mat3_unchecked(q, R);
    memset(M, 0, 16 * sizeof(double));
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++)
            M[4 * r + c] = R[3 * r + c];
        M[4 * r + 3] = head[r];
    }
    M[15] = 1.0;
    if (float_rest)
        for (int i = 0; i < 12; i++)
            M[i] = (double)(float)M[i];
}

/* A two-bone limb (bones `first`, `first + 1`) in a skeleton of n bones: bone 1 rest at a random
 * roll and place, bone 2 connected at its tail, its rest bent about bone 1's X by bend0 and rolled
 * about its own Y by roll2 (the hinge axis then is bone 1's X in bone 2's frame). extra: one more
 * bone (first + 2) connected at bone 2's tail, fixed (a hand: checks the stretch compensation). */
static limb make_limb(int kind, int stretch, int extra, double bend0)
{
    limb lb;
    memset(&lb, 0, sizeof lb);
    lb.l1 = 0.4 + urand(), lb.l2 = 0.4 + urand(), lb.L = lb.l1 + lb.l2;
    double l3 = 0.3;
    double roll2 = kind == HINGE_LOCKED ? 0.0 : srand1() * 3.0;
    double q1[4], qx[4], qy[4], t[4], q2[4], head[3] = {srand1(), srand1(), srand1()}, h2[3], y[3];
    random_quat(q1, 3.0);
    const double X[3] = {1, 0, 0}, Y[3] = {0, 1, 0};
    axis_q(X, bend0, qx);
    axis_q(Y, roll2, qy);
    mr_quat_mul(q1, qx, t);
    mr_quat_mul(t, qy, q2);
    double rest[48];
    set_rest(rest, q1, head);
    mr_quat_rotate_unchecked(q1, Y, y);
    for (int k = 0; k < 3; k++)
        h2[k] = head[k] + lb.l1 * y[k];
    set_rest(rest + 16, q2, h2);
    mr_quat_rotate_unchecked(q2, Y, y);
    for (int k = 0; k < 3; k++)
        h2[k] += lb.l2 * y[k];
    set_rest(rest + 32, q2, h2);
    int parents[3] = {-1, 0, 1};
    double len[3] = {lb.l1, lb.l2, l3};
    unsigned flags[3] = {0, MR_BONE_CONNECTED, MR_BONE_CONNECTED};
    mr_skel_def def = {extra ? 3u : 2u, parents, rest, len, flags, NULL};
    if (mr_skel_create(&def, &lb.s, NULL) != MR_OK)
        return lb;
    mr_joint_def j = mr_joint_def_default();
    j.stretch = stretch ? 0.5 : 0.0;
    mr_skel_set_joint(lb.s, 0, &j);
    /* bone 1's X in bone 2's frame: Ry(roll2)^T X = (cos roll2, 0, sin roll2) */
    lb.axis[0] = cos(roll2), lb.axis[1] = 0.0, lb.axis[2] = sin(roll2);
    if (kind == HINGE_REVOLUTE) {
        j.kind = MR_JOINT_REVOLUTE;
        memcpy(j.axis, lb.axis, sizeof j.axis);
    } else if (kind == HINGE_LOCKED) {
        j.lock[1] = j.lock[2] = 1;
    }
    mr_skel_set_joint(lb.s, 1, &j);
    return lb;
}

/* Random start (base) pose of the limb: bone 1 anywhere, bone 2 turned about its hinge (or freely)
 * by up to 1.2 rad from rest, the bend kept away from straight. */
static void limb_pose(const limb *lb, int kind, size_t n, double *pose)
{
    rest_pose(n, pose);
    random_quat(pose + 3, 3.0);
    if (kind == FREE)
        random_quat(pose + 13, 0.7);
    else
        axis_q(lb->axis, srand1() * 0.7, pose + 13);
}

static void fk_points(const mr_skel *s, const double *pose, double o[3], double e[3], double t[3])
{
    double mats[48];
    mr_skel_fk(s, pose, mats);
    o[0] = mats[3], o[1] = mats[7], o[2] = mats[11];
    e[0] = mats[19], e[1] = mats[23], e[2] = mats[27];
    tail_of(s, pose, 1, t);
}

/* A target at distance d from o in direction dir (unit). */
static void at(const double o[3], const double dir[3], double d, double g[3])
{
    for (int k = 0; k < 3; k++)
        g[k] = o[k] + d * dir[k];
}

static void rand_unit(double v[3])
{
    do {
        v[0] = srand1(), v[1] = srand1(), v[2] = srand1();
    } while (mr_vec3_norm(v) < 0.2);
    mr_vec3_normalize_min(v, 0.0, v);
}

/* Turn the limb's root (a root bone: its armature orientation is rest * basis) by the armature-
 * space rotation Rq about its head. */
static void turn_root(const mr_skel *s, double *pose, const double Rq[4])
{
    double R[9], rq[4], rc[4], t[4], t2[4];
    const double *M = mr_skel_rest(s, 0);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            R[3 * r + c] = M[4 * r + c];
    mr_mat3_to_quat(R, rq);
    mr_quat_conjugate(rq, rc);
    mr_quat_mul(rc, Rq, t);
    mr_quat_mul(t, rq, t2);
    mr_quat_mul(t2, pose + 3, t);
    mr_quat_normalize(t, pose + 3);
}

static mr_ik_opts tight_pinv(double L, int analytic)
{
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_PINV;
    o.tol = 1e-13 * L;
    o.max_iter = 400;
    o.analytic = analytic;
    return o;
}

static mr_ik *limb_ik(const mr_skel *s, int use_pole, double pole_angle)
{
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    goal.chain_count = 2;
    goal.use_pole = use_pole;
    goal.pole_angle = pole_angle;
    mr_ik *ik = NULL;
    if (mr_ik_create(s, 1, &goal, &ik, NULL) != MR_OK)
        return NULL;
    return ik;
}

/* Analytic on (with the pole) vs the iterative solver on Blender's algorithm: the start turned by
 * the oracle's pole rotation, then pinv without a pole. Also: the elbow lies in the plane the
 * oracle's pre-rotation gives (Blender's pole plane), and with no pole (a target in the start's
 * plane) on vs off directly. */
static void test_agree_with_iterative(void)
{
    for (int kind = 0; kind < N_KINDS; kind++) {
        int trials = 200, solved = 0, bad = 0, other = 0, side_flips = 0, left = 0;
        double worst_pole = 0.0, worst_plane = 0.0, worst_nopole = 0.0;
        for (int t = 0; t < trials; t++) {
            limb lb = make_limb(kind, 0, 0, 0.2 + urand());
            if (!lb.s) {
                CHECK_MSG(0, "agree: skeleton");
                return;
            }
            double base[20], o[3], e[3], tip[3], mats[32];
            limb_pose(&lb, kind, 2, base);
            fk_points(lb.s, base, o, e, tip);
            double dmin = fabs(lb.l1 - lb.l2) + 0.05 * lb.L, dmax = 0.95 * lb.L;
            for (int use_pole = 0; use_pole < 2; use_pole++) {
                double pole_angle = srand1() * 3.14;
                mr_ik *on = limb_ik(lb.s, use_pole, pole_angle);
                mr_ik *off = limb_ik(lb.s, 0, 0.0);
                double tg[10] = {0}, dir[3], P[3];
                tg[3] = 1.0;
                if (use_pole) {
                    rand_unit(dir);
                    rand_unit(P);
                    for (int k = 0; k < 3; k++)
                        P[k] = o[k] + 2.0 * lb.L * P[k];
                    memcpy(tg + 7, P, sizeof P);
                } else {
                    /* a direction in the start's plane (o, e, tip) */
                    double a[3], b[3], n[3], w = srand1() * 3.14;
                    mr_vec3_sub(tip, o, a), mr_vec3_normalize_min(a, 0.0, a);
                    mr_vec3_sub(e, o, b);
                    mr_vec3_cross(a, b, n), mr_vec3_normalize_min(n, 0.0, n);
                    mr_vec3_cross(n, a, b);
                    for (int k = 0; k < 3; k++)
                        dir[k] = a[k] * cos(w) + b[k] * sin(w);
                }
                at(o, dir, dmin + urand() * (dmax - dmin), tg);
                double p_on[20], p_off[20];
                memcpy(p_on, base, sizeof base);
                memcpy(p_off, base, sizeof base);
                if (use_pole) {
                    mr_skel_fk(lb.s, base, mats);
                    double up[3], Rq[4], ca = cos(pole_angle), sa = sin(pole_angle);
                    for (int k = 0; k < 3; k++)
                        up[k] = mats[4 * k] * ca + mats[4 * k + 2] * sa;
                    blender_pole_rotation(o, tip, up, tg, P, Rq);
                    turn_root(lb.s, p_off, Rq);
                }
                mr_ik_opts oo = tight_pinv(lb.L, 1), of = tight_pinv(lb.L, 0);
                mr_ik_result ron, roff;
                mr_status s1 = mr_ik_solve(on, tg, p_on, &oo, &ron, NULL);
                mr_status s2 = mr_ik_solve(off, tg, p_off, &of, &roff, NULL);
                if (s1 != MR_OK || !ron.converged || ron.iterations != 0)
                    bad++;
                if (s2 == MR_OK && roff.converged) {
                    solved++;
                    double o1[3], e1[3], t1[3], o2[3], e2[3], t2[3];
                    fk_points(lb.s, p_on, o1, e1, t1);
                    fk_points(lb.s, p_off, o2, e2, t2);
                    double d = fmax(dist3(e1, e2), dist3(t1, t2)) / lb.L;
                    if (use_pole) {
                        worst_pole = fmax(worst_pole, d);
                        /* the oracle's pre-rotated start's plane: normal of (o, e, tip) */
                        double e0[3], t0[3], a[3], b[3], n[3], c[3];
                        fk_points(lb.s, p_off, o2, e0, t0); /* p_off is solved now: re-derive */
                        memcpy(p_off, base, sizeof base);
                        double up[3], Rq[4], ca = cos(pole_angle), sa = sin(pole_angle);
                        mr_skel_fk(lb.s, base, mats);
                        for (int k = 0; k < 3; k++)
                            up[k] = mats[4 * k] * ca + mats[4 * k + 2] * sa;
                        blender_pole_rotation(o, tip, up, tg, P, Rq);
                        turn_root(lb.s, p_off, Rq);
                        fk_points(lb.s, p_off, o2, e0, t0);
                        mr_vec3_sub(t0, o2, a);
                        mr_vec3_sub(e0, o2, b);
                        mr_vec3_cross(a, b, n), mr_vec3_normalize_min(n, 0.0, n);
                        mr_vec3_sub(e1, o1, c);
                        worst_plane = fmax(worst_plane, fabs(mr_vec3_dot(c, n)) / lb.L);
                    } else {
                        /* pinv without a pole may cross over to the other bend (its Newton
                         * steps pass through straight): compare with the closed form's solution
                         * on its side; the closed form keeps the start's side (Blender's
                         * iteration does not cross either: ik_twobone.c) */
                        double me[3], u[3], ev[3], dd = dist3(t1, o1), eu;
                        for (int k = 0; k < 3; k++)
                            u[k] = (t1[k] - o1[k]) / dd;
                        mr_vec3_sub(e1, o1, ev);
                        eu = mr_vec3_dot(ev, u);
                        for (int k = 0; k < 3; k++)
                            me[k] = o1[k] + 2.0 * eu * u[k] - ev[k];
                        double dm = fmax(dist3(me, e2), dist3(t1, t2)) / lb.L;
                        /* an iteration that left the start's plane (a kick out of a stall near
                         * straight, ik.c) solved another problem of the swivel family: counted */
                        double sn[3], sa[3], sb[3], se[3];
                        mr_vec3_sub(e, o, sa), mr_vec3_sub(tip, o, sb);
                        mr_vec3_cross(sa, sb, sn), mr_vec3_normalize_min(sn, 0.0, sn);
                        mr_vec3_sub(e2, o2, se);
                        if (fabs(mr_vec3_dot(se, sn)) > AGREE_TOL * lb.L) {
                            left++;
                        } else {
                            other += dm < d;
                            worst_nopole = fmax(worst_nopole, fmin(d, dm));
                        }
                        double n0[3], n1[3], a0[3], b0[3], a1[3];
                        mr_vec3_sub(e, o, a0), mr_vec3_sub(tip, o, b0);
                        mr_vec3_cross(a0, b0, n0);
                        mr_vec3_sub(tip, o, b0);
                        mr_vec3_sub(t1, o1, a1);
                        mr_vec3_cross(ev, a1, n1);
                        if (mr_vec3_norm(n0) > 0.05 * lb.L * lb.L && mr_vec3_norm(n1) > 0.05 * lb.L * lb.L)
                            side_flips += mr_vec3_dot(n0, n1) < 0.0;
                    }
                }
                mr_ik_destroy(on);
                mr_ik_destroy(off);
            }
            mr_skel_destroy(lb.s);
        }
        printf("  %s: %d/%d iterative solves converged; analytic vs iterative: pole %.2e, no pole %.2e "
               "of the chain (pinv took the other bend in %d, left the plane in %d); elbow off Blender's "
               "pole plane %.2e\n", kind_names[kind], solved, 2 * trials, worst_pole, worst_nopole, other, left,
               worst_plane);
        CHECK_MSG(left <= trials / 100, "%s: pinv left the plane %d times", kind_names[kind], left);
        CHECK_MSG(side_flips == 0, "%s: the closed form left the start's bend side %d times", kind_names[kind], side_flips);
        CHECK_MSG(bad == 0, "%s: %d analytic solves not converged in 0 iterations", kind_names[kind], bad);
        CHECK_MSG(solved >= 2 * trials * 99 / 100, "%s: pinv converged on %d of %d", kind_names[kind], solved, 2 * trials);
        CHECK_MSG(worst_pole <= AGREE_TOL, "%s: pole %.3g", kind_names[kind], worst_pole);
        CHECK_MSG(worst_nopole <= AGREE_TOL, "%s: no pole %.3g", kind_names[kind], worst_nopole);
        CHECK_MSG(worst_plane <= AGREE_TOL, "%s: plane %.3g", kind_names[kind], worst_plane);
    }
}

static double hinge_angle(const double q[4], const double a[3])
{
    double w = q[0], p = q[1] * a[0] + q[2] * a[1] + q[3] * a[2];
    if (w < 0.0)
        w = -w, p = -p;
    return 2.0 * atan2(p, w);
}

/* Hinge limits: the basis angle stays within them; where the unlimited answer is inside them the
 * limited one is that answer; where it is not, the hinge stops at the bound and the tip points at
 * the target (the root's turn of the closed form). */
static void test_limits(void)
{
    int trials = 300, clamped = 0, bad_in = 0, bad_bound = 0, bad_ray = 0;
    double worst_in = 0.0;
    for (int t = 0; t < trials; t++) {
        int kind = t % 2 ? HINGE_LOCKED : HINGE_REVOLUTE;
        limb lb = make_limb(kind, 0, 0, 0.2 + urand());
        double base[20], o[3], e[3], tip[3], dir[3], tg[10] = {0};
        limb_pose(&lb, kind, 2, base);
        fk_points(lb.s, base, o, e, tip);
        rand_unit(dir);
        at(o, dir, (fabs(lb.l1 - lb.l2) + 0.05 * lb.L) + urand() * 0.9 * (lb.L - fabs(lb.l1 - lb.l2)), tg);
        tg[3] = 1.0;
        double th0 = hinge_angle(base + 13, lb.axis);
        double lo = th0 - urand() * 0.8, hi = th0 + urand() * 0.8;
        mr_ik *free_ik = limb_ik(lb.s, 0, 0.0);
        double p_free[20];
        memcpy(p_free, base, sizeof base);
        mr_ik_opts oo = tight_pinv(lb.L, 1);
        mr_ik_result r;
        mr_ik_solve(free_ik, tg, p_free, &oo, &r, NULL);
        mr_ik_destroy(free_ik);
        mr_joint_def j = *mr_skel_joint(lb.s, 1);
        j.use_limit[0] = 1, j.limit_min[0] = lo, j.limit_max[0] = hi;
        mr_skel_set_joint(lb.s, 1, &j);
        mr_ik *ik = limb_ik(lb.s, 0, 0.0);
        size_t an = mr_ik_analytic_goals(ik, NULL);
        double p[20];
        memcpy(p, base, sizeof base);
        mr_ik_solve(ik, tg, p, &oo, &r, NULL);
        double th = hinge_angle(p + 13, lb.axis), thf = hinge_angle(p_free + 13, lb.axis);
        /* the unlimited turn from the start, unwrapped: a turn past -pi passes the lower bound */
        double turn = fmod(thf - th0 + 3.0 * MR_PI, 2.0 * MR_PI) - MR_PI;
        thf = th0 + turn;
        CHECK_MSG(an == 1, "limits: the limited hinge is not analytic");
        if (!(th >= lo - EXACT_TOL && th <= hi + EXACT_TOL))
            bad_in++;
        double o1[3], e1[3], t1[3], o2[3], e2[3], t2[3];
        fk_points(lb.s, p, o1, e1, t1);
        if (thf >= lo && thf <= hi) {
            fk_points(lb.s, p_free, o2, e2, t2);
            double d = fmax(dist3(e1, e2), dist3(t1, t2)) / lb.L;
            worst_in = fmax(worst_in, d);
            CHECK_MSG(r.converged, "limits: inside the limits and not converged");
        } else {
            clamped++;
            double bound = thf < lo ? lo : hi;
            bad_bound += fabs(th - bound) > 1e-9;
            double a[3], b[3], c[3];
            mr_vec3_sub(t1, o1, a), mr_vec3_normalize_min(a, 0.0, a);
            mr_vec3_sub(tg, o1, b), mr_vec3_normalize_min(b, 0.0, b);
            mr_vec3_cross(a, b, c);
            bad_ray += mr_vec3_norm(c) > EXACT_TOL * 100 || mr_vec3_dot(a, b) < 0.0;
        }
        mr_ik_destroy(ik);
        mr_skel_destroy(lb.s);
    }
    printf("  limits: %d/%d clamped; unclamped = the unlimited answer within %.2e of the chain\n", clamped, trials,
           worst_in);
    CHECK_MSG(bad_in == 0, "limits: %d results outside the limits", bad_in);
    CHECK_MSG(bad_bound == 0, "limits: %d clamped results not at the bound", bad_bound);
    CHECK_MSG(bad_ray == 0, "limits: %d clamped tips not pointing at the target", bad_ray);
    CHECK_MSG(worst_in <= EXACT_TOL * 100, "limits: %.3g", worst_in);
    CHECK_MSG(clamped > trials / 10 && clamped < trials * 9 / 10, "limits: %d clamped: no test", clamped);
}

/* Out of reach: rigid, the chain straight towards the target (the closest point; the iterative
 * solver gets no closer); with stretch on both bones, both scaled by one factor to reach it, the
 * child's scale compensated (its FK length unchanged), and the iterative solver reaches it too. */
static void test_out_of_reach(void)
{
    int trials = 200, bad_conv = 0;
    double worst_straight = 0.0, worst_stretch = 0.0, worst_uniform = 0.0, worst_child = 0.0, iter_gain = 0.0;
    for (int t = 0; t < trials; t++) {
        int kind = t % N_KINDS, stretch = t % 2;
        limb lb = make_limb(kind, stretch, 1, 0.2 + urand());
        double base[30], o[3], e[3], tip[3], dir[3], tg[10] = {0};
        limb_pose(&lb, kind, 3, base);
        fk_points(lb.s, base, o, e, tip);
        rand_unit(dir);
        at(o, dir, lb.L * (1.1 + urand()), tg);
        tg[3] = 1.0;
        mr_ik *ik = limb_ik(lb.s, 0, 0.0);
        double p[30], q[30];
        memcpy(p, base, sizeof base);
        memcpy(q, base, sizeof base);
        mr_ik_opts oo = tight_pinv(lb.L, 1), of = tight_pinv(lb.L, 0);
        of.tol = 1e-9 * lb.L;
        mr_ik_result r, rf;
        mr_ik_solve(ik, tg, p, &oo, &r, NULL);
        mr_ik_solve(ik, tg, q, &of, &rf, NULL);
        double o1[3], e1[3], t1[3], mats[48];
        fk_points(lb.s, p, o1, e1, t1);
        if (!stretch) {
            double want[3];
            double want_e[3];
            at(o1, dir, lb.L, want);
            at(o1, dir, lb.l1, want_e);
            worst_straight = fmax(worst_straight, fmax(dist3(t1, want), dist3(e1, want_e)) / lb.L);
            double tq[3];
            tail_of(lb.s, q, 1, tq);
            iter_gain = fmax(iter_gain, (dist3(t1, tg) - dist3(tq, tg)) / lb.L);
            bad_conv += r.converged; /* unreachable: must not claim convergence */
        } else {
            worst_stretch = fmax(worst_stretch, dist3(t1, tg) / lb.L);
            double s1 = dist3(o1, e1) / lb.l1, s2 = dist3(e1, t1) / lb.l2;
            worst_uniform = fmax(worst_uniform, fabs(s1 - s2));
            mr_skel_fk(lb.s, p, mats);
            double cy = sqrt(mats[32 + 1] * mats[32 + 1] + mats[32 + 5] * mats[32 + 5] + mats[32 + 9] * mats[32 + 9]);
            worst_child = fmax(worst_child, fabs(cy - 1.0) + fabs(p[7] - s1) + fabs(p[18] - 1.0));
            bad_conv += !r.converged || !rf.converged;
        }
        mr_ik_destroy(ik);
        mr_skel_destroy(lb.s);
    }
    printf("  out of reach: straight within %.2e of the chain (iterative closer by at most %.2e); stretched: tip "
           "%.2e, bones' factors differ by %.2e, child scale / written scales off by %.2e\n",
           worst_straight, iter_gain, worst_stretch, worst_uniform, worst_child);
    CHECK_MSG(bad_conv == 0, "out of reach: %d wrong convergence flags", bad_conv);
    CHECK_MSG(worst_straight <= EXACT_TOL * 10, "out of reach: straight %.3g", worst_straight);
    CHECK_MSG(iter_gain <= 1e-9, "out of reach: the iterative solver got %.3g closer", iter_gain);
    CHECK_MSG(worst_stretch <= EXACT_TOL * 10, "stretch: tip %.3g", worst_stretch);
    CHECK_MSG(worst_uniform <= EXACT_TOL * 10, "stretch: not uniform %.3g", worst_uniform);
    CHECK_MSG(worst_child <= EXACT_TOL * 10, "stretch: scales %.3g", worst_child);
}

/* A skeleton: 0 pelvis (fixed); arm L 1, 2 and arm R 3, 4 under it; a finger 5 under 2; a tail
 * 6, 7, 8 under 0. All spherical except the forearms (hinges about X) and the pelvis. */
static mr_skel *body(void)
{
    const int parents[9] = {-1, 0, 1, 0, 3, 2, 0, 6, 7};
    double rest[9 * 16], len[9];
    unsigned flags[9];
    double heads[9][3], qs[9][4];
    const double X[3] = {1, 0, 0}, Y[3] = {0, 1, 0};
    for (int b = 0; b < 9; b++) {
        len[b] = 0.4 + 0.6 * urand();
        double qb[4], qx[4];
        random_quat(qb, 3.0);
        if (b == 2 || b == 4) { /* forearm: bent about the upper arm's X */
            axis_q(X, 0.3 + urand(), qx);
            mr_quat_mul(qs[parents[b]], qx, qb);
        }
        memcpy(qs[b], qb, sizeof qb);
        flags[b] = b == 0 ? 0 : MR_BONE_CONNECTED;
        if (b == 0) {
            heads[b][0] = heads[b][1] = heads[b][2] = 0.0;
        } else {
            double y[3];
            mr_quat_rotate_unchecked(qs[parents[b]], Y, y);
            for (int k = 0; k < 3; k++)
                heads[b][k] = heads[parents[b]][k] + len[parents[b]] * y[k];
        }
        set_rest(rest + 16 * b, qs[b], heads[b]);
    }
    mr_skel_def def = {9, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    if (mr_skel_create(&def, &s, NULL) != MR_OK)
        return NULL;
    mr_joint_def j = mr_joint_def_default();
    for (int b = 1; b < 9; b++)
        mr_skel_set_joint(s, (size_t)b, &j);
    j.lock[1] = j.lock[2] = 1;
    mr_skel_set_joint(s, 2, &j);
    mr_skel_set_joint(s, 4, &j);
    return s;
}

static mr_ik_goal tip_goal(int bone, int count)
{
    mr_ik_goal g = mr_ik_goal_default();
    g.bone = bone, g.chain_count = count;
    return g;
}

/* Which goals the closed form takes, and a mixed set (two analytic arms, an iterative tail and an
 * iterative finger below an analytic arm) solved in one workspace. */
static void test_classify_and_mixed(void)
{
    mr_skel *s = body();
    if (!s) {
        CHECK_MSG(0, "body");
        return;
    }
    struct {
        const char *what;
        size_t n;
        mr_ik_goal g[4];
        size_t expect_n;
        size_t expect[4];
    } cases[8];
    memset(cases, 0, sizeof cases);
    int nc = 0;
    cases[nc].what = "two arms, tail, finger", cases[nc].n = 4;
    cases[nc].g[0] = tip_goal(2, 2), cases[nc].g[1] = tip_goal(4, 2), cases[nc].g[2] = tip_goal(8, 3),
    cases[nc].g[3] = tip_goal(5, 1), cases[nc].expect_n = 2, cases[nc].expect[0] = 0, cases[nc].expect[1] = 1;
    nc++;
    cases[nc].what = "an iterative chain through the arm's parent", cases[nc].n = 2;
    cases[nc].g[0] = tip_goal(2, 2), cases[nc].g[1] = tip_goal(8, 0), cases[nc].expect_n = 0;
    nc++;
    cases[nc].what = "orientation goal", cases[nc].n = 1, cases[nc].g[0] = tip_goal(2, 2);
    cases[nc].g[0].use_rotation = 1, cases[nc].expect_n = 0;
    nc++;
    cases[nc].what = "shared bone", cases[nc].n = 2, cases[nc].g[0] = tip_goal(2, 2), cases[nc].g[1] = tip_goal(5, 2);
    cases[nc].expect_n = 0;
    nc++;
    cases[nc].what = "three bones", cases[nc].n = 1, cases[nc].g[0] = tip_goal(5, 3), cases[nc].expect_n = 0;
    nc++;
    cases[nc].what = "head goal", cases[nc].n = 1, cases[nc].g[0] = tip_goal(5, 2);
    cases[nc].g[0].use_tail = 0, cases[nc].expect_n = 0;
    nc++;
    cases[nc].what = "free middle joint (finger under forearm)", cases[nc].n = 1, cases[nc].g[0] = tip_goal(5, 2);
    cases[nc].expect_n = 0; /* bone 2 is the root here: a hinge root is not a free spherical one */
    nc++;
    cases[nc].what = "tail chain of two (free, free)", cases[nc].n = 1, cases[nc].g[0] = tip_goal(8, 2);
    cases[nc].expect_n = 1, cases[nc].expect[0] = 0;
    nc++;
    for (int c = 0; c < nc; c++) {
        mr_ik *ik = NULL;
        CHECK_STATUS(mr_ik_create(s, cases[c].n, cases[c].g, &ik, NULL), MR_OK);
        if (!ik)
            continue;
        size_t got[4] = {9, 9, 9, 9}, k = mr_ik_analytic_goals(ik, got);
        int same = k == cases[c].expect_n;
        for (size_t i = 0; same && i < k; i++)
            same = got[i] == cases[c].expect[i];
        CHECK_MSG(same, "classify '%s': %zu analytic goals", cases[c].what, k);
        mr_ik_destroy(ik);
    }

    /* the mixed set: analytic on vs off, random reachable targets (arms: in their start planes so
     * that on and off have the same answer; arm L's finger goal makes the iterative solver move arm
     * L too, so only arm R is compared with it) */
    int trials = 60, conv_on = 0, conv_off = 0;
    double worst_R = 0.0, worst_L_alone = 0.0;
    for (int t = 0; t < trials; t++) {
        mr_ik *ik = NULL, *alone = NULL;
        mr_ik_create(s, 4, cases[0].g, &ik, NULL);
        mr_ik_create(s, 1, cases[0].g, &alone, NULL);
        double truth[90], base[90], tg[40] = {0};
        rest_pose(9, base);
        for (int b = 1; b < 9; b++)
            random_quat(base + 10 * b + 3, 0.4);
        double h[3] = {1, 0, 0};
        axis_q(h, srand1() * 0.5, base + 23);
        axis_q(h, srand1() * 0.5, base + 43);
        memcpy(truth, base, sizeof base);
        /* targets: the tail's and the finger's from a random pose; the arms' from their start
         * plane, made by turning their hinge and their root about the hinge axis only */
        for (int b = 6; b < 9; b++)
            random_quat(truth + 10 * b + 3, 0.6);
        random_quat(truth + 53, 0.6);
        double dq[4], tq[4];
        for (int arm = 0; arm < 2; arm++) {
            int b1 = arm ? 3 : 1, b2 = b1 + 1;
            double ang = srand1() * 0.6, q[4];
            axis_q(h, ang, dq);
            mr_quat_mul(truth + 10 * b2 + 3, dq, tq);
            memcpy(truth + 10 * b2 + 3, tq, sizeof tq);
            axis_q(h, srand1() * 0.8, q); /* upper arm about its X: the hinge axis (planar rest) */
            mr_quat_mul(truth + 10 * b1 + 3, q, tq);
            memcpy(truth + 10 * b1 + 3, tq, sizeof tq);
        }
        targets_from_pose(s, truth, 4, cases[0].g, tg);
        double p_on[90], p_off[90], p_alone[90];
        memcpy(p_on, base, sizeof base), memcpy(p_off, base, sizeof base), memcpy(p_alone, base, sizeof base);
        double L = 2.0;
        mr_ik_opts oo = tight_pinv(L, 1), of = tight_pinv(L, 0);
        oo.tol = of.tol = 1e-11;
        mr_ik_result r1, r2, r3;
        mr_ik_solve(ik, tg, p_on, &oo, &r1, NULL);
        mr_ik_solve(ik, tg, p_off, &of, &r2, NULL);
        mr_ik_solve(alone, tg, p_alone, &oo, &r3, NULL);
        conv_on += r1.converged, conv_off += r2.converged;
        double mo[90 * 16 / 10], mf[90 * 16 / 10], ma[90 * 16 / 10];
        mr_skel_fk(s, p_on, mo), mr_skel_fk(s, p_off, mf), mr_skel_fk(s, p_alone, ma);
        for (int b = 3; b <= 4; b++)
            for (int k = 0; k < 3; k++)
                worst_R = fmax(worst_R, fabs(mo[16 * b + 4 * k + 3] - mf[16 * b + 4 * k + 3]));
        double ta[3], to[3], tf[3];
        tail_of(s, p_on, 4, to), tail_of(s, p_off, 4, tf);
        worst_R = fmax(worst_R, dist3(to, tf));
        tail_of(s, p_on, 2, to), tail_of(s, p_alone, 2, ta);
        worst_L_alone = fmax(worst_L_alone, fmax(dist3(to, ta), fabs(mo[16 * 2 + 3] - ma[16 * 2 + 3])));
        mr_ik_destroy(ik);
        mr_ik_destroy(alone);
    }
    printf("  mixed: converged %d/%d (analytic on), %d/%d (off); arm R on vs off %.2e, arm L vs alone %.2e\n",
           conv_on, trials, conv_off, trials, worst_R, worst_L_alone);
    CHECK_MSG(conv_on == trials, "mixed: %d/%d converged", conv_on, trials);
    CHECK_MSG(worst_R <= AGREE_TOL * 2.0, "mixed: arm R %.3g", worst_R);
    CHECK_MSG(worst_L_alone <= EXACT_TOL, "mixed: arm L %.3g", worst_L_alone);
    mr_skel_destroy(s);
}

static void chain_normal(const mr_skel *s, const double *pose, double n[3])
{
    double o[3], e[3], t[3], a[3], b[3];
    fk_points(s, pose, o, e, t);
    mr_vec3_sub(e, o, a), mr_vec3_sub(t, o, b);
    mr_vec3_cross(a, b, n), mr_vec3_normalize_min(n, 0.0, n);
}

/* solve_frames: each frame from its own base pose (frame 2 = mr_ik_solve from base 2, whatever
 * frame 1 left), the previous frame's plane where the pole is on the root-target line (frame 1),
 * 0 iterations, converged. */
static void test_frames(void)
{
    int trials = 50, bad_state = 0, bad_prev = 0, bad_stats = 0;
    double worst_state = 0.0, worst_prev = 0.0;
    for (int t = 0; t < trials; t++) {
        limb lb = make_limb(t % 2 ? HINGE_LOCKED : HINGE_REVOLUTE, 0, 0, 0.3 + urand());
        mr_ik *ik = limb_ik(lb.s, 1, srand1() * 3.0);
        double base[60], o[3], e[3], tip[3], dir[3], tg[30] = {0};
        for (int k = 0; k < 3; k++)
            limb_pose(&lb, HINGE_REVOLUTE, 2, base + 20 * k);
        for (int k = 0; k < 3; k++) /* same hinge pose, its own axis */
            axis_q(lb.axis, srand1() * 0.7, base + 20 * k + 13);
        fk_points(lb.s, base, o, e, tip);
        rand_unit(dir);
        for (int k = 0; k < 3; k++) {
            double *g = tg + 10 * k, P[3];
            at(o, dir, 0.7 * lb.L, g);
            g[3] = 1.0;
            rand_unit(P);
            if (k == 1) /* on the root-target line: the range case */
                at(o, dir, 2.0 * lb.L, P);
            else
                at(o, P, 2.0 * lb.L, P);
            memcpy(g + 7, P, sizeof P);
        }
        memcpy(tg + 27, tg + 7, 3 * sizeof(double)); /* frame 2: frame 0's target and pole */
        double quats[24], out[60], stats[15];
        mr_ik_opts oo = tight_pinv(lb.L, 1);
        CHECK_STATUS(mr_ik_solve_frames(ik, 3, tg, 3, base, quats, out, stats, &oo, NULL, NULL), MR_OK);
        double single[20];
        memcpy(single, base + 40, sizeof single);
        mr_ik_solve(ik, tg + 20, single, &oo, NULL, NULL);
        double o1[3], e1[3], t1[3], o2[3], e2[3], t2[3];
        fk_points(lb.s, out + 40, o1, e1, t1);
        fk_points(lb.s, single, o2, e2, t2);
        double d = fmax(dist3(e1, e2), dist3(t1, t2)) / lb.L;
        worst_state = fmax(worst_state, d);
        bad_state += d > EXACT_TOL;
        double n0[3], n1[3], c[3];
        chain_normal(lb.s, out, n0);
        chain_normal(lb.s, out + 20, n1);
        mr_vec3_cross(n0, n1, c);
        double ang = atan2(mr_vec3_norm(c), fabs(mr_vec3_dot(n0, n1))); /* the plane, either side */
        worst_prev = fmax(worst_prev, fabs(ang));
        bad_prev += fabs(ang) > 1e-9;
        for (int k = 0; k < 3; k++)
            bad_stats += stats[5 * k] != 1.0 || stats[5 * k + 1] != 0.0;
        mr_ik_destroy(ik);
        mr_skel_destroy(lb.s);
    }
    printf("  frames: frame from its base = single solve within %.2e; range frame keeps the previous plane "
           "within %.2e rad\n", worst_state, worst_prev);
    CHECK_MSG(bad_state == 0, "frames: %d frames depend on the previous frame's solution", bad_state);
    CHECK_MSG(bad_prev == 0, "frames: %d range frames left the previous plane", bad_prev);
    CHECK_MSG(bad_stats == 0, "frames: %d stats rows not (converged, 0 iterations)", bad_stats);
}

/* Nested limbs (Rigify's quadruped legs): chain B's root hangs under chain A's root. Given in the
 * order [B, A], the workspace solves A first and B from A's result (Blender's tree order), so both
 * tips reach, and B's pose is what a solve of B alone from A's solved pose gives. */
static void test_nested_chains(void)
{
    const int parents[4] = {-1, 0, 0, 2};
    double rest[64], len[4] = {0.8, 0.7, 0.5, 0.6};
    const double I[4] = {1, 0, 0, 0}, X[3] = {1, 0, 0};
    double q1[4], q3[4];
    axis_q(X, 0.4, q1);
    axis_q(X, 0.5, q3);
    /* bone 1 bent about X at bone 0's tail; bone 2 from bone 0's middle (not connected) along +Y,
     * bone 3 bent about X at its tail */
    const double h0[3] = {0, 0, 0}, h1[3] = {0, 0.8, 0}, h2[3] = {0, 0.4, 0}, h3[3] = {0, 0.9, 0};
    set_rest(rest, I, h0), set_rest(rest + 16, q1, h1), set_rest(rest + 32, I, h2), set_rest(rest + 48, q3, h3);
    unsigned flags[4] = {0, MR_BONE_CONNECTED, 0, MR_BONE_CONNECTED};
    mr_skel_def def = {4, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    CHECK_STATUS(mr_skel_create(&def, &s, NULL), MR_OK);
    mr_joint_def j = mr_joint_def_default();
    mr_skel_set_joint(s, 0, &j), mr_skel_set_joint(s, 2, &j);
    j.lock[1] = j.lock[2] = 1;
    mr_skel_set_joint(s, 1, &j), mr_skel_set_joint(s, 3, &j);
    mr_ik_goal goals[2] = {tip_goal(3, 2), tip_goal(1, 2)};
    mr_ik *ik = NULL, *ia = NULL, *ib = NULL;
    CHECK_STATUS(mr_ik_create(s, 2, goals, &ik, NULL), MR_OK);
    CHECK_STATUS(mr_ik_create(s, 1, goals + 1, &ia, NULL), MR_OK);
    CHECK_STATUS(mr_ik_create(s, 1, goals, &ib, NULL), MR_OK);
    CHECK(mr_ik_analytic_goals(ik, NULL) == 2);
    int trials = 100, bad = 0;
    double worst = 0.0;
    for (int t = 0; t < trials && ik && ia && ib; t++) {
        double pose[40], seq[40], tg[20] = {0}, dir[3];
        rest_pose(4, pose);
        random_quat(pose + 3, 1.0);
        const double o[3] = {0, 0, 0};
        rand_unit(dir);
        at(o, dir, 0.3 + urand() * 1.0, tg + 10); /* A's target */
        tg[13] = 1.0;
        /* B's target: reachable from where A's solve puts bone 2 (below: A first) */
        memcpy(seq, pose, sizeof pose);
        mr_ik_opts oo = tight_pinv(1.0, 1);
        mr_ik_solve(ia, tg + 10, seq, &oo, NULL, NULL);
        double mats[64], b0[3];
        mr_skel_fk(s, seq, mats);
        b0[0] = mats[32 + 3], b0[1] = mats[32 + 7], b0[2] = mats[32 + 11];
        rand_unit(dir);
        at(b0, dir, 0.2 + urand() * 0.8, tg);
        tg[3] = 1.0;
        mr_ik_solve(ib, tg, seq, &oo, NULL, NULL);
        mr_ik_result r;
        mr_ik_solve(ik, tg, pose, &oo, &r, NULL);
        bad += !r.converged || r.iterations != 0;
        for (int i = 0; i < 40; i++)
            worst = fmax(worst, fabs(pose[i] - seq[i]));
    }
    printf("  nested chains: parents first, = A then B solved alone within %.2e (pose values)\n", worst);
    CHECK_MSG(bad == 0, "nested: %d not converged in closed form", bad);
    CHECK_MSG(worst <= EXACT_TOL * 100, "nested: %.3g from the sequential solve", worst);
    mr_ik_destroy(ik), mr_ik_destroy(ia), mr_ik_destroy(ib);
    mr_skel_destroy(s);
}

/* A float-stored rig: the passes make the closed form's write exact (0 iterations, the tip on the
 * target to rounding, not to float precision), poles and hinge kinds at random. */
static void test_float_rig(void)
{
    float_rest = 1;
    int trials = 200, bad = 0;
    double worst = 0.0;
    for (int t = 0; t < trials; t++) {
        int kind = t % N_KINDS;
        limb lb = make_limb(kind, 0, 0, 0.2 + urand());
        double base[20], o[3], e[3], tip[3], dir[3], P[3], tg[10] = {0};
        limb_pose(&lb, kind, 2, base);
        fk_points(lb.s, base, o, e, tip);
        rand_unit(dir), rand_unit(P);
        at(o, dir, (fabs(lb.l1 - lb.l2) + 0.05 * lb.L) + urand() * 0.9 * (lb.L - fabs(lb.l1 - lb.l2)), tg);
        at(o, P, 2.0 * lb.L, tg + 7);
        tg[3] = 1.0;
        mr_ik *ik = limb_ik(lb.s, t % 2, srand1() * 3.0);
        mr_ik_opts oo = tight_pinv(lb.L, 1);
        mr_ik_result r;
        mr_ik_solve(ik, tg, base, &oo, &r, NULL);
        double t1[3];
        tail_of(lb.s, base, 1, t1);
        worst = fmax(worst, dist3(t1, tg) / lb.L);
        bad += !r.converged || r.iterations != 0;
        mr_ik_destroy(ik);
        mr_skel_destroy(lb.s);
    }
    float_rest = 0;
    printf("  float-stored rests: tip within %.2e of the chain, %d/%d not in closed form\n", worst, bad, trials);
    CHECK_MSG(bad == 0, "float rig: %d solves not closed-form converged", bad);
    CHECK_MSG(worst <= EXACT_TOL, "float rig: tip %.3g", worst);
}

/* A parent frame that is no similarity (non-uniform scale above the limb): the closed form cannot
 * be written into the basis, the frame is solved iteratively (iterations > 0) and converges. */
static void test_fallback(void)
{
    const int parents[3] = {-1, 0, 1};
    double rest[48], len[3] = {0.5, 1.0, 0.8};
    const double I[4] = {1, 0, 0, 0}, h0[3] = {0, 0, 0}, h1[3] = {0, 0.5, 0}, h2[3] = {0, 1.5, 0};
    set_rest(rest, I, h0), set_rest(rest + 16, I, h1), set_rest(rest + 32, I, h2);
    unsigned flags[3] = {0, MR_BONE_CONNECTED, MR_BONE_CONNECTED};
    mr_skel_def def = {3, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    CHECK_STATUS(mr_skel_create(&def, &s, NULL), MR_OK);
    mr_joint_def j = mr_joint_def_default();
    mr_skel_set_joint(s, 1, &j);
    j.lock[1] = j.lock[2] = 1;
    mr_skel_set_joint(s, 2, &j);
    mr_ik_goal goal = tip_goal(2, 2);
    mr_ik *ik = NULL;
    CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
    CHECK(mr_ik_analytic_goals(ik, NULL) == 1);
    double pose[30], tg[10] = {0.3, 1.6, 0.6, 1, 0, 0, 0, 0, 0, 0};
    rest_pose(3, pose);
    double h[3] = {1, 0, 0};
    axis_q(h, 0.4, pose + 23);
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_result r;
    double uniform[30];
    memcpy(uniform, pose, sizeof pose);
    pose[7] = 1.0, pose[8] = 1.3, pose[9] = 0.8; /* the parent's non-uniform scale */
    CHECK_STATUS(mr_ik_solve(ik, tg, pose, &o, &r, NULL), MR_OK);
    printf("  fallback: non-uniform parent scale: converged %d in %d iterations\n", r.converged, r.iterations);
    CHECK(r.converged && r.iterations > 0);
    uniform[7] = uniform[8] = uniform[9] = 1.3; /* a uniform one is a similarity: closed form */
    CHECK_STATUS(mr_ik_solve(ik, tg, uniform, &o, &r, NULL), MR_OK);
    CHECK(r.converged && r.iterations == 0);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* Rigify's MCH-forearm_ik / MCH-shin_ik are not connected, their rest heads at the upper bone's
 * tail: Blender's IK does not look at use_connect, so the closed form takes them (and not a bone
 * whose head is apart from the tail). The closed form's tip is then on target, in 0 iterations;
 * with a location animated on the unconnected bone the tip is on target still (the model's bone 1
 * runs to the moved head). */
static void test_unconnected_middle(void)
{
    const int parents[3] = {-1, 0, 1};
    double len[3] = {0.5, 1.0, 0.8};
    const double I[4] = {1, 0, 0, 0}, h0[3] = {0, 0, 0}, h1[3] = {0, 0.5, 0};
    for (int apart = 0; apart < 2; apart++) {
        const double h2[3] = {0, 1.5, apart ? 0.05 : 0.0};
        double rest[48];
        set_rest(rest, I, h0), set_rest(rest + 16, I, h1), set_rest(rest + 32, I, h2);
        unsigned flags[3] = {0, MR_BONE_CONNECTED, 0};
        mr_skel_def def = {3, parents, rest, len, flags, NULL};
        mr_skel *s = NULL;
        CHECK_STATUS(mr_skel_create(&def, &s, NULL), MR_OK);
        if (!s)
            return;
        mr_joint_def j = mr_joint_def_default();
        mr_skel_set_joint(s, 1, &j);
        j.lock[1] = j.lock[2] = 1;
        mr_skel_set_joint(s, 2, &j);
        mr_ik_goal goal = tip_goal(2, 2);
        mr_ik *ik = NULL;
        CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
        size_t an = mr_ik_analytic_goals(ik, NULL);
        CHECK_MSG(an == (apart ? 0u : 1u), "unconnected middle (%s): %zu analytic goals",
                  apart ? "head apart" : "head at tail", an);
        for (int moved = 0; !apart && moved < 2; moved++) {
            double pose[30], tg[10] = {0.3, 1.6, 0.6, 1, 0, 0, 0, 0, 0, 0}, tip[3];
            rest_pose(3, pose);
            double h[3] = {1, 0, 0};
            axis_q(h, 0.4, pose + 23);
            if (moved)
                pose[20] = 0.02, pose[21] = -0.03, pose[22] = 0.01; /* bone 2's location */
            mr_ik_opts o = mr_ik_opts_default();
            mr_ik_result r;
            CHECK_STATUS(mr_ik_solve(ik, tg, pose, &o, &r, NULL), MR_OK);
            tail_of(s, pose, 2, tip);
            double miss = dist3(tip, tg) / 1.8;
            printf("  unconnected middle, head at tail%s: converged %d, %d iterations, "
                   "tip %.2e of the chain\n", moved ? ", location animated" : "", r.converged, r.iterations, miss);
            CHECK(r.converged && miss <= EXACT_TOL);
            if (!moved)
                CHECK(r.iterations == 0);
        }
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

int main(void)
{
    (void)fx_chain; /* ik_oracle.h's fixtures: not used here */
    test_agree_with_iterative();
    test_limits();
    test_out_of_reach();
    test_classify_and_mixed();
    test_frames();
    test_nested_chains();
    test_float_rig();
    test_fallback();
    test_unconnected_middle();
    return CHECK_SUMMARY();
}
