/*
 * Certify with a calibrated robot's leg sets, compiled (calibrated.h): the
 * twin of gough_dk_ros/calibrated.py, whose module docstring gives the
 * argument (steps 1 and 2). Each function names the Python function it
 * mirrors in brackets, and does its operations in the same order:
 *   - every sum, difference, product, quotient, square and square root is
 *     Lemma 1 (interval.h, rounding.h);
 *   - every sum of several terms (a dot product, a matrix product) is
 *     Lemma 2 (rd_sum_bounds);
 *   - the floats (the direction n of _unit_dot and its mu, the
 *     preconditioner C, the midpoint) only choose where to look: the
 *     identities they enter hold for any float.
 * numpy sums the terms in its own order, so the bounds agree to the last
 * bits, not bit for bit (test_kernel.py compares them, and both hold
 * sampled exact values).
 */
#include "calibrated.h"

#include <math.h>
#include <string.h>

#include "interval.h"
#include "parts.h"

typedef struct {
    double lo, hi;
} Iv;

typedef char iv_is_two_doubles[sizeof(Iv) == 2 * sizeof(double) ? 1 : -1]; /* sum() reads an Iv array with stride 2 */

static inline Iv pt(double x) { return (Iv){x, x}; }

static inline Iv add(Iv a, Iv b)
{
    Iv r;
    iv_add(a.lo, a.hi, b.lo, b.hi, &r.lo, &r.hi);
    return r;
}

static inline Iv sub(Iv a, Iv b)
{
    Iv r;
    iv_sub(a.lo, a.hi, b.lo, b.hi, &r.lo, &r.hi);
    return r;
}

static inline Iv mul(Iv a, Iv b)
{
    Iv r;
    iv_mul(a.lo, a.hi, b.lo, b.hi, &r.lo, &r.hi);
    return r;
}

static inline Iv sqr(Iv a)
{
    Iv r;
    iv_sqr(a.lo, a.hi, &r.lo, &r.hi);
    return r;
}

static inline Iv neg(Iv a) { return (Iv){-a.hi, -a.lo}; }

static inline Iv meet(Iv a, Iv b) { return (Iv){rd_max(a.lo, b.lo), rd_min(a.hi, b.hi)}; }

/* Lemma 2 over n terms (an Iv array is lo, hi, lo, hi, ...: stride 2) */
static inline Iv sum(const Iv *t, int n)
{
    Iv r;
    rd_sum_bounds(&t[0].lo, &t[0].hi, n, 2, &r.lo, &r.hi);
    return r;
}

/* [Interval.norm] sqrt of the sum of squares, its lower bound clamped at 0 */
static Iv norm3(const Iv v[3])
{
    Iv s[3] = {sqr(v[0]), sqr(v[1]), sqr(v[2])}, t = sum(s, 3);
    return (Iv){rd_sqrt_down(rd_max(t.lo, 0.0)), rd_sqrt_up(t.hi)};
}

/* [kinematics._cross] */
static void cross(const Iv a[3], const Iv b[3], Iv out[3])
{
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        out[i] = sub(mul(a[j], b[k]), mul(a[k], b[j]));
    }
}

/* [interval.matmul, general path] a (m x n) times b (n x p), each product
 * Lemma 1 and each sum Lemma 2 */
static void matmul(const Iv *a, const Iv *b, int m, int n, int p, Iv *out)
{
    Iv t[8];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < p; j++) {
            for (int r = 0; r < n; r++)
                t[r] = mul(a[i * n + r], b[r * p + j]);
            out[i * p + j] = sum(t, n);
        }
}

/* leg e's parameters x0 + T hull(0, C) (7), its centre, its coefficients */
static void params(const double *s, int e, Iv x[7])
{
    for (int j = 0; j < 7; j++)
        x[j] = (Iv){s[LS_XLO + 7 * e + j], s[LS_XHI + 7 * e + j]};
}

/* [calibrated._unit_dot] (v / |v|) . m_j (7) over the boxes v (3) and m
 * (3 x 7): Lagrange's identity with a float n near v's direction,
 *     (v . m_j) / |v| = mu_j (|n| - |v x n|^2 / (|v| (|v| |n| + v . n))) + (v . m_perp_j) / |v|,
 * m_perp_j = m_j - mu_j n, intersected with the plain evaluation. 0 when
 * |v| may be 0 (the caller gives up on the leg). */
