/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_ik_twobone.c -- the closed-form two-bone IK (csrc/ik_twobone.c).
 *
 * Oracles: FK of the returned orientations (written here, from the quaternions alone), the
 * iterative solver mr_ik_solve (pinv) on the same chain built as an mr_skel, and geometry the
 * cases imply (the straight chain along the target line, the folded chain, the pole's plane).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "ik.h"
#include "ik_twobone.h"
#include "rotation.h"
#include "skeleton.h"
#include "twobone_fixtures.h"

/* Reach on reachable targets: the closed form is a handful of products and one acos, so its
 * rounding is a few ulps of the chain's size; 1e-12 of the chain leaves room for ~1e4 ulps. */
#define REACH_TOL 1e-12
/* Agreement with the iterative solver: its own tolerance is set to 1e-13 of the chain, and its
 * elbow is only determined by the plane and the bend to the same order, so 1e-9 (the issue's
 * bar) is a bound that a different plane or bend would miss by orders of magnitude. */
#define AGREE_TOL 1e-9

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;

static double rnd(void) /* splitmix64 -> [0, 1) */
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static double urange(double lo, double hi)
{
    return lo + (hi - lo) * rnd();
}

static void rand_unit(double v[3])
{
    double n;
    do {
        v[0] = urange(-1, 1), v[1] = urange(-1, 1), v[2] = urange(-1, 1);
        n = mr_vec3_norm(v);
    } while (n < 0.1 || n > 1.0);
    v[0] /= n, v[1] /= n, v[2] /= n;
}

static void rand_quat(double q[4])
{
    double n;
    do {
        for (int k = 0; k < 4; k++)
            q[k] = urange(-1, 1);
        n = mr_quat_norm(q);
    } while (n < 0.1 || n > 1.0);
    for (int k = 0; k < 4; k++)
        q[k] /= n;
}

static void quat_x(double a, double q[4])
{
    q[0] = cos(0.5 * a), q[1] = sin(0.5 * a), q[2] = q[3] = 0.0;
}

static double dist3(const double a[3], const double b[3])
{
    double d[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
    return mr_vec3_norm(d);
}

/* FK of a result, from its quaternions and the lengths alone (the oracle for tip and elbow). */
static void fk(const mr_twobone *c, const mr_twobone_result *r, double elbow[3], double tip[3])
{
    const double Y[3] = {0, 1, 0};
    double y1[3], y2[3];
    mr_quat_rotate_unchecked(r->q1, Y, y1);
    mr_quat_rotate_unchecked(r->q2, Y, y2);
    for (int k = 0; k < 3; k++) {
        elbow[k] = c->root[k] + r->stretch * c->len1 * y1[k];
        tip[k] = elbow[k] + r->stretch * c->len2 * y2[k];
    }
}

/* A planar limb in the Rigify layout: bone 2 is bone 1 turned about their shared local X by
 * bend0, the middle joint a hinge about X. */
static mr_twobone planar_chain(double bend0, int hinge)
{
    mr_twobone c;
    memset(&c, 0, sizeof c);
    for (int k = 0; k < 3; k++)
        c.root[k] = urange(-2, 2);
    rand_quat(c.q1);
    double qb[4];
    quat_x(bend0, qb);
    mr_quat_mul(c.q1, qb, c.q2);
    c.len1 = urange(0.3, 1.5);
    c.len2 = urange(0.3, 1.5);
    c.hinge = hinge;
    c.hinge_axis[0] = 1.0;
    return c;
}

/* A target at a distance in the reachable annulus, shrunk by margin (fraction of the chain). */
static void reachable_target(const mr_twobone *c, double margin, double g[3])
{
    double L = c->len1 + c->len2, lo = fabs(c->len1 - c->len2) + margin * L, hi = L * (1.0 - margin);
    double u[3];
    rand_unit(u);
    double d = urange(lo, hi);
    for (int k = 0; k < 3; k++)
        g[k] = c->root[k] + d * u[k];
}

/* A pole at least 30 degrees off the root-target line. */
static void pole_off_line(const mr_twobone *c, const double g[3], double P[3])
{
    double u[3] = {g[0] - c->root[0], g[1] - c->root[1], g[2] - c->root[2]}, w[3];
    double n = mr_vec3_norm(u);
    for (int k = 0; k < 3; k++)
        u[k] /= n;
    do
        rand_unit(w);
    while (fabs(mr_vec3_dot(w, u)) > cos(30.0 * 3.14159265358979323846 / 180.0));
    double s = urange(0.5, 3.0);
    for (int k = 0; k < 3; k++)
        P[k] = c->root[k] + s * w[k];
}

/* Side of the elbow about the root->tip line, measured against direction `ref`: +1 or -1. */
static double elbow_side(const double o[3], const double e[3], const double tip[3], const double ref[3])
{
    double ax[3] = {tip[0] - o[0], tip[1] - o[1], tip[2] - o[2]}, eo[3] = {e[0] - o[0], e[1] - o[1], e[2] - o[2]};
    double n = mr_vec3_norm(ax);
    for (int k = 0; k < 3; k++)
        ax[k] /= n;
    double t = mr_vec3_dot(eo, ax), rr = mr_vec3_dot(ref, ax);
    double s = 0.0;
    for (int k = 0; k < 3; k++)
        s += (eo[k] - t * ax[k]) * (ref[k] - rr * ax[k]);
    return s >= 0.0 ? 1.0 : -1.0;
}

static void test_reach(void)
{
    int bad = 0, flagged = 0, unit = 1, hinge_kept = 1;
    double worst = 0.0;
    for (int t = 0; t < 4000; t++) {
        int hinge = t % 2, pole = (t / 2) % 2;
        mr_twobone c = planar_chain(urange(0.1, 2.5) * (t % 3 ? 1 : -1), hinge);
        mr_twobone_goal g;
        memset(&g, 0, sizeof g);
        reachable_target(&c, 0.01, g.target);
        if (pole) {
            g.use_pole = 1;
            pole_off_line(&c, g.target, g.pole);
            g.pole_angle = urange(-3.1, 3.1);
        }
        mr_twobone_result r;
        if (mr_twobone_solve(&c, &g, &r) != MR_OK) {
            bad++;
            continue;
        }
        double L = c.len1 + c.len2, e[3], tip[3];
        fk(&c, &r, e, tip);
        double err = fmax(dist3(tip, g.target), dist3(tip, r.tip)) / L;
        err = fmax(err, dist3(e, r.elbow) / L);
        if (err > worst)
            worst = err;
        flagged += (r.flags & (MR_TWOBONE_FAR | MR_TWOBONE_NEAR | MR_TWOBONE_LIMIT | MR_TWOBONE_STRETCH)) != 0;
        unit &= fabs(mr_quat_norm(r.q1) - 1.0) < 1e-15 * 8 && fabs(mr_quat_norm(r.q2) - 1.0) < 1e-15 * 8;
        if (hinge) {
            /* bone 2 relative to bone 1 changed by a turn about local X only */
            double i1[4], rel0[4], rel[4], d[4], ir[4];
            mr_quat_conjugate(c.q1, i1);
            mr_quat_mul(i1, c.q2, rel0);
            mr_quat_conjugate(r.q1, i1);
            mr_quat_mul(i1, r.q2, rel);
            mr_quat_conjugate(rel0, ir);
            mr_quat_mul(ir, rel, d);
            hinge_kept &= fabs(d[2]) < 1e-12 && fabs(d[3]) < 1e-12;
        }
    }
    printf("  reach: 4000 reachable targets, worst tip/elbow error %.3g of the chain\n", worst);
    CHECK_MSG(bad == 0, "reach: %d solves failed", bad);
    CHECK_MSG(worst <= REACH_TOL, "reach: worst error %.3g of the chain > %.3g", worst, REACH_TOL);
    CHECK_MSG(flagged == 0, "reach: %d reachable targets flagged far/near/limit/stretch", flagged);
    CHECK(unit);
    CHECK_MSG(hinge_kept, "reach: the hinge turned about an axis other than its own");
}

/* Blender's pole on a Rigify-style limb (the bend in bone 1's YZ plane, pole_angle +-90 degrees
 * so `up` = +-Z lies in that plane): the elbow lies in the plane of root, target and pole, on
 * the side the start's elbow had relative to `up`. */
static void test_pole_plane(void)
{
    double worst = 0.0;
    int side_ok = 1, flags_ok = 1;
    for (int t = 0; t < 2000; t++) {
        mr_twobone c = planar_chain(urange(0.1, 2.0) * (t % 2 ? 1 : -1), 1);
        mr_twobone_goal g;
        memset(&g, 0, sizeof g);
        reachable_target(&c, 0.02, g.target);
        g.use_pole = 1;
        pole_off_line(&c, g.target, g.pole);
        g.pole_angle = (t / 2) % 2 ? 1.5707963267948966 : -1.5707963267948966;
        mr_twobone_result r;
        CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
        flags_ok &= (r.flags & MR_TWOBONE_POLE) && !(r.flags & MR_TWOBONE_RANGE);
        double D[3], Pv[3], n[3], eo[3];
        for (int k = 0; k < 3; k++)
            D[k] = g.target[k] - c.root[k], Pv[k] = g.pole[k] - c.root[k], eo[k] = r.elbow[k] - c.root[k];
        mr_vec3_cross(D, Pv, n);
        double nn = mr_vec3_norm(n);
        double off = fabs(mr_vec3_dot(eo, n)) / nn / (c.len1 + c.len2);
        if (off > worst)
            worst = off;
        /* the start's side: elbow vs up = X cos(a) + Z sin(a) of bone 1 */
        const double X[3] = {1, 0, 0}, Z[3] = {0, 0, 1}, Y[3] = {0, 1, 0};
        double ax[3], az[3], up[3], y1[3], y2[3], e0[3], t0[3];
        mr_quat_rotate_unchecked(c.q1, X, ax);
        mr_quat_rotate_unchecked(c.q1, Z, az);
        for (int k = 0; k < 3; k++)
            up[k] = ax[k] * cos(g.pole_angle) + az[k] * sin(g.pole_angle);
        mr_quat_rotate_unchecked(c.q1, Y, y1);
        mr_quat_rotate_unchecked(c.q2, Y, y2);
        for (int k = 0; k < 3; k++)
            e0[k] = c.root[k] + c.len1 * y1[k], t0[k] = e0[k] + c.len2 * y2[k];
        side_ok &= elbow_side(c.root, e0, t0, up) == elbow_side(c.root, r.elbow, r.tip, Pv);
    }
    printf("  pole: 2000 targets, elbow off the pole plane by at most %.3g of the chain\n", worst);
    CHECK_MSG(worst <= REACH_TOL, "pole: elbow %.3g of the chain off the pole plane", worst);
    CHECK_MSG(side_ok, "pole: the elbow changed sides relative to the pole");
    CHECK(flags_ok);
}

/* The closed form against the iterative solver on the same chain (an mr_skel).
 *  (a) Blender 3.4's algorithm with marey's pinv as the iteration: the start turned by Blender's
 *      pre-solve pole rotation (twobone_fixtures.h), then mr_ik_solve without a pole. The answer
 *      must be the closed form's within AGREE_TOL: same plane, same bend.
 *  (b) mr_ik_solve with its own pole (use_pole): its answer must be one of the closed form's two
 *      solutions (the elbow mirrored about the root-target line is the other); how often it is the
 *      other one is printed (0 since ik.c turns to the pole only before iterating, as Blender 3.4's
 *      IK_QJacobianSolver::Solve does; its former post-solve turn flipped the elbow). */
static void test_agree_iterative(void)
{
    int trials = 600, failed_a = 0, failed_b = 0, other_b = 0, neither_b = 0;
    double worst_a = 0.0, worst_b = 0.0;
    for (int t = 0; t < trials; t++) {
        double l1 = urange(0.5, 1.5), l2 = urange(0.5, 1.5), bend0 = urange(0.2, 1.2), L = l1 + l2;
        mr_skel *s = tb_limb_skel(l1, l2, bend0);
        if (!s) {
            CHECK_MSG(0, "agree: skeleton");
            return;
        }
        mr_twobone c = tb_limb(l1, l2, bend0);
        mr_twobone_goal g;
        memset(&g, 0, sizeof g);
        reachable_target(&c, 0.05, g.target);
        pole_off_line(&c, g.target, g.pole);
        g.use_pole = 1;
        /* first half: Rigify's +-90 degrees (up in the bend plane); second half: any angle, where
         * only (a) applies (ik.c's post-solve turn then puts up, not the bend, into the pole plane) */
        int any_angle = t >= trials / 2;
        g.pole_angle = any_angle ? urange(-3.14, 3.14) : (t % 2 ? 1.5707963267948966 : -1.5707963267948966);
        mr_twobone_result r;
        CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
        double mirror[3], u[3], dd = mr_vec3_norm(g.target), eu;
        for (int k = 0; k < 3; k++)
            u[k] = g.target[k] / dd;
        eu = mr_vec3_dot(r.elbow, u);
        for (int k = 0; k < 3; k++)
            mirror[k] = 2.0 * eu * u[k] - r.elbow[k];

        for (int variant = 0; variant < 2 - any_angle; variant++) {
            mr_ik_goal goal = mr_ik_goal_default();
            goal.bone = 1;
            goal.chain_count = 2;
            goal.use_pole = variant == 1;
            goal.pole_angle = g.pole_angle;
            mr_ik *ik = NULL;
            if (mr_ik_create(s, 1, &goal, &ik, NULL) != MR_OK) {
                CHECK_MSG(0, "agree: mr_ik_create");
                break;
            }
            double tg[10] = {0}, pose[20] = {0}, mats[32];
            memcpy(tg, g.target, sizeof g.target);
            tg[3] = 1.0;
            memcpy(tg + 7, g.pole, sizeof g.pole);
            for (int b = 0; b < 2; b++)
                pose[10 * b + 3] = 1.0, pose[10 * b + 7] = pose[10 * b + 8] = pose[10 * b + 9] = 1.0;
            if (variant == 0) {
                /* start = rest turned by Blender's pole rotation (bone 0's rest is the identity, so
                 * its basis is its chain-space orientation) */
                double tip0[3] = {0.0, l1 + l2 * cos(bend0), l2 * sin(bend0)};
                double up[3] = {0.0, 0.0, sin(g.pole_angle)};
                up[0] = cos(g.pole_angle);
                double zero[3] = {0, 0, 0};
                blender_pole_rotation(zero, tip0, up, g.target, g.pole, pose + 3);
            }
            mr_ik_opts o = mr_ik_opts_default();
            o.method = MR_IK_PINV;
            o.analytic = 0; /* the iterative solver is the oracle here */
            o.tol = 1e-13 * L;
            o.max_iter = 300;
            mr_ik_result ir;
            mr_status st = mr_ik_solve(ik, tg, pose, &o, &ir, NULL);
            if (st != MR_OK || !ir.converged) {
                *(variant ? &failed_b : &failed_a) += 1;
            } else {
                mr_skel_fk(s, pose, mats);
                double e[3] = {mats[16 + 3], mats[16 + 7], mats[16 + 11]}, tail[3];
                const double loc[3] = {0, l2, 0};
                mr_skel_point(mats, 1, loc, tail);
                double err_same = fmax(dist3(tail, r.tip), dist3(e, r.elbow)) / L;
                if (variant == 0) {
                    worst_a = fmax(worst_a, err_same);
                } else {
                    double err_other = fmax(dist3(tail, r.tip), dist3(e, mirror)) / L;
                    other_b += err_other < err_same;
                    double err = fmin(err_same, err_other);
                    worst_b = fmax(worst_b, err);
                    neither_b += err > AGREE_TOL;
                }
            }
            mr_ik_destroy(ik);
        }
        mr_skel_destroy(s);
    }
    printf("  agree (a) Blender's pre-solve pole + pinv: %d/%d solved, worst tip/elbow %.3g of the chain\n",
           trials - failed_a, trials, worst_a);
    printf("  agree (b) mr_ik_solve's own pole (+-90 degrees): %d/%d solved, worst %.3g of the chain from one of "
           "the two solutions; the other bend in %d\n", trials / 2 - failed_b, trials / 2, worst_b, other_b);
    CHECK_MSG(failed_a <= trials / 100, "agree: pinv failed on %d of %d", failed_a, trials);
    CHECK_MSG(failed_b <= trials / 200, "agree: pinv (pole) failed on %d of %d", failed_b, trials);
    CHECK_MSG(worst_a <= AGREE_TOL, "agree: %.3g of the chain from Blender's pre-rotation + pinv", worst_a);
    CHECK_MSG(neither_b == 0, "agree: %d pole solves match neither closed-form solution", neither_b);
}

static void test_degenerate(void)
{
    mr_twobone c = tb_limb(1.0, 0.8, 0.5);
    mr_twobone_goal g;
    mr_twobone_result r;
    double L = 1.8, e[3], tip[3];

    /* out of reach, rigid: straight along the line to the target, the tip at L */
    memset(&g, 0, sizeof g);
    g.target[0] = 3.0, g.target[1] = 1.0, g.target[2] = -2.0;
    double d = mr_vec3_norm(g.target);
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK(r.flags & MR_TWOBONE_FAR);
    CHECK(!(r.flags & MR_TWOBONE_STRETCH));
    for (int k = 0; k < 3; k++)
        CHECK_NEAR(r.tip[k], g.target[k] * L / d, REACH_TOL * L);
    CHECK_NEAR(dist3(r.elbow, c.root), 1.0, REACH_TOL);
    CHECK_NEAR(fabs(r.theta), 0.5, 1e-12); /* straightening undoes the start bend exactly */

    /* out of reach, stretch allowed: reaches with s = d / L */
    c.stretch_max = 10.0;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK((r.flags & MR_TWOBONE_STRETCH) && !(r.flags & MR_TWOBONE_FAR));
    CHECK_NEAR(r.stretch, d / L, 1e-14 * d);
    fk(&c, &r, e, tip);
    CHECK_NEAR(dist3(tip, g.target), 0.0, REACH_TOL * d);
    /* capped stretch: falls short at stretch_max * L */
    c.stretch_max = 1.5;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK((r.flags & MR_TWOBONE_STRETCH) && (r.flags & MR_TWOBONE_FAR));
    CHECK_NEAR(r.stretch, 1.5, 0.0);
    CHECK_NEAR(dist3(r.tip, c.root), 1.5 * L, REACH_TOL * L);
    c.stretch_max = 0.0;

    /* too close: folded, the tip at |l1 - l2| towards the target */
    memset(&g, 0, sizeof g);
    g.target[2] = 0.05;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK(r.flags & MR_TWOBONE_NEAR);
    CHECK_NEAR(r.tip[2], 0.2, REACH_TOL * L);
    CHECK_NEAR(fabs(r.tip[0]) + fabs(r.tip[1]), 0.0, REACH_TOL * L);

    /* range: the pole on the root-target line defines no plane; use_prev keeps the old one */
    memset(&g, 0, sizeof g);
    g.target[0] = 0.3, g.target[1] = 1.2, g.target[2] = 0.4;
    g.use_pole = 1;
    for (int k = 0; k < 3; k++)
        g.pole[k] = 2.0 * g.target[k];
    g.use_prev = 1;
    g.prev_normal[0] = 0.2, g.prev_normal[1] = 0.1, g.prev_normal[2] = 1.0;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK((r.flags & MR_TWOBONE_RANGE) && !(r.flags & MR_TWOBONE_POLE));
    CHECK_NEAR(dist3(r.tip, g.target), 0.0, REACH_TOL * L);
    {
        double u[3], pn[3], t[3];
        double dd = mr_vec3_norm(g.target);
        for (int k = 0; k < 3; k++)
            u[k] = g.target[k] / dd;
        double pd = mr_vec3_dot(g.prev_normal, u);
        for (int k = 0; k < 3; k++)
            t[k] = g.prev_normal[k] - pd * u[k];
        double tn = mr_vec3_norm(t);
        for (int k = 0; k < 3; k++)
            pn[k] = t[k] / tn;
        CHECK_NEAR(mr_vec3_dot(r.normal, pn), 1.0, 1e-12); /* the previous plane, same side */
    }
    /* the same without use_prev: still reached, in the start's plane turned onto the line */
    g.use_prev = 0;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r), MR_OK);
    CHECK(r.flags & MR_TWOBONE_RANGE);
    CHECK_NEAR(dist3(r.tip, g.target), 0.0, REACH_TOL * L);

    /* target on the root (equal bones): any direction; folded onto the root exactly */
    mr_twobone c2 = tb_limb(1.0, 1.0, 0.7);
    memset(&g, 0, sizeof g);
    CHECK_STATUS(mr_twobone_solve(&c2, &g, &r), MR_OK);
    CHECK(r.flags & MR_TWOBONE_RANGE);
    CHECK_NEAR(dist3(r.tip, c2.root), 0.0, REACH_TOL * 2.0);

    /* two solutions: the start's bend picks one; the mirrored start gets the other, which reaches
     * too, its elbow mirrored about the root-target line */
    memset(&g, 0, sizeof g);
    g.target[1] = 1.2, g.target[2] = 0.5;
    mr_twobone_result r1, r2;
    CHECK_STATUS(mr_twobone_solve(&c, &g, &r1), MR_OK);
    mr_twobone cm = tb_limb(1.0, 0.8, -0.5);
    CHECK_STATUS(mr_twobone_solve(&cm, &g, &r2), MR_OK);
    CHECK_NEAR(dist3(r1.tip, g.target), 0.0, REACH_TOL * L);
    CHECK_NEAR(dist3(r2.tip, g.target), 0.0, REACH_TOL * L);
    {
        double u[3], m[3], dd = mr_vec3_norm(g.target);
        for (int k = 0; k < 3; k++)
            u[k] = g.target[k] / dd;
        double eu = mr_vec3_dot(r1.elbow, u);
        for (int k = 0; k < 3; k++)
            m[k] = 2.0 * eu * u[k] - r1.elbow[k];
        CHECK_NEAR(dist3(r2.elbow, m), 0.0, REACH_TOL * L);
    }
    CHECK(dist3(r1.elbow, r2.elbow) > 0.1); /* a genuinely different elbow */
    CHECK_NEAR(dist3(r1.elbow, c.root), 1.0, REACH_TOL);
    /* a limit excluding the picked bend clamps it at the bound on its side, as Blender's IK does;
     * it does not switch to the other bend (which the limit would allow here) */
    mr_twobone cl = c;
    cl.use_limit = 1;
    double bound = r1.theta > 0 ? r1.theta - 0.2 : r1.theta + 0.2;
    if (r1.theta > 0)
        cl.limit_min = -10.0, cl.limit_max = bound;
    else
        cl.limit_min = bound, cl.limit_max = 10.0;
    CHECK_STATUS(mr_twobone_solve(&cl, &g, &r2), MR_OK);
    CHECK(r2.flags & MR_TWOBONE_LIMIT);
    CHECK_NEAR(r2.theta, bound, 0.0);
    CHECK(dist3(r2.tip, g.target) > 1e-3);
    /* both bends excluded: clamped within the limit, flagged, off target */
    cl.limit_min = -1e-3, cl.limit_max = 1e-3;
    CHECK_STATUS(mr_twobone_solve(&cl, &g, &r2), MR_OK);
    CHECK(r2.flags & MR_TWOBONE_LIMIT);
    CHECK(r2.theta >= -1e-3 && r2.theta <= 1e-3);
    CHECK(dist3(r2.tip, g.target) > 1e-3);

    /* a free middle joint bends in the start's plane */
    mr_twobone cf = c;
    cf.hinge = 0;
    CHECK_STATUS(mr_twobone_solve(&cf, &g, &r), MR_OK);
    CHECK_NEAR(dist3(r.tip, g.target), 0.0, REACH_TOL * L);
    CHECK_NEAR(fabs(r.normal[0]), 1.0, 1e-12); /* the chain stays in the YZ plane */
}

