/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_twobone.c -- closed-form two-bone IK (see ik_twobone.h for the interface).
 *
 * Derivation.
 *
 * Notation: o the chain root, l1 and l2 the lengths, A and B the start orientations of bone 1 and
 * bone 2 (bone-local +Y is the bone's direction), g the target, D = g - o, d = |D|, u = D / d.
 * The start chain is a = l1 A y (bone 1 as a vector) and b = l2 B y, so the start tip is o + a + b.
 *
 * 1. The plane (Blender's pole). Blender's iksolver (IK_QJacobianSolver::ConstrainPoleVector) does
 *    not put the elbow anywhere itself: before iterating it turns the whole start chain about its
 *    root by one rotation S0 built from two "look-at" frames,
 *        dir = (tip - o)/|tip - o|,   up = A x cos(pole_angle) + A z sin(pole_angle),
 *        mat     = rows ( n(dir x up),   n(dir x up) x dir,   -dir ),
 *        poledir = u,                 poleup = (P - o)/|P - o|,
 *        polemat = rows ( n(u x poleup), n(u x poleup) x u,   -u ),
 *        S0 = polemat^T mat
 *    (n() normalizes). S0 maps each row of mat to the same row of polemat: the chain's root->tip
 *    line onto the root->target line, and the part of bone 1's `up` axis across that line onto the
 *    part of (P - o) across it. So after S0 the chain's tip lies on the line towards the target
 *    and `up` lies in the plane of o, g and P, on the pole's side. Then Blender iterates (damped
 *    least squares). For a planar limb whose middle joint is a hinge -- its axis h perpendicular
 *    to both bones, as on Rigify's limbs -- the error (along u) and the hinge's Jacobian column lie
 *    in the chain's plane and the problem is symmetric under the reflection through that plane,
 *    so the steps never leave it: Blender's answer is the in-plane solution reached from the
 *    pre-rotated start without changing the bend's side. That is what is computed below, exactly,
 *    instead of iterated (tests/tools/rigify_diagnose.py measures it against Blender 3.4's IK:
 *    within 1.4e-4 of the chain, Blender's own convergence, on 100 random hinge limbs with any
 *    pole angle). A free (3-DOF) middle joint is solved the same way here -- the smallest turn, in
 *    the start's plane -- but Blender's iteration does not keep that plane for it (its elbow left
 *    it by up to 0.44 of the chain in the same measurement): for free middle joints this is a
 *    closed form, not Blender's answer. The same construction without a pole (S0 =
 *    the shortest rotation taking dir onto u) keeps the start's plane, i.e. the rest bend turned
 *    as little as possible; with use_prev the plane is then turned about u onto the previous
 *    frame's (continuity across frames, no flips). Degenerate look-at frames (dir parallel to up,
 *    or the pole on the root-target line) define no plane: the "range of solutions" case, where the
 *    previous frame's plane is kept (or the start's when there is none).
 *
 * 2. The middle joint (law of cosines, general form). Let a, b be the pre-rotated bones, h the
 *    unit axis the middle joint turns about (the hinge axis in chain space, or for a free joint
 *    the normal n(a x b) of the chain's plane: the smallest turn that changes the bend). Turning
 *    bone 2 by theta about h (Rodrigues) splits b into b_par = (b.h) h, b_perp = b - b_par and
 *    b_x = h x b_perp:  R b = b_par + cos(theta) b_perp + sin(theta) b_x. Then
 *        |a + R b|^2 = C + P cos(theta) + Q sin(theta) = C + K cos(theta - phi),
 *        C = |a|^2 + |b|^2 + 2 a.b_par,  P = 2 a.b_perp,  Q = 2 a.b_x,
 *        K = sqrt(P^2 + Q^2),  phi = atan2(Q, P).
 *    For a planar limb (a.h = b.h = 0) this is the law of cosines: C = l1^2 + l2^2, K = 2 l1 l2,
 *    and theta - phi is pi minus the elbow's inner angle. Reaching distance d needs
 *        cos(theta - phi) = (d^2 - C) / K = c:
 *      - |c| <= 1: two solutions theta = phi +- acos(c) (bend either way). The one with the
 *        smaller |theta| (closer to the start, wrapped to (-pi, pi]) keeps the bend's side; on a
 *        tie (a straight start) the positive turn. A hinge limit that excludes it clamps it to
 *        the bound on its side (MR_TWOBONE_LIMIT, the tip then misses), even where the other bend
 *        would be inside the limit and reach: Blender's iteration walks from the start towards
 *        the near bend, stops at the bound and never crosses over to the other one (measured by
 *        tests/tools/rigify_diagnose.py: taking the other bend there put the elbow up to 0.33 of
 *        the chain from Blender's; with this rule clamped and free cases agree with Blender).
 *      - c > 1: out of reach. Rigid: theta = phi (the longest chain, straight for a planar limb).
 *        With stretch_max >= 1, both bones scale by s = d / sqrt(C + K) (the longest chain then
 *        reaches exactly), capped at stretch_max (then it falls short).
 *      - c < -1: inside the inner radius: theta = phi + pi (folded as far as the joint goes).
 *    The hinge limit also clamps these two.
 *
 * 3. The root (one rotation). With v = a + R b the root->tip vector after the middle joint turned
 *    (scaled by s), the root turns by S1, the shortest rotation taking v onto D: for a planar
 *    limb v and D are both in the plane (step 1 put the tip on the root->target line), so S1 is
 *    a turn about h and the plane is kept. Unreached targets get the same turn: the tip points
 *    at the target.
 *
 * Result: q1' = S1 S0 A, q2' = S1 R(h, theta) S0 B (both chain space), and R(h, theta) S0 B =
 * S0 B R(h_local, theta) with h_local = (S0 B)^T h: the middle joint's local turn is about its own
 * axis, as a hinge needs.
 */
#include "ik_twobone.h"

#include <math.h>
#include <string.h>

#include "mr_math.h"
#include "rotation.h"

/* Sines (|x cross y| of unit vectors) below this mean "parallel": no plane. A direction obtained
 * by normalizing a cross product of length s carries a relative error of about DBL_EPSILON / s;
 * at s = 1e-12 that is ~1e-4, the most a plane can be off and still count as defined. Below it
 * the pole (or the start) is treated as lying on the line: the range case. */
#define TB_PARALLEL_EPS 1e-12

/* A target closer to the root than this fraction of the chain has no direction: the range case
 * (the root->tip direction of the start is kept). Relative to the chain so it is scale-free. */
#define TB_AT_ROOT_EPS 1e-14

/* quat_between's half-angle form (1 + x.y, x cross y) loses the axis as x and y become opposite:
 * its relative error is about DBL_EPSILON / sqrt(1 + x.y), ~1e-13 at 1 + x.y = 1e-6, and grows
 * below that. So below it the rotation is built from a half turn instead (see quat_between). */
#define TB_OPPOSITE_EPS 1e-6

/* Any unit vector perpendicular to unit v. */
static void v3_any_perp(const double v[3], double o[3])
{
    /* cross with the world axis least aligned with v: |cross| >= sqrt(2/3) */
    double ax[3] = {0, 0, 0};
    int k = fabs(v[0]) <= fabs(v[1]) ? (fabs(v[0]) <= fabs(v[2]) ? 0 : 2) : (fabs(v[1]) <= fabs(v[2]) ? 1 : 2);
    ax[k] = 1.0;
    double c[3];
    mr_vec3_cross(v, ax, c);
    mr_vec3_normalize_min(c, 0.0, o);
}

/* The shortest rotation taking unit x onto unit y. Near-opposite vectors (1 + x.y below
 * TB_OPPOSITE_EPS) have no well-defined shortest rotation: there a half turn about `fallback`
 * (unit, perpendicular to x; any perpendicular when NULL) is followed by the short arc from -x to
 * y, so a caller that passes the plane's normal keeps the plane. */
static void quat_between(const double x[3], const double y[3], const double *fallback, double q[4])
{
    double c[3];
    mr_vec3_cross(x, y, c);
    double w = 1.0 + mr_vec3_dot(x, y);
    if (w < TB_OPPOSITE_EPS) {
        double ax[3], mx[3], small[4], half[4];
        if (fallback)
            memcpy(ax, fallback, sizeof ax);
        else
            v3_any_perp(x, ax);
        half[0] = 0.0, half[1] = ax[0], half[2] = ax[1], half[3] = ax[2];
        mr_vec3_scale(x, -1.0, mx);
        quat_between(mx, y, NULL, small); /* 1 + (-x).y > 2 - TB_OPPOSITE_EPS: the regular branch */
        mr_quat_mul(small, half, q);
        return;
    }
    /* q = (1 + x.y, x cross y) normalized: the half-angle form, exact for all but opposite x, y */
    double n = sqrt(w * w + mr_vec3_dot(c, c));
    q[0] = w / n, q[1] = c[0] / n, q[2] = c[1] / n, q[3] = c[2] / n;
}

/* Blender's look-at frame: rows (n(dir x up), n(dir x up) x dir, -dir); 0 if dir // up. */
static int lookat(const double dir[3], const double up[3], double m[9])
{
    double x[3], y[3];
    mr_vec3_cross(dir, up, x);
    if (mr_vec3_normalize_min(x, 0.0, x) < TB_PARALLEL_EPS)
        return 0;
    mr_vec3_cross(x, dir, y);
    m[0] = x[0], m[1] = x[1], m[2] = x[2];
    m[3] = y[0], m[4] = y[1], m[5] = y[2];
    m[6] = -dir[0], m[7] = -dir[1], m[8] = -dir[2];
    return 1;
}

static double wrap_pi(double a)
{
    a = fmod(a, MR_TWO_PI);
    if (a > MR_PI)
        a -= MR_TWO_PI;
    else if (a <= -MR_PI)
        a += MR_TWO_PI;
    return a;
}

static mr_status check_input(const mr_twobone *c, const mr_twobone_goal *g)
{
    if (!c || !g)
        return MR_ERR_ARG;
    if (!mr_finite_n(c->root, 3) || !mr_finite_n(c->q1, 4) || !mr_finite_n(c->q2, 4) || !isfinite(c->len1) ||
        !isfinite(c->len2) || !isfinite(c->stretch_max) || !mr_finite_n(g->target, 3))
        return MR_ERR_NONFINITE;
    if (c->hinge && !mr_finite_n(c->hinge_axis, 3))
        return MR_ERR_NONFINITE;
    if (c->use_limit && (!isfinite(c->limit_min) || !isfinite(c->limit_max)))
        return MR_ERR_NONFINITE;
    if (g->use_pole && (!mr_finite_n(g->pole, 3) || !isfinite(g->pole_angle)))
        return MR_ERR_NONFINITE;
    if (g->use_prev && !mr_finite_n(g->prev_normal, 3))
        return MR_ERR_NONFINITE;
    if (c->use_limit && c->limit_min > c->limit_max)
        return MR_ERR_ARG;
    if (c->stretch_max < 0.0 || (c->stretch_max > 0.0 && c->stretch_max < 1.0))
        return MR_ERR_ARG;
    if (!(c->len1 > 0.0) || !(c->len2 > 0.0))
        return MR_ERR_ZERO;
    if (c->hinge && mr_vec3_norm(c->hinge_axis) == 0.0)
        return MR_ERR_ZERO;
    if (g->use_prev && mr_vec3_norm(g->prev_normal) == 0.0)
        return MR_ERR_ZERO;
    mr_status st = mr_quat_check_unit(c->q1);
    if (!st)
        st = mr_quat_check_unit(c->q2);
    if (!st && c->hinge && fabs(mr_vec3_norm(c->hinge_axis) - 1.0) > MR_UNIT_EPS)
        st = MR_ERR_NOT_UNIT;
    return st;
}

/* Turn the (pre-rotated) chain about u so that its plane normal `n_cur` goes onto the part of
 * `want` across u; returns 0 (nothing done) when either is along u. */
static int twist_onto(const double u[3], const double n_cur[3], const double want[3], double q[4])
{
    double a[3], b[3], t[3];
    mr_vec3_scale(u, mr_vec3_dot(n_cur, u), t);
    mr_vec3_sub(n_cur, t, a);
    mr_vec3_scale(u, mr_vec3_dot(want, u), t);
    mr_vec3_sub(want, t, b);
    if (mr_vec3_normalize_min(a, 0.0, a) < TB_PARALLEL_EPS ||
        mr_vec3_normalize_min(b, 0.0, b) < TB_PARALLEL_EPS)
        return 0;
    quat_between(a, b, u, q);
    return 1;
}

mr_status mr_twobone_solve(const mr_twobone *c, const mr_twobone_goal *g, mr_twobone_result *out)
{
    mr_status st = check_input(c, g);
    if (st)
        return st;
    if (!out)
        return MR_ERR_ARG;
    unsigned flags = 0;
    const double Y[3] = {0, 1, 0}, X[3] = {1, 0, 0}, Z[3] = {0, 0, 1};
    double q1[4], q2[4], a[3], b[3], t[3];
    memcpy(q1, c->q1, sizeof q1);
    memcpy(q2, c->q2, sizeof q2);
    /* renormalize: inputs are unit within MR_UNIT_EPS, the algebra below wants them exact */
    mr_quat_normalize(q1, q1);
    mr_quat_normalize(q2, q2);
    mr_quat_rotate_unchecked(q1, Y, t);
    mr_vec3_scale(t, c->len1, a);
    mr_quat_rotate_unchecked(q2, Y, t);
    mr_vec3_scale(t, c->len2, b);
    double full = c->len1 + c->len2;

    double D[3], u[3], dir[3], ab[3];
    mr_vec3_sub(g->target, c->root, D);
    double d = mr_vec3_norm(D);
    mr_vec3_add(a, b, ab);
    if (mr_vec3_normalize_min(ab, 0.0, dir) <= TB_AT_ROOT_EPS * full) /* folded exactly onto the root */
        mr_vec3_normalize_min(a, 0.0, dir);
    if (d <= TB_AT_ROOT_EPS * full) {
        memcpy(u, dir, sizeof u); /* a target on the root: any direction reaches as well */
        flags |= MR_TWOBONE_RANGE;
    } else {
        mr_vec3_scale(D, 1.0 / d, u);
    }

    /* --- step 1: the plane ------------------------------------------------------------------ */
    double S0[4];
    int have_s0 = 0;
    if (g->use_pole && !(flags & MR_TWOBONE_RANGE)) {
        double ax[3], az[3], up[3], pu[3], M[9], PM[9];
        mr_quat_rotate_unchecked(q1, X, ax);
        mr_quat_rotate_unchecked(q1, Z, az);
        double ca = cos(g->pole_angle), sa = sin(g->pole_angle);
        for (int k = 0; k < 3; k++)
            up[k] = ax[k] * ca + az[k] * sa;
        mr_vec3_sub(g->pole, c->root, pu);
        if (mr_vec3_normalize_min(pu, 0.0, pu) > 0.0 && lookat(dir, up, M) && lookat(u, pu, PM)) {
            double PMt[9], R[9];
            mr_mat3_transpose(PM, PMt);
            mr_mat3_mul(PMt, M, R);
            if (mr_mat3_to_quat(R, S0) == MR_OK) {
                have_s0 = 1;
                flags |= MR_TWOBONE_POLE;
            }
        }
        if (!have_s0)
            flags |= MR_TWOBONE_RANGE; /* the pole (or the start) is on the line: no plane */
    }
    if (!have_s0) {
        /* shortest turn of the start's root->tip line onto u, the plane then onto the previous */
        double n0[3], perp[3];
        mr_vec3_cross(a, b, n0);
        int bent = mr_vec3_normalize_min(n0, 0.0, n0) >= TB_PARALLEL_EPS * c->len1 * c->len2;
        const double *fb = NULL;
        if (bent) {
            mr_vec3_cross(n0, dir, perp); /* opposite dir/u: a half turn about a line in the plane */
            if (mr_vec3_normalize_min(perp, 0.0, perp) > 0.0)
                fb = perp;
        }
        quat_between(dir, u, fb, S0);
        double n_cur[3], want[3], tw[4], tmp[4];
        if (g->use_prev) {
            mr_vec3_normalize_min(g->prev_normal, 0.0, want);
            if (c->hinge) {
                double qb[4];
                mr_quat_mul(S0, q2, qb);
                mr_quat_rotate_unchecked(qb, c->hinge_axis, n_cur);
            } else if (bent) {
                mr_quat_rotate_unchecked(S0, n0, n_cur);
            } else {
                memcpy(n_cur, want, sizeof n_cur); /* a straight free chain takes the old plane */
            }
            if (twist_onto(u, n_cur, want, tw)) {
                mr_quat_mul(tw, S0, tmp);
                memcpy(S0, tmp, sizeof tmp);
            }
        }
    }
    double A1[4], B1[4];
    mr_quat_mul(S0, q1, A1);
    mr_quat_mul(S0, q2, B1);
    mr_quat_rotate_unchecked(S0, a, t), memcpy(a, t, sizeof t);
    mr_quat_rotate_unchecked(S0, b, t), memcpy(b, t, sizeof t);

    /* --- the middle joint's axis h ---------------------------------------------------------- */
    double h[3];
    if (c->hinge) {
        double hl[3];
        mr_vec3_normalize_min(c->hinge_axis, 0.0, hl);
        mr_quat_rotate_unchecked(B1, hl, h);
    } else {
        mr_vec3_cross(a, b, h);
        if (mr_vec3_normalize_min(h, 0.0, h) < TB_PARALLEL_EPS * c->len1 * c->len2) {
            /* straight (or folded) free chain: the plane is the previous one, else across bone 1's
             * X axis (the axis Blender bones bend about by convention) */
            double cand[3];
            if (g->use_prev)
                mr_vec3_normalize_min(g->prev_normal, 0.0, cand);
            else
                mr_quat_rotate_unchecked(A1, X, cand);
            double an[3];
            mr_vec3_normalize_min(a, 0.0, an);
            mr_vec3_scale(an, mr_vec3_dot(cand, an), t);
            mr_vec3_sub(cand, t, h);
            if (mr_vec3_normalize_min(h, 0.0, h) < TB_PARALLEL_EPS)
                v3_any_perp(an, h);
            flags |= MR_TWOBONE_RANGE;
        }
    }

    /* --- step 2: theta ---------------------------------------------------------------------- */
    double bpar[3], bperp[3], bx[3];
    mr_vec3_scale(h, mr_vec3_dot(b, h), bpar);
    mr_vec3_sub(b, bpar, bperp);
    mr_vec3_cross(h, bperp, bx);
    double C = mr_vec3_dot(a, a) + mr_vec3_dot(b, b) + 2.0 * mr_vec3_dot(a, bpar);
    double P = 2.0 * mr_vec3_dot(a, bperp), Q = 2.0 * mr_vec3_dot(a, bx);
    double K = sqrt(P * P + Q * Q), phi = atan2(Q, P);
    double s = 1.0, theta;
    double lo = c->use_limit ? c->limit_min : -INFINITY, hi = c->use_limit ? c->limit_max : INFINITY;
    double cc = K > 0.0 ? (d * d - C) / K : (d * d > C ? 2.0 : (d * d < C ? -2.0 : 0.0));
    if (cc > 1.0) {
        theta = wrap_pi(phi);
        double longest = sqrt(C + K);
        if (c->stretch_max >= 1.0) {
            s = d / longest;
            if (s > c->stretch_max)
                s = c->stretch_max, flags |= MR_TWOBONE_FAR;
            flags |= MR_TWOBONE_STRETCH;
        } else {
            flags |= MR_TWOBONE_FAR;
        }
        if (theta < lo || theta > hi)
            theta = mr_clamp(theta, lo, hi), flags |= MR_TWOBONE_LIMIT;
    } else if (cc < -1.0) {
        theta = wrap_pi(phi + MR_PI);
        flags |= MR_TWOBONE_NEAR;
        if (theta < lo || theta > hi)
            theta = mr_clamp(theta, lo, hi), flags |= MR_TWOBONE_LIMIT;
    } else {
        double delta = acos(cc);
        double t1 = wrap_pi(phi + delta), t2 = wrap_pi(phi - delta);
        if (fabs(t2) < fabs(t1) || (fabs(t2) == fabs(t1) && t2 > t1)) {
            double tmp = t1;
            t1 = t2, t2 = tmp; /* t1: the preferred bend (the smaller turn; on a tie the positive) */
        }
        theta = t1;
        if (theta < lo || theta > hi)
            theta = mr_clamp(theta, lo, hi), flags |= MR_TWOBONE_LIMIT; /* never the other bend */
    }

    /* --- step 3: the root --------------------------------------------------------------------- */
    double Rh[4], Rb[3], v[3], vn[3], S1[4];
    mr_quat_from_unit_axis_angle_unchecked(h, theta, Rh);
    mr_quat_rotate_unchecked(Rh, b, Rb);
    mr_vec3_add(a, Rb, v);
    mr_vec3_scale(v, s, v);
    if (mr_vec3_normalize_min(v, 0.0, vn) > 0.0) {
        /* opposite v and u: a half turn about h's part across v (h itself for a planar limb)
         * keeps the plane */
        double hp[3];
        mr_vec3_scale(vn, mr_vec3_dot(h, vn), t);
        mr_vec3_sub(h, t, hp);
        int have_hp = mr_vec3_normalize_min(hp, 0.0, hp) >= TB_PARALLEL_EPS;
        quat_between(vn, u, have_hp ? hp : NULL, S1);
    } else {
        S1[0] = 1.0, S1[1] = S1[2] = S1[3] = 0.0; /* a chain folded onto its root points nowhere */
    }

    double Q1[4], Q2[4], tmp[4];
    mr_quat_mul(S1, A1, Q1);
    mr_quat_mul(Rh, B1, tmp);
    mr_quat_mul(S1, tmp, Q2);
    mr_quat_normalize(Q1, Q1);
    mr_quat_normalize(Q2, Q2);
    if (Q1[0] < 0.0)
        mr_vec3_scale(Q1 + 1, -1.0, Q1 + 1), Q1[0] = -Q1[0]; /* w >= 0: one of the two signs, fixed */
    if (Q2[0] < 0.0)
        mr_vec3_scale(Q2 + 1, -1.0, Q2 + 1), Q2[0] = -Q2[0];

    double e[3], tp[3], dy[3], n_out[3];
    mr_quat_rotate_unchecked(Q1, Y, dy);
    mr_vec3_scale(dy, s * c->len1, e);
    mr_vec3_add(c->root, e, e);
    mr_quat_rotate_unchecked(Q2, Y, dy);
    mr_vec3_scale(dy, s * c->len2, tp);
    mr_vec3_add(e, tp, tp);
    mr_quat_rotate_unchecked(S1, h, n_out);
    mr_vec3_normalize_min(n_out, 0.0, n_out);

    memcpy(out->q1, Q1, sizeof Q1);
    memcpy(out->q2, Q2, sizeof Q2);
    memcpy(out->elbow, e, sizeof e);
    memcpy(out->tip, tp, sizeof tp);
    memcpy(out->normal, n_out, sizeof n_out);
    out->theta = theta;
    out->stretch = s;
    out->flags = flags;
    return MR_OK;
}