static int unit_dot(const Iv v[3], const Iv m[21], Iv out[7])
{
    Iv nv = norm3(v), u[3], t[3];
    for (int i = 0; i < 3; i++)
        if (!iv_div(v[i].lo, v[i].hi, nv.lo, nv.hi, &u[i].lo, &u[i].hi))
            return 0;
    for (int j = 0; j < 7; j++) { /* the plain evaluation */
        for (int i = 0; i < 3; i++)
            t[i] = mul(m[7 * i + j], u[i]);
        out[j] = sum(t, 3);
    }
    double n[3], nn = 0.0;
    for (int i = 0; i < 3; i++) {
        n[i] = iv_mid(v[i].lo, v[i].hi);
        nn += n[i] * n[i];
    }
    nn = sqrt(nn);
    Iv ni[3];
    for (int i = 0; i < 3; i++) {
        n[i] /= nn;
        if (!isfinite(n[i]))
            return 1;
        ni[i] = pt(n[i]);
    }
    Iv norm_n = norm3(ni), vn[3];
    for (int i = 0; i < 3; i++)
        vn[i] = mul(v[i], ni[i]);
    Iv den = mul(nv, add(mul(nv, norm_n), sum(vn, 3)));
    if (!(den.lo > 0.0))
        return 1;
    Iv c[3], c2[3], q;
    cross(v, ni, c);
    for (int i = 0; i < 3; i++)
        c2[i] = sqr(c[i]);
    if (!iv_div(sum(c2, 3).lo, sum(c2, 3).hi, den.lo, den.hi, &q.lo, &q.hi))
        return 1;
    Iv cos_term = sub(norm_n, q);
    for (int j = 0; j < 7; j++) {
        double mu = 0.0; /* any float: the identity holds for every mu */
        for (int i = 0; i < 3; i++)
            mu += iv_mid(m[7 * i + j].lo, m[7 * i + j].hi) * n[i];
        Iv perp[3], r;
        for (int i = 0; i < 3; i++)
            perp[i] = mul(sub(m[7 * i + j], mul(ni[i], pt(mu))), v[i]);
        if (!iv_div(sum(perp, 3).lo, sum(perp, 3).hi, nv.lo, nv.hi, &r.lo, &r.hi))
            return 1;
        out[j] = meet(add(mul(pt(mu), cos_term), r), out[j]);
    }
    return 1;
}

/* [calibrated.widening] W_e = up(mag(sum_j (grad_c psi_e)_j C_j)), with
 * grad_c psi = u . (R T_b - T_a) - T_l over the poses and hull(0, C) (mean
 * value theorem in c; module docstring, step 1) */
void ls_widening(const double *s, const double rot_lo[9], const double rot_hi[9], const double base_lo[18],
                 const double base_hi[18], double w[6])
{
    Iv rot[9];
    for (int i = 0; i < 9; i++)
        rot[i] = (Iv){rot_lo[i], rot_hi[i]};
    for (int e = 0; e < 6; e++) {
        Iv x[7], rb[3], v[3], tb[21], m[21], g[7], gc[7];
        params(s, e, x);
        matmul(rot, x + 3, 3, 3, 1, rb);
        for (int i = 0; i < 3; i++)
            v[i] = sub(add((Iv){base_lo[3 * e + i], base_hi[3 * e + i]}, rb[i]), x[i]);
        for (int i = 0; i < 21; i++)
            tb[i] = pt(s[LS_TB + 21 * e + i]);
        matmul(rot, tb, 3, 3, 7, m);
        for (int i = 0; i < 21; i++)
            m[i] = sub(m[i], pt(s[LS_TA + 21 * e + i]));
        if (!unit_dot(v, m, g)) {
            w[e] = RD_INF;
            continue;
        }
        for (int j = 0; j < 7; j++)
            gc[j] = mul(sub(g[j], pt(s[LS_TL + 7 * e + j])), (Iv){s[LS_CLO + 7 * e + j], s[LS_CHI + 7 * e + j]});
        Iv t = sum(gc, 7);
        double out = rd_up(iv_mag(t.lo, t.hi));
        w[e] = isfinite(out) ? out : RD_INF;
    }
}

