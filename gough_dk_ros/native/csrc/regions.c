/*
 * regions.h: the tightening and the continuation proof of a solution region,
 * the twins of existence.quadratic_krawczyk, regions.tighten_region's steps
 * and regions.continuation_proof. Their float parts (the inverse of J(m),
 * Newton, the Perron vector) are computed another way than numpy's, so the
 * twins agree to the float noise, and every bound rests on the same lemmas
 * (rounding.h), cited at each use.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "regions.h"

#include <math.h>

#include "clock.h"
#include "interval.h"
#include "parts.h"

#define N 9
#define NEWTON_ITERS 12  /* existence.newton's default max_iter */
#define NEWTON_TOL 1e-14 /* and tol */
#define PERRON_ITERS 60  /* power iterations for the Perron vector: any v > 0 gives a bound */
#define SHRINK 0.01      /* tighten_region: a step must shrink some width by 1 % */

/* The magnitude of I - C J, J an interval matrix: |I - C J| entry by entry
 * (C J by Lemma 3, 1 - x by Lemma 1); 0 on a non-finite entry. */
static int eye_minus_mag(const double c[N * N], const double jlo[N * N], const double jhi[N * N], double m[N * N])
{
    double cjlo[N * N], cjhi[N * N];
    if (!fp_matmul_point(c, jlo, jhi, N, N, N, cjlo, cjhi))
        return 0;
    for (int i = 0; i < N * N; i++) {
        double d = (i % (N + 1)) == 0 ? 1.0 : 0.0, l, h;
        iv_sub(d, d, cjlo[i], cjhi[i], &l, &h);
        m[i] = iv_mag(l, h);
        if (!isfinite(m[i]))
            return 0;
    }
    return 1;
}

/* The float inverse of J at the point x (nominal anchors); 0 when J(x) is
 * singular. A non-finite entry is zeroed (tighten_region's
 * np.where(isfinite(c), c, 0)) or, with `refuse`, fails (_regular's). */
static int inverse_at(const KernelConstants *k, const double x[N], int refuse, double c[N * N])
{
    double p[27], j[N * N];
    fp_offsets(k, x, p);
    fp_jacobian(k, p, j);
    if (!fp_inv9(j, c))
        return 0;
    for (int i = 0; i < N * N; i++)
        if (!isfinite(c[i])) {
            if (refuse)
                return 0;
            c[i] = 0.0;
        }
    return 1;
}

/* [existence.quadratic_krawczyk] With d = x - m and L_e(d) = sum_k c_ek d_k,
 * g(m + d) = g(m) + J(m) d + Q(d) exactly, Q_e(d) = |L_e(d)|^2, for every
 * anchor in its box; so a solution x of the box satisfies
 * x = m - C (g(m) - rhs) + (I - C J(m)) d - C Q(d). C (g(m) - rhs) and
 * C Q(D) by Lemma 3 (fp_c_times_f, fp_matmul_point), |I - C J(m)| |D| by
 * Lemmas 1 and 2, L_e(D) and its square by Lemmas 1 and 2, the sums by
 * Lemma 1. */
int quadratic_krawczyk(const KernelConstants *k, const double rlo[N], const double rhi[N], const double blo[N],
                       const double bhi[N], const double mid[N], const double c[N * N], double klo[N], double khi[N])
{
    double plo[27], phi[27], cflo[N], cfhi[N], jlo[N * N], jhi[N * N], r0[N * N];
    if (!fp_c_times_f(k, rlo, rhi, mid, c, plo, phi, cflo, cfhi))
        return 0;
    fp_jacobian_enclosure(k, plo, phi, jlo, jhi); /* J at the point m, the anchors in their boxes */
    if (!eye_minus_mag(c, jlo, jhi, r0))
        return 0;
    double w[N], dlo[N], dhi[N], qlo[N], qhi[N], cqlo[N], cqhi[N];
    for (int j = 0; j < N; j++) {
        w[j] = rd_max(rd_up(bhi[j] - mid[j]), rd_up(mid[j] - blo[j]));
        dlo[j] = rd_down(blo[j] - mid[j]);
        dhi[j] = rd_up(bhi[j] - mid[j]);
    }
    for (int e = 0; e < N; e++) { /* Q_e(D) = sum_c (sum_k c_ek D_kc)^2, D_kc = d[3 k + c] */
        double slo[3], shi[3];
        for (int cc = 0; cc < 3; cc++) {
            double tlo[3], thi[3], llo, lhi;
            for (int kk = 0; kk < 3; kk++) {
                double a = k->coef[3 * e + kk];
                iv_mul(a, a, dlo[3 * kk + cc], dhi[3 * kk + cc], &tlo[kk], &thi[kk]);
            }
            rd_sum_bounds(tlo, thi, 3, 1, &llo, &lhi);
            iv_sqr(llo, lhi, &slo[cc], &shi[cc]);
        }
        rd_sum_bounds(slo, shi, 3, 1, &qlo[e], &qhi[e]);
    }
    if (!fp_matmul_point(c, qlo, qhi, N, N, 1, cqlo, cqhi))
        return 0;
    for (int i = 0; i < N; i++) {
        double t[N];
        for (int j = 0; j < N; j++)
            t[j] = rd_mul_up(r0[i * N + j], w[j]);
        double lin = rd_upper_bound(t, N, 1);
        klo[i] = rd_down(rd_down(rd_down(mid[i] - cfhi[i]) - cqhi[i]) - lin);
        khi[i] = rd_up(rd_up(rd_up(mid[i] - cflo[i]) - cqlo[i]) + lin);
        if (!(isfinite(klo[i]) && isfinite(khi[i])))
            return 0;
    }
    return 1;
}