static void test_bad_input(void)
{
    mr_twobone c = tb_limb(1.0, 1.0, 0.3), b;
    mr_twobone_goal g, gb;
    memset(&g, 0, sizeof g);
    g.target[1] = 1.5;
    mr_twobone_result r, sentinel;
    memset(&sentinel, 0x5a, sizeof sentinel);
    r = sentinel;
    CHECK_STATUS(mr_twobone_solve(NULL, &g, &r), MR_ERR_ARG);
    CHECK_STATUS(mr_twobone_solve(&c, NULL, &r), MR_ERR_ARG);
    CHECK_STATUS(mr_twobone_solve(&c, &g, NULL), MR_ERR_ARG);
    b = c, b.root[1] = NAN;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NONFINITE);
    b = c, b.q2[0] = INFINITY;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NONFINITE);
    b = c, b.len2 = NAN;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NONFINITE);
    gb = g, gb.target[0] = NAN;
    CHECK_STATUS(mr_twobone_solve(&c, &gb, &r), MR_ERR_NONFINITE);
    gb = g, gb.use_pole = 1, gb.pole[2] = NAN;
    CHECK_STATUS(mr_twobone_solve(&c, &gb, &r), MR_ERR_NONFINITE);
    gb = g, gb.use_pole = 1, gb.pole[2] = 1.0, gb.pole_angle = NAN;
    CHECK_STATUS(mr_twobone_solve(&c, &gb, &r), MR_ERR_NONFINITE);
    gb = g, gb.pole[2] = NAN; /* unused pole: ignored */
    CHECK_STATUS(mr_twobone_solve(&c, &gb, &r), MR_OK);
    r = sentinel;
    b = c, b.len1 = 0.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_ZERO);
    b = c, b.len2 = -1.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_ZERO);
    b = c, b.hinge_axis[0] = 0.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_ZERO);
    b = c, b.hinge_axis[0] = 2.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NOT_UNIT);
    b = c, b.q1[0] = 2.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NOT_UNIT);
    b = c, b.use_limit = 1, b.limit_min = 1.0, b.limit_max = 0.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_ARG);
    b = c, b.use_limit = 1, b.limit_min = NAN, b.limit_max = 0.0;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_NONFINITE);
    b = c, b.stretch_max = 0.5;
    CHECK_STATUS(mr_twobone_solve(&b, &g, &r), MR_ERR_ARG);
    gb = g, gb.use_prev = 1;
    CHECK_STATUS(mr_twobone_solve(&c, &gb, &r), MR_ERR_ZERO);
    CHECK(memcmp(&r, &sentinel, sizeof r) == 0); /* nothing written on failure */
}

int main(void)
{
    printf("test_ik_twobone\n");
    test_reach();
    test_pole_plane();
    test_agree_iterative();
    test_degenerate();
    test_bad_input();
    return CHECK_SUMMARY();
}