/* [calibrated._series] [lead - second t2, lead], each bound one rounding
 * outward (an alternating series with decreasing terms, t2 <= 1) */
static Iv series(double t2, double lead, double second)
{
    return (Iv){rd_down(rd_down(lead) - rd_mul_up(rd_up(second), t2)), rd_up(lead)};
}

/* [calibrated._rotation_terms] exp([w]x) = I + a1 S + a2 S^2 and J_l = I +
 * a2 S + b2 S^2, S = [w]x, by the series bounds */
static void rotation_terms(const Iv w[3], Iv ex[9], Iv jl[9])
{
    Iv w2[3] = {sqr(w[0]), sqr(w[1]), sqr(w[2])};
    double t2 = rd_up(sum(w2, 3).hi);
    Iv z = mul(w[0], pt(0.0));
    Iv sk[9] = {z, neg(w[2]), w[1], w[2], z, neg(w[0]), neg(w[1]), w[0], z}, s2[9];
    matmul(sk, sk, 3, 3, 3, s2);
    Iv a1 = series(t2, 1.0, 1.0 / 6.0), a2 = series(t2, 0.5, 1.0 / 24.0), b2 = series(t2, 1.0 / 6.0, 1.0 / 120.0);
    for (int i = 0; i < 9; i++) {
        Iv eye = pt(i % 4 == 0 ? 1.0 : 0.0);
        ex[i] = add(add(eye, mul(sk[i], a1)), mul(s2[i], a2));
        jl[i] = add(add(eye, mul(sk[i], a2)), mul(s2[i], b2));
    }
}

/* [calibrated._true_system] f_e = |v_e|^2 - (r_e + l_e)^2 with v_e = p + R
 * b_e - A_e, R = exp([w]x) R0, df/dp = 2 v_e, df/dw = -2 ((p - A_e) x R
 * b_e)^T J_l; point: f is the centred form in c, |v0|^2 - (r + l0)^2 +
 * grad_c f . C with grad_c f = 2 v . (R T_b - T_a) - 2 (r + l) T_l */
static void true_system(const double *s, const Iv rot0[9], const Iv y[6], const double *readings,
                        const double *errors, int point, Iv f[6], Iv jac[36])
{
    Iv ex[9], jl[9], rot[9], jlt[9];
    rotation_terms(y + 3, ex, jl);
    matmul(ex, rot0, 3, 3, 3, rot);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            jlt[3 * i + j] = jl[3 * j + i];
    for (int e = 0; e < 6; e++) {
        Iv x[7], rb[3], v[3], pa[3], cr[3], dw[3];
        params(s, e, x);
        Iv length = {rd_down(readings[e] - errors[e]), rd_up(readings[e] + errors[e])};
        matmul(rot, x + 3, 3, 3, 1, rb);
        for (int i = 0; i < 3; i++) {
            v[i] = sub(add(y[i], rb[i]), x[i]);
            pa[i] = sub(y[i], x[i]);
        }
        Iv rho = add(length, x[6]);
        cross(pa, rb, cr);
        matmul(jlt, cr, 3, 3, 1, dw);
        for (int i = 0; i < 3; i++) {
            jac[6 * e + i] = mul(v[i], pt(2.0));
            jac[6 * e + 3 + i] = mul(dw[i], pt(-2.0));
        }
        Iv sq[3] = {sqr(v[0]), sqr(v[1]), sqr(v[2])};
        if (!point) {
            f[e] = sub(sum(sq, 3), sqr(rho));
            continue;
        }
        const double *x0 = s + LS_X0 + 7 * e;
        Iv b0[3] = {pt(x0[3]), pt(x0[4]), pt(x0[5])}, rb0[3], v0[3], tb[21], m[21], grad[7], t[3];
        matmul(rot, b0, 3, 3, 1, rb0);
        for (int i = 0; i < 3; i++) {
            v0[i] = sub(add(y[i], rb0[i]), pt(x0[i]));
            sq[i] = sqr(v0[i]);
        }
        for (int i = 0; i < 21; i++)
            tb[i] = pt(s[LS_TB + 21 * e + i]);
        matmul(rot, tb, 3, 3, 7, m);
        Iv rho2 = mul(rho, pt(2.0));
        for (int j = 0; j < 7; j++) {
            for (int i = 0; i < 3; i++)
                t[i] = mul(sub(m[7 * i + j], pt(s[LS_TA + 21 * e + 7 * i + j])), v[i]);
            Iv d = mul(sum(t, 3), pt(2.0));
            grad[j] = mul(sub(d, mul(pt(s[LS_TL + 7 * e + j]), rho2)), (Iv){s[LS_CLO + 7 * e + j], s[LS_CHI + 7 * e + j]});
        }
        f[e] = add(sub(sum(sq, 3), sqr(add(length, pt(x0[6])))), sum(grad, 7));
    }
}