int tighten_steps(const KernelConstants *k, const double rlo[N], const double rhi[N], double lo[N], double hi[N],
                  int steps, double seconds)
{
    const double deadline = monotonic_s() + seconds;
    int made = 0;
    for (; made < steps; made++) {
        double w[N], mid[N], c[N * N], klo[N], khi[N];
        int empty = 0, shrank = 0;
        for (int j = 0; j < N; j++)
            empty |= lo[j] > hi[j];
        if (empty || monotonic_s() > deadline)
            break;
        for (int j = 0; j < N; j++) {
            w[j] = hi[j] - lo[j];
            mid[j] = 0.5 * lo[j] + 0.5 * hi[j];
        }
        if (!inverse_at(k, mid, 0, c) || !quadratic_krawczyk(k, rlo, rhi, lo, hi, mid, c, klo, khi))
            break;
        for (int j = 0; j < N; j++) { /* X ∩ Kq(X) keeps every solution of the box */
            lo[j] = rd_max(lo[j], klo[j]);
            hi[j] = rd_min(hi[j], khi[j]);
            shrank |= (w[j] - (hi[j] - lo[j])) > SHRINK * w[j];
        }
        if (!shrank) {
            made++;
            break;
        }
    }
    return made;
}

/* [existence.perron_bound] rho(m) <= max_i (m v)_i / v_i for any v > 0
 * (Collatz-Wielandt), the products and the quotient rounded up (Lemma 1),
 * the sums by Lemma 2. v: the power iteration's estimate, kept > 0. */
static double perron_bound(const double m[N * N])
{
    double v[N], u[N];
    for (int i = 0; i < N; i++)
        v[i] = 1.0;
    for (int it = 0; it < PERRON_ITERS; it++) {
        double top = 0.0;
        for (int i = 0; i < N; i++) {
            double s = 0.0;
            for (int j = 0; j < N; j++)
                s += m[i * N + j] * v[j];
            u[i] = s;
            top = u[i] > top ? u[i] : top;
        }
        if (!(top > 0.0))
            break; /* m v = 0: the bound below is 0 with any v */
        for (int i = 0; i < N; i++)
            v[i] = u[i] / top;
    }
    double vmax = 0.0;
    for (int i = 0; i < N; i++) {
        v[i] = fabs(v[i]) + 1e-3;
        vmax = v[i] > vmax ? v[i] : vmax;
    }
    double r = 0.0;
    for (int i = 0; i < N; i++)
        v[i] /= vmax;
    for (int i = 0; i < N; i++) {
        double t[N];
        for (int j = 0; j < N; j++)
            t[j] = rd_mul_up(m[i * N + j], v[j]);
        r = rd_max(r, rd_div_up(rd_upper_bound(t, N, 1), v[i]));
    }
    return r;
}

/* [regions._regular] rho(|I - C J(box)|) < 1 with C the float inverse of
 * J(mid box): then C A is regular for every A in J(box), every member's. */
static int regular(const KernelConstants *k, const double lo[N], const double hi[N])
{
    double mid[N], c[N * N], plo[27], phi[27], jlo[N * N], jhi[N * N], m[N * N];
    for (int j = 0; j < N; j++)
        mid[j] = iv_mid(lo[j], hi[j]);
    if (!inverse_at(k, mid, 1, c))
        return 0;
    fp_offsets_enclosure(k, lo, hi, plo, phi);
    fp_jacobian_enclosure(k, plo, phi, jlo, jhi);
    return eye_minus_mag(c, jlo, jhi, m) && perron_bound(m) < 1.0;
}

int continuation_proof(const KernelConstants *k, const KernelConstants *point, const double target[N],
                       const double lo[N], const double hi[N])
{
    if (!regular(k, lo, hi))
        return 0;
    double x[N];
    for (int j = 0; j < N; j++)
        x[j] = iv_mid(lo[j], hi[j]);
    if (!newton(point, target, x, NEWTON_ITERS, NEWTON_TOL))
        return 0;
    for (int j = 0; j < N; j++)
        if (!(lo[j] <= x[j] && x[j] <= hi[j]))
            return 0;
    Analysis a;
    if (!fp_analyse(point, target, target, x, 1, &a) || !a.existence)
        return 0;
    for (int j = 0; j < N; j++)
        if (!(lo[j] <= a.elo[j] && a.ehi[j] <= hi[j]))
            return 0;
    return 1;
}