void ls_true_system(const double *s, const double rot0_lo[9], const double rot0_hi[9], const double ylo[6],
                    const double yhi[6], const double readings[6], const double errors[6], int point, double flo[6],
                    double fhi[6], double jlo[36], double jhi[36])
{
    Iv rot0[9], y[6], f[6], jac[36];
    for (int i = 0; i < 9; i++)
        rot0[i] = (Iv){rot0_lo[i], rot0_hi[i]};
    for (int i = 0; i < 6; i++)
        y[i] = (Iv){ylo[i], yhi[i]};
    true_system(s, rot0, y, readings, errors, point, f, jac);
    for (int i = 0; i < 6; i++) {
        flo[i] = f[i].lo;
        fhi[i] = f[i].hi;
    }
    for (int i = 0; i < 36; i++) {
        jlo[i] = jac[i].lo;
        jhi[i] = jac[i].hi;
    }
}

/* [calibrated._preconditioner] c (6 x 6): a float inverse of mid(jac), the
 * 6 x 6 block of fp_inv9 on mid(jac) padded with the identity; 0 when jac
 * is not finite, mid(jac) is singular or c is not finite (any float matrix
 * serves the tests that use it: only their checks are rigorous). */
static int preconditioner(const Iv jac[36], double c[36])
{
    double a[81], c9[81];
    for (int i = 0; i < 81; i++)
        a[i] = (i % 10 == 0) ? 1.0 : 0.0;
    for (int i = 0; i < 36; i++) {
        if (!(isfinite(jac[i].lo) && isfinite(jac[i].hi)))
            return 0;
        a[9 * (i / 6) + i % 6] = iv_mid(jac[i].lo, jac[i].hi);
    }
    if (!fp_inv9(a, c9))
        return 0;
    for (int i = 0; i < 36; i++) {
        c[i] = c9[9 * (i / 6) + i % 6];
        if (!isfinite(c[i]))
            return 0;
    }
    return 1;
}

/* [calibrated._krawczyk_numpy] K = y~ - C f(y~) + (I - C J(Y)) (Y - y~),
 * C a float inverse of mid(J(Y)) (preconditioner), every product Lemma 1
 * and every sum Lemma 2 */
int ls_krawczyk(const double *s, const double rot0_lo[9], const double rot0_hi[9], const double ylo[6],
                const double yhi[6], const double readings[6], const double errors[6], double klo[6], double khi[6])
{
    Iv rot0[9], y[6], f[6], jac[36], yt[6], ft[6], unused[36];
    for (int i = 0; i < 9; i++)
        rot0[i] = (Iv){rot0_lo[i], rot0_hi[i]};
    for (int i = 0; i < 6; i++)
        y[i] = (Iv){ylo[i], yhi[i]};
    Iv w2[3] = {sqr(y[3]), sqr(y[4]), sqr(y[5])};
    if (!(sum(w2, 3).hi < 0.25))
        return 0; /* the series bounds need theta <= 1; the balls here are far smaller */
    true_system(s, rot0, y, readings, errors, 0, f, jac);
    for (int i = 0; i < 6; i++)
        yt[i] = pt(iv_mid(y[i].lo, y[i].hi));
    true_system(s, rot0, yt, readings, errors, 1, ft, unused);
    for (int i = 0; i < 6; i++)
        if (!(isfinite(ft[i].lo) && isfinite(ft[i].hi)))
            return 0;
    double c[36];
    if (!preconditioner(jac, c))
        return 0;
    Iv cp[36], cf[6], cj[36], d[6], r[6];
    for (int i = 0; i < 36; i++)
        cp[i] = pt(c[i]);
    matmul(cp, ft, 6, 6, 1, cf);
    matmul(cp, jac, 6, 6, 6, cj);
    for (int i = 0; i < 36; i++)
        cj[i] = sub(pt(i % 7 == 0 ? 1.0 : 0.0), cj[i]);
    for (int i = 0; i < 6; i++)
        d[i] = sub(y[i], yt[i]);
    matmul(cj, d, 6, 6, 1, r);
    for (int i = 0; i < 6; i++) {
        Iv k = add(sub(yt[i], cf[i]), r[i]);
        klo[i] = k.lo;
        khi[i] = k.hi;
    }
    return 1;
}

/* [calibrated._regular] every matrix in jac (6 x 6) is regular: with C a
 * float inverse of mid(jac) and A >= |I - C jac| (the point C times the
 * interval J by Lemma 3, the difference by Lemma 1), a float z > 0 with
 * A z < z (products rounded up, the sums by Lemma 2) proves rho(A) < 1 (Perron-Frobenius), so C M = I - (I - C M) is
 * regular for every M in jac (Neumaier, Th. 4.1.3). */
static int regular(const Iv jac[36])
{
    double c[36], jlo[36], jhi[36], cjlo[36], cjhi[36];
    if (!preconditioner(jac, c))
        return 0;
    for (int i = 0; i < 36; i++) {
        jlo[i] = jac[i].lo;
        jhi[i] = jac[i].hi;
    }
    if (!fp_matmul_point(c, jlo, jhi, 6, 6, 6, cjlo, cjhi)) /* a point C times J: Lemma 3 */
        return 0;
    double a[36], z[6], t[6];
    for (int i = 0; i < 36; i++) {
        Iv d = sub(pt(i % 7 == 0 ? 1.0 : 0.0), (Iv){cjlo[i], cjhi[i]});
        a[i] = iv_mag(d.lo, d.hi);
        if (!isfinite(a[i]))
            return 0;
    }
    for (int i = 0; i < 6; i++)
        z[i] = 1.0;
    for (int it = 0; it < 30; it++) { /* towards the Perron vector: a float guess, the test below is rigorous */
        double zmax = 0.0, nz[6];
        for (int i = 0; i < 6; i++)
            zmax = rd_max(zmax, z[i]);
        for (int i = 0; i < 6; i++) {
            double s = 0.0;
            for (int j = 0; j < 6; j++)
                s += a[6 * i + j] * z[j];
            nz[i] = s + 1e-6 * zmax;
        }
        double m = 0.0;
        for (int i = 0; i < 6; i++)
            m = rd_max(m, nz[i]);
        if (!(m > 0.0) || !isfinite(m))
            return 0;
        for (int i = 0; i < 6; i++)
            z[i] = nz[i] / m;
    }
    for (int i = 0; i < 6; i++) {
        for (int j = 0; j < 6; j++)
            t[j] = rd_mul_up(a[6 * i + j], z[j]);
        if (!(rd_upper_bound(t, 6, 1) < z[i]))
            return 0;
    }
    return 1;
}

/* [calibrated.true_pose_unique] the pose box: positions [plo, phi], and
 * omega in [-theta, theta]^3 about R(q) (a rotation within theta of R(q) is
 * exp([omega]x) R(q) with |omega| <= theta); the true system's Jacobian over
 * it, for every geometry in the sets and length in the error box. */
int ls_unique(const KernelConstants *k, const double *s, const double q[4], const double plo[3], const double phi[3],
              double theta, const double readings[6], const double errors[6])
{
    double rlo[9], rhi[9];
    if (!(theta >= 0.0 && isfinite(theta)))
        return 0;
    fp_rotation_enclosure(k, q, rlo, rhi);
    Iv rot0[9], y[6], f[6], jac[36];
    for (int i = 0; i < 9; i++)
        rot0[i] = (Iv){rlo[i], rhi[i]};
    for (int i = 0; i < 3; i++) {
        y[i] = (Iv){plo[i], phi[i]};
        y[3 + i] = (Iv){-theta, theta};
    }
    Iv w2[3] = {sqr(y[3]), sqr(y[4]), sqr(y[5])};
    if (!(sum(w2, 3).hi < 0.25))
        return 0; /* the series bounds need theta <= 1; as in ls_krawczyk */
    true_system(s, rot0, y, readings, errors, 0, f, jac);
    return regular(jac);
}
