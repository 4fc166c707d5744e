/*
 * The small-ball path of certify, compiled: the twin of
 * gough_dk_ros/fastpath.py. Each function below mirrors the Python function
 * of the same name (module in brackets) step by step, and every bound cites
 * the lemma of rounding.h that makes it an enclosure. The float parts
 * (Newton, the approximate inverse C, the pose estimate) only choose where
 * to look: no proof depends on their accuracy.
 *
 * Sums may run in another order than numpy's; Lemmas 2 and 3 hold for any
 * order, so both versions are sound and agree to a few ulps.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "fastpath.h"

#include "clock.h"
#include "interval.h"
#include "parts.h" /* Analysis, and the exports at the end of this file */

#define N 9 /* unknowns and equations (Merlet §4.2.1, eq. 3-5) */

/* -------------------------------------------------------------------------
 * Float linear algebra (estimates only; numpy.linalg's role)
 * ---------------------------------------------------------------------- */

/* Partial pivoting: the row from col on with the largest |a[r][col]|, or
 * -1 when they are all exactly zero (numpy raises LinAlgError). */
static int pivot_row(const double a[N * N], int col)
{
    int p = col;
    double best = fabs(a[col * N + col]);
    for (int r = col + 1; r < N; r++)
        if (fabs(a[r * N + col]) > best) {
            best = fabs(a[r * N + col]);
            p = r;
        }
    return best > 0.0 ? p : -1;
}

static void swap_rows(double *a, int i, int j, int width)
{
    for (int c = 0; c < width; c++) {
        double t = a[i * width + c];
        a[i * width + c] = a[j * width + c];
        a[j * width + c] = t;
    }
}

/* Forward elimination with partial pivoting on a, in place, applied to b
 * too when b is not NULL; *det (when not NULL) gets the determinant, the
 * product of the pivots signed by the row swaps. Returns 0 when a pivot is
 * exactly zero (then *det = 0). */
static int eliminate(double a[N * N], double *b, double *det)
{
    double d = 1.0;
    for (int c = 0; c < N; c++) {
        int p = pivot_row(a, c);
        if (p < 0) {
            if (det)
                *det = 0.0;
            return 0;
        }
        if (p != c) {
            swap_rows(a, c, p, N);
            if (b)
                swap_rows(b, c, p, 1);
            d = -d;
        }
        d *= a[c * N + c];
        for (int r = c + 1; r < N; r++) {
            double f = a[r * N + c] / a[c * N + c];
            if (f == 0.0)
                continue;
            for (int j = c; j < N; j++)
                a[r * N + j] -= f * a[c * N + j];
            if (b)
                b[r] -= f * b[c];
        }
    }
    if (det)
        *det = d;
    return 1;
}

/* Back substitution on the upper triangle that eliminate left in a. */
static void back_substitute(const double a[N * N], double b[N])
{
    for (int r = N - 1; r >= 0; r--) {
        double s = b[r];
        for (int j = r + 1; j < N; j++)
            s -= a[r * N + j] * b[j];
        b[r] = s / a[r * N + r];
    }
}

/* Solve a x = b in place by Gaussian elimination with partial pivoting;
 * returns 0 when a pivot is exactly zero. */
static int solve9(double a[N * N], double b[N])
{
    if (!eliminate(a, b, NULL))
        return 0;
    back_substitute(a, b);
    return 1;
}

/* c = a^-1 by Gauss-Jordan with partial pivoting; 0 when singular. */
static int inv9(const double a_in[N * N], double c[N * N])
{
    double a[N * N];
    memcpy(a, a_in, sizeof a);
    for (int i = 0; i < N * N; i++)
        c[i] = (i % (N + 1)) == 0 ? 1.0 : 0.0;
    for (int col = 0; col < N; col++) {
        int p = pivot_row(a, col);
        if (p < 0)
            return 0;
        if (p != col) {
            swap_rows(a, col, p, N);
            swap_rows(c, col, p, N);
        }
        double d = a[col * N + col];
        for (int j = 0; j < N; j++) {
            a[col * N + j] /= d;
            c[col * N + j] /= d;
        }
        for (int r = 0; r < N; r++) {
            if (r == col)
                continue;
            double f = a[r * N + col];
            if (f == 0.0)
                continue;
            for (int j = 0; j < N; j++) {
                a[r * N + j] -= f * a[col * N + j];
                c[r * N + j] -= f * c[col * N + j];
            }
        }
    }
    for (int i = 0; i < N * N; i++)
        if (!isfinite(c[i]))
            return 0;
    return 1;
}

/* -------------------------------------------------------------------------
 * Float evaluation (Formulation.offsets, .jacobian, existence.newton)
 * ---------------------------------------------------------------------- */

/* [Formulation.offsets] P_e = sum_k c_ek B_rk - a_e, (9, 3). */
static void offsets(const KernelConstants *k, const double x[N], double p[27])
{
    for (int e = 0; e < N; e++)
        for (int c = 0; c < 3; c++) {
            double s = 0.0;
            for (int r = 0; r < 3; r++)
                s += k->coef[e * 3 + r] * x[r * 3 + c];
            p[e * 3 + c] = s - k->anchor[e * 3 + c];
        }
}

/* [Formulation.jacobian] J[e, 3k + c] = 2 c_ek P_ec. */
static void jacobian(const KernelConstants *k, const double p[27], double j[N * N])
{
    for (int e = 0; e < N; e++)
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                j[e * N + 3 * r + c] = 2.0 * k->coef[e * 3 + r] * p[e * 3 + c];
}

/* [Formulation.g] minus the target: |P_e|^2 - target_e. */
static void residual(const double p[27], const double target[N], double r[N])
{
    for (int e = 0; e < N; e++)
        r[e] = (p[e * 3] * p[e * 3] + p[e * 3 + 1] * p[e * 3 + 1] + p[e * 3 + 2] * p[e * 3 + 2]) - target[e];
}

/* [existence.newton] (NEWTON_STALL: existence.NEWTON_STALL) */
#define NEWTON_STALL 1e-9
int newton(const KernelConstants *k, const double target[N], double x[N], int max_iter, double tol)
{
    double amax = 0.0;
    for (int i = 0; i < N; i++)
        amax = rd_max(amax, fabs(x[i]));
    const double scale = 1.0 + amax, lim = tol * scale, stall = NEWTON_STALL * scale;
    double p[27], j[N * N], dx[N], prev = RD_INF;
    for (int it = 0; it < max_iter; it++) {
        offsets(k, x, p);
        jacobian(k, p, j);
        residual(p, target, dx);
        if (!solve9(j, dx))
            return 0;
        double step = 0.0;
        for (int i = 0; i < N; i++) {
            x[i] -= dx[i];
            step = fabs(dx[i]) > step || dx[i] != dx[i] ? fabs(dx[i]) : step;
        }
        if (!(step < RD_INF))
            return 0;
        if (step <= lim || (step <= stall && step > 0.5 * prev))
            return 1;
        prev = step;
    }
    return 0;
}

/* [search._probe_numpy] Newton from the midpoint of each of the n boxes, for
 * `iters` steps, into x (n, 9); conv[b] = 1 when every step had a finite
 * Jacobian with |det| > PROBE_DET and the last moved no coordinate by more
 * than PROBE_STEP. Estimates only: existence.analyse proves or refuses each
 * point it is handed. A box reached after `seconds` gets conv = 0. */
#define PROBE_DET 1e-12
#define PROBE_STEP 1e-10
void newton_probe(const KernelConstants *k, const double target[N], const double *lo, const double *hi, long n,
                  int iters, double *x_out, unsigned char *conv, double seconds)
{
    const double deadline = monotonic_s() + seconds;
    for (long b = 0; b < n; b++) {
        double *x = x_out + N * b, p[27], j[N * N], dx[N];
        for (int i = 0; i < N; i++)
            x[i] = 0.5 * lo[N * b + i] + 0.5 * hi[N * b + i];
        int ok = monotonic_s() <= deadline;
        double step = RD_INF;
        for (int it = 0; it < iters && ok; it++) {
            offsets(k, x, p);
            jacobian(k, p, j);
            double det;
            for (int i = 0; i < N * N; i++)
                ok &= isfinite(j[i]) != 0;
            residual(p, target, dx);
            ok = ok && eliminate(j, dx, &det) && fabs(det) > PROBE_DET;
            if (ok)
                back_substitute(j, dx);
            step = 0.0;
            for (int i = 0; ok && i < N; i++) {
                x[i] -= dx[i];
                step = fabs(dx[i]) > step || dx[i] != dx[i] ? fabs(dx[i]) : step;
            }
        }
        for (int i = 0; ok && i < N; i++)
            ok = isfinite(x[i]) != 0;
        conv[b] = ok && step <= PROBE_STEP;
    }
}

/* -------------------------------------------------------------------------
 * Rigorous enclosures
 * ---------------------------------------------------------------------- */

/* [interval.matmul] a point matrix a (m x n) times an interval matrix
 * [ylo, yhi] (n x p): midpoint-radius form, Lemma 3. Returns 0 when a radius
 * or an entry of a is not finite (the numpy version then takes its exact
 * path; the kernel hands the case back). */
static int matmul_point(const double *a, const double *ylo, const double *yhi, int m, int n, int p, double *lo,
                        double *hi)
{
    double ym[N * N], yr[N * N];
    for (int i = 0; i < n * p; i++) {
        iv_midrad(ylo[i], yhi[i], &ym[i], &yr[i]);
        if (!isfinite(yr[i]))
            return 0;
    }
    for (int i = 0; i < m * n; i++)
        if (!isfinite(a[i]))
            return 0;
    rd_matmul_bounds(a, ym, yr, m, n, p, lo, hi);
    return 1;
}

/* [interval.matmul, general path] [alo, ahi] (m x n) times [blo, bhi]
 * (n x p), both interval matrices: each product by Lemma 1, each sum by
 * Lemma 2. bt: 1 when b is given transposed (p x n). */
static void matmul_general(const double *alo, const double *ahi, const double *blo, const double *bhi, int m, int n,
                           int p, int bt, double *lo, double *hi)
{
    double tl[N], th[N];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < p; j++) {
            for (int r = 0; r < n; r++) {
                int bi = bt ? j * n + r : r * p + j;
                iv_mul(alo[i * n + r], ahi[i * n + r], blo[bi], bhi[bi], &tl[r], &th[r]);
            }
            rd_sum_bounds(tl, th, n, 1, &lo[i * p + j], &hi[i * p + j]);
        }
}

/* [Formulation.rhs] legs [rho_lo, rho_hi]^2 widened by the residual and the
 * offset tolerance, then the distances. Returns the first leg beyond
 * rho_cap, or -1. */
static int rhs(const KernelConstants *k, const double r[6], const double e[6], double lo[N], double hi[N])
{
    for (int i = 0; i < 6; i++) {
        double er = rd_up(e[i] + k->offset_tol[i]);                                            /* Lemma 1 */
        double l = rd_down(rd_down(rd_down(r[i] + k->leg_offsets[i]) - er) - k->residual[i]); /* Lemma 1 */
        double h = rd_up(rd_up(rd_up(r[i] + k->leg_offsets[i]) + er) + k->residual[i]);       /* Lemma 1 */
        if (h > k->rho_cap[i])
            return i;
        iv_sqr(l > 0.0 ? l : 0.0, h, &lo[i], &hi[i]);
    }
    for (int q = 0; q < 3; q++) {
        lo[6 + q] = k->dist2_lo[q];
        hi[6 + q] = k->dist2_hi[q];
    }
    return -1;
}

/* [fastpath.leg_out_of_range] outward-rounded lengths (Lemma 1) against the
 * stroke; the first leg out of range, or -1. */
static int leg_out_of_range(const KernelConstants *k, const double r[6], const double e[6])
{
    for (int i = 0; i < 6; i++) {
        double g_hi = rd_up(r[i] + k->leg_offsets[i]), g_lo = rd_down(r[i] + k->leg_offsets[i]);
        if (rd_up(g_hi + e[i]) < k->leg_min[i] || rd_down(g_lo - e[i]) > k->leg_max[i])
            return i;
    }
    return -1;
}

/* [kinematics.rotation_enclosure] R(q / |q|) exactly: R |q|^2 = M vec(q q^T);
 * the 16 products by Lemma 1, |q|^2 by Lemma 2, the integer combination by
 * Lemma 3, the division by the positive |q|^2 endpoint-wise (Lemma 1). */
static void rotation_enclosure(const KernelConstants *k, const double q[4], double rlo[9], double rhi[9])
{
    double lo[16], hi[16], m[16], r[16], nlo[9], nhi[9], n2lo, n2hi;
    for (int a = 0; a < 4; a++)
        for (int b = 0; b < 4; b++) {
            double p = q[a] * q[b];
            lo[a * 4 + b] = rd_down(p);
            hi[a * 4 + b] = rd_up(p);
        }
    rd_sum_bounds(lo, hi, 4, 5, &n2lo, &n2hi); /* the diagonal: squares */
    for (int i = 0; i < 16; i++) {
        m[i] = 0.5 * lo[i] + 0.5 * hi[i];
        r[i] = rd_max(rd_up(hi[i] - m[i]), rd_up(m[i] - lo[i]));
    }
    rd_matmul_bounds(k->rot_rows, m, r, 9, 16, 1, nlo, nhi);
    for (int i = 0; i < 9; i++) {
        rlo[i] = rd_min(rd_div_down(nlo[i], n2lo), rd_div_down(nlo[i], n2hi));
        rhi[i] = rd_max(rd_div_up(nhi[i], n2lo), rd_div_up(nhi[i], n2hi));
    }
}

/* [Formulation.x_box_of_pose] the box of reference points of every pose
 * within lin m and ang rad of (position, q): a rotation by at most ang moves
 * R b by at most ang |b|. Returns 0 on a non-finite intermediate. */
static int x_box_of_pose(const KernelConstants *k, const double pos[3], const double rlo[9], const double rhi[9],
                         double lin, double ang, double blo[N], double bhi[N])
{ /* [rlo, rhi]: rotation_enclosure of the centre's quaternion */
    double tlo[9], thi[9], clo[9], chi[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            tlo[i * 3 + j] = rlo[j * 3 + i];
            thi[i * 3 + j] = rhi[j * 3 + i];
        }
    if (!matmul_point(k->ref_points, tlo, thi, 3, 3, 3, clo, chi)) /* rows b_k^T R^T, Lemma 3 */
        return 0;
    for (int r = 0; r < 3; r++) {
        double h = rd_up(rd_up(lin + rd_mul_up(ang, k->ref_norms[r])) + k->ref_spread[r]); /* Lemma 1 */
        for (int c = 0; c < 3; c++) {
            double l, u;
            iv_add(clo[r * 3 + c], chi[r * 3 + c], pos[c], pos[c], &l, &u);
            blo[r * 3 + c] = rd_down(l - h);
            bhi[r * 3 + c] = rd_up(u + h);
        }
    }
    return 1;
}

/* [Formulation.offsets_enclosure] P_e over a box: one point-times-interval
 * product in midpoint-radius form (Lemma 3), minus the anchor boxes
 * (Lemma 1). */
static void offsets_enclosure(const KernelConstants *k, const double blo[N], const double bhi[N], double plo[27],
                              double phi[27])
{
    double m[N], r[N];
    for (int i = 0; i < N; i++)
        iv_midrad(blo[i], bhi[i], &m[i], &r[i]);
    rd_matmul_bounds(k->coef, m, r, 9, 3, 3, plo, phi);
    for (int i = 0; i < 27; i++) {
        plo[i] = rd_down(plo[i] - k->anchor_hi[i]);
        phi[i] = rd_up(phi[i] - k->anchor_lo[i]);
    }
}

/* [Formulation.jacobian_of_offsets] J = 2 c_ek P_ec from P's enclosure:
 * one product each (Lemma 1), exactly 0 where c_ek = 0. */
static void jacobian_enclosure(const KernelConstants *k, const double plo[27], const double phi[27], double jlo[N * N],
                               double jhi[N * N])
{
    for (int e = 0; e < N; e++)
        for (int r = 0; r < 3; r++) {
            double t = 2.0 * k->coef[e * 3 + r];
            for (int c = 0; c < 3; c++) {
                int i = e * N + 3 * r + c;
                if (t == 0.0)
                    jlo[i] = jhi[i] = 0.0;
                else
                    iv_mul(t, t, plo[e * 3 + c], phi[e * 3 + c], &jlo[i], &jhi[i]);
            }
        }
}

/* [Interval.sqr().sum(axis=-1)] |P_e|^2 of nine interval 3-vectors (Lemmas 1, 2). */
static void squared_rows(const double plo[27], const double phi[27], double lo[N], double hi[N])
{
    double slo[27], shi[27];
    for (int i = 0; i < 27; i++)
        iv_sqr(plo[i], phi[i], &slo[i], &shi[i]);
    for (int e = 0; e < N; e++)
        rd_sum_bounds(&slo[e * 3], &shi[e * 3], 3, 1, &lo[e], &hi[e]);
}

/* C (g(x) - rhs) at a point x, the shared step of existence.analyse (cf)
 * and existence.krawczyk (cf=None): g by Lemmas 1 and 2, the product by
 * Lemma 3; g(x) - rhs itself into [flo, fhi]. Returns 0 on a non-finite
 * intermediate. */
static int c_times_f_and_f(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N],
                           const double c[N * N], double plo[27], double phi[27], double cflo[N], double cfhi[N],
                           double flo[N], double fhi[N])
{
    offsets_enclosure(k, x, x, plo, phi);
    squared_rows(plo, phi, flo, fhi);
    for (int e = 0; e < N; e++)
        iv_sub(flo[e], fhi[e], rlo[e], rhi[e], &flo[e], &fhi[e]);
    return matmul_point(c, flo, fhi, 9, 9, 1, cflo, cfhi);
}

static int c_times_f(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N],
                     const double c[N * N], double plo[27], double phi[27], double cflo[N], double cfhi[N])
{
    double flo[N], fhi[N];
    return c_times_f_and_f(k, rlo, rhi, x, c, plo, phi, cflo, cfhi, flo, fhi);
}

/* |I - C J| with J the Jacobian of the offsets' enclosure [plo, phi]: C J by
 * Lemma 3, the difference by Lemma 1. Returns 0 on a non-finite intermediate. */
static int identity_gap(const KernelConstants *k, const double c[N * N], const double plo[27], const double phi[27],
                        double mag[N * N])
{
    double jlo[N * N], jhi[N * N], cjlo[N * N], cjhi[N * N];
    jacobian_enclosure(k, plo, phi, jlo, jhi);
    if (!matmul_point(c, jlo, jhi, 9, 9, 9, cjlo, cjhi))
        return 0;
    for (int i = 0; i < N * N; i++) {
        double d = (i % (N + 1)) == 0 ? 1.0 : 0.0, l, h;
        iv_sub(d, d, cjlo[i], cjhi[i], &l, &h);
        mag[i] = iv_mag(l, h);
    }
    return 1;
}

/* [existence.krawczyk] K(X) = m - C F(m) + (I - C J(X))(X - m): every
 * solution in X lies in K(X) (Neumaier 1990, Thm. 5.1.8). Lemma 3 for C J,
 * Lemma 2 for the spread, Lemma 1 for the rest. */
static int krawczyk(const KernelConstants *k, const double blo[N], const double bhi[N], const double mid[N],
                    const double c[N * N], const double cflo[N], const double cfhi[N], double klo[N], double khi[N])
{
    double plo[27], phi[27], rmag[N * N], w[N], t[N];
    offsets_enclosure(k, blo, bhi, plo, phi);
    if (!identity_gap(k, c, plo, phi, rmag))
        return 0;
    for (int j = 0; j < N; j++)
        w[j] = rd_max(rd_up(bhi[j] - mid[j]), rd_up(mid[j] - blo[j]));
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++)
            t[j] = rd_mul_up(rmag[i * N + j], w[j]);
        double spread = rd_upper_bound(t, N, 1);
        klo[i] = rd_down(rd_down(mid[i] - cfhi[i]) - spread);
        khi[i] = rd_up(rd_up(mid[i] - cflo[i]) + spread);
    }
    return 1;
}

static double norm_inf_upper(const double *mag)
{
    double m = 0.0;
    for (int i = 0; i < N; i++)
        m = rd_max(m, rd_upper_bound(&mag[i * N], N, 1));
    return m;
}

/* [existence.kantorovich] Merlet §3.3 with A0 from the Neumann series
 * (||J^-1|| <= ||C|| / (1 - ||I - C J||)), B0 over the whole error box, and
 * L the structure constant (§4.2.2). Returns 1 with (t_star, t_uniq). */
static int kantorovich(const KernelConstants *k, const double c[N * N], const double r0_mag[N * N],
                       const double cflo[N], const double cfhi[N], double *t_star, double *t_uniq)
{
    double delta = norm_inf_upper(r0_mag), ac[N * N], cfm = 0.0;
    if (!(delta < 1.0))
        return 0;
    for (int i = 0; i < N * N; i++)
        ac[i] = fabs(c[i]);
    for (int i = 0; i < N; i++)
        cfm = rd_max(cfm, iv_mag(cflo[i], cfhi[i]));
    double one_m = rd_down(1.0 - delta);                  /* Lemma 1, as every step below */
    double a0 = rd_up(norm_inf_upper(ac) / one_m);
    double b0 = rd_up(cfm / one_m);
    double h = rd_up(rd_up(a0 * b0) * k->lipschitz[0]);
    if (!(h <= 0.5))
        return 0;
    double sq = rd_sqrt_down(rd_down(1.0 - 2.0 * h));
    *t_star = rd_up(2.0 * b0 / rd_down(1.0 + sq));
    *t_uniq = rd_down(rd_down(1.0 + sq) / rd_up(a0 * k->lipschitz[0]));
    return 1;
}

/* [existence.inflation_radius] Merlet §4.2.2, eq. 6-7: the largest eps with
 * C J(x0 +- eps) strictly diagonally dominant, rounded down; 0 if none. */
static double inflation_radius(const KernelConstants *k, const double c[N * N], const double m0lo[N * N],
                               const double m0hi[N * N])
{
    double lo[N * N], hi[N * N], cq[N * N], zeta[3], t[N], eps = RD_INF;
    rd_matmul_bounds(c, k->quad_mid, k->quad_rad, 9, 9, 9, lo, hi); /* Lemma 3 */
    for (int i = 0; i < N * N; i++)
        cq[i] = iv_mag(lo[i], hi[i]);
    for (int i = 0; i < N; i++) {
        for (int r = 0; r < 3; r++)
            zeta[r] = rd_upper_bound(&cq[i * N + 3 * r], 3, 1); /* zeta_ij of eq. 6, Lemma 2 */
        double row = rd_mul_up(3.0, rd_upper_bound(zeta, 3, 1));
        for (int j = 0; j < N; j++)
            t[j] = j == i ? 0.0 : iv_mag(m0lo[i * N + j], m0hi[i * N + j]);
        double off = rd_upper_bound(t, N, 1);
        double num = rd_down(iv_mig(m0lo[i * N + i], m0hi[i * N + i]) - off);
        if (!(num > 0.0))
            return 0.0;
        eps = rd_min(eps, rd_div_down(num, row));
    }
    return eps;
}

static int interior(const double alo[N], const double ahi[N], const double blo[N], const double bhi[N])
{
    for (int i = 0; i < N; i++)
        if (!(blo[i] < alo[i] && ahi[i] < bhi[i]))
            return 0;
    return 1;
}

static int subset(const double alo[N], const double ahi[N], const double blo[N], const double bhi[N])
{
    for (int i = 0; i < N; i++)
        if (!(blo[i] <= alo[i] && ahi[i] <= bhi[i]))
            return 0;
    return 1;
}

/* a <- a ∩ b; returns 0 if some element became empty. */
static int intersect(double alo[N], double ahi[N], const double blo[N], const double bhi[N])
{
    int ok = 1;
    for (int i = 0; i < N; i++) {
        alo[i] = rd_max(alo[i], blo[i]);
        ahi[i] = rd_min(ahi[i], bhi[i]);
        ok &= alo[i] <= ahi[i];
    }
    return ok;
}

/* [existence.analyse] Kantorovich, inflation, then Krawczyk with epsilon
 * inflation when Kantorovich failed, then krawczyk_steps Krawczyk steps on
 * the existence box (existence.tighten for the steps after the first).
 * Returns 0 on an intermediate the kernel does not handle. */
static int analyse(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N],
                   int krawczyk_steps, Analysis *a)
{
    double jx[N * N], c[N * N], p[27], plo[27], phi[27], jlo[N * N], jhi[N * N], m0lo[N * N], m0hi[N * N];
    double cflo[N], cfhi[N], r0[N * N], klo[N], khi[N];
    a->existence = 0;
    a->existence_proof = a->uniqueness_proof = PROOF_NONE;
    a->uniqueness_radius = 0.0;
    a->has_c = 0;
    offsets(k, x, p);
    jacobian(k, p, jx);
    if (!inv9(jx, c))
        return 1; /* no approximate inverse: nothing proved */
    if (!c_times_f_and_f(k, rlo, rhi, x, c, plo, phi, cflo, cfhi, a->f_lo, a->f_hi)) /* P at x, shared by J and F */
        return 0;
    jacobian_enclosure(k, plo, phi, jlo, jhi);
    if (!matmul_point(c, jlo, jhi, 9, 9, 9, m0lo, m0hi)) /* C J(x), Lemma 3 */
        return 0;
    for (int i = 0; i < N * N; i++) {
        double d = (i % (N + 1)) == 0 ? 1.0 : 0.0, l, h;
        iv_sub(d, d, m0lo[i], m0hi[i], &l, &h);
        r0[i] = iv_mag(l, h);
    }
    memcpy(a->c, c, sizeof a->c);
    memcpy(a->r0, r0, sizeof a->r0);
    a->has_c = 1;
    double t_star, t_uniq;
    if (kantorovich(k, c, r0, cflo, cfhi, &t_star, &t_uniq)) {
        for (int i = 0; i < N; i++) {
            a->elo[i] = rd_down(x[i] - t_star);
            a->ehi[i] = rd_up(x[i] + t_star);
        }
        a->existence = 1;
        a->existence_proof = a->uniqueness_proof = PROOF_KANTOROVICH;
        a->uniqueness_radius = t_uniq;
    }
    double eps = inflation_radius(k, c, m0lo, m0hi);
    if (eps > a->uniqueness_radius) {
        a->uniqueness_radius = eps;
        a->uniqueness_proof = PROOF_INFLATION;
    }
    if (!a->existence) {
        /* Krawczyk with epsilon-inflation (Rump): a few growing cubes. */
        double cfm = 0.0, ax = 0.0, blo[N], bhi[N];
        for (int i = 0; i < N; i++) {
            cfm = rd_max(cfm, iv_mag(cflo[i], cfhi[i]));
            ax = rd_max(ax, fabs(x[i]));
        }
        double w = rd_up(2.0 * cfm + 1e-15 * (1.0 + ax));
        for (int t = 0; t < 4; t++) {
            for (int i = 0; i < N; i++) {
                blo[i] = rd_down(x[i] - w);
                bhi[i] = rd_up(x[i] + w);
            }
            if (!krawczyk(k, blo, bhi, x, c, cflo, cfhi, klo, khi))
                return 0;
            if (interior(klo, khi, blo, bhi)) {
                memcpy(a->elo, klo, sizeof klo);
                memcpy(a->ehi, khi, sizeof khi);
                a->existence = 1;
                a->existence_proof = PROOF_KRAWCZYK;
                if (w > a->uniqueness_radius) { /* the cube x +- w holds exactly one solution */
                    a->uniqueness_radius = w;
                    a->uniqueness_proof = PROOF_KRAWCZYK;
                }
                break;
            }
            w = rd_up(4.0 * w);
        }
    }
    if (a->existence && krawczyk_steps > 0) {
        /* First step about x itself, reusing C F(x). */
        if (!krawczyk(k, a->elo, a->ehi, x, c, cflo, cfhi, klo, khi) || !intersect(a->elo, a->ehi, klo, khi))
            return 0;
        for (int s = 1; s < krawczyk_steps; s++) { /* existence.tighten with this C */
            double m[N];
            for (int i = 0; i < N; i++)
                m[i] = iv_mid(a->elo[i], a->ehi[i]);
            if (!c_times_f(k, rlo, rhi, m, c, plo, phi, cflo, cfhi) ||
                !krawczyk(k, a->elo, a->ehi, m, c, cflo, cfhi, klo, khi) || !intersect(a->elo, a->ehi, klo, khi))
                return 0;
        }
    }
    return 1;
}

/* -------------------------------------------------------------------------
 * The result's enclosures
 * ---------------------------------------------------------------------- */

static void cross(const double *alo, const double *ahi, const double *blo, const double *bhi, double *lo, double *hi)
{
    static const int I[3] = {1, 2, 0}, J[3] = {2, 0, 1};
    for (int c = 0; c < 3; c++) {
        double l1, h1, l2, h2;
        iv_mul(alo[I[c]], ahi[I[c]], blo[J[c]], bhi[J[c]], &l1, &h1);
        iv_mul(alo[J[c]], ahi[J[c]], blo[I[c]], bhi[I[c]], &l2, &h2);
        iv_sub(l1, h1, l2, h2, &lo[c], &hi[c]);
    }
}

/* [Interval.norm] then a division by it: u / |u| (returns 0 if |u| holds 0). */
static int unit_vector(const double *lo, const double *hi, double *olo, double *ohi)
{
    double slo[3], shi[3], nlo, nhi;
    for (int c = 0; c < 3; c++)
        iv_sqr(lo[c], hi[c], &slo[c], &shi[c]);
    rd_sum_bounds(slo, shi, 3, 1, &nlo, &nhi);
    nlo = rd_sqrt_down(nlo > 0.0 ? nlo : 0.0);
    nhi = rd_sqrt_up(nhi);
    for (int c = 0; c < 3; c++)
        if (!iv_div(lo[c], hi[c], nlo, nhi, &olo[c], &ohi[c]))
            return 0;
    return 1;
}

/* [formulation._within_unit] v <- v ∩ [-1, 1] (entries of unit vectors and
 * rotation matrices); returns 0 when an entry becomes empty (the numpy
 * reference then widens to [-1, 1]; the kernel hands the case back). */
static int within_unit(double *lo, double *hi, int n)
{
    for (int i = 0; i < n; i++) {
        lo[i] = rd_max(lo[i], -1.0);
        hi[i] = rd_min(hi[i], 1.0);
        if (!(lo[i] <= hi[i]))
            return 0;
    }
    return 1;
}

/* [kinematics.frame_from_points, intervals] columns e1, e2, e3 enclosing the
 * frame of every point triple in the boxes. Returns 0 on a division by an
 * interval holding 0. */
static int frame_from_points(const double *blo, const double *bhi, double flo[9], double fhi[9])
{
    double ulo[3], uhi[3], vlo[3], vhi[3], nlo[3], nhi[3], e1lo[3], e1hi[3], e2lo[3], e2hi[3], e3lo[3], e3hi[3];
    for (int c = 0; c < 3; c++) {
        iv_sub(blo[3 + c], bhi[3 + c], blo[c], bhi[c], &ulo[c], &uhi[c]);
        iv_sub(blo[6 + c], bhi[6 + c], blo[c], bhi[c], &vlo[c], &vhi[c]);
    }
    if (!unit_vector(ulo, uhi, e1lo, e1hi))
        return 0;
    cross(ulo, uhi, vlo, vhi, nlo, nhi);
    if (!unit_vector(nlo, nhi, e3lo, e3hi))
        return 0;
    cross(e3lo, e3hi, e1lo, e1hi, e2lo, e2hi);
    for (int r = 0; r < 3; r++) {
        flo[r * 3] = e1lo[r], fhi[r * 3] = e1hi[r];
        flo[r * 3 + 1] = e2lo[r], fhi[r * 3 + 1] = e2hi[r];
        flo[r * 3 + 2] = e3lo[r], fhi[r * 3 + 2] = e3hi[r];
    }
    return 1;
}

/* [Formulation.pose_enclosure] position (3) and rotation (3, 3) of every
 * pose whose reference points lie in [elo, ehi]: the linear form of
 * formulation._pose_coefficients, products by Lemma 1, sums by Lemma 2.
 * Returns 0 when an intermediate is empty or a division holds 0. */
static int pose_enclosure(const KernelConstants *k, const double elo[N], const double ehi[N], double plo[3],
                          double phi[3], double rlo[9], double rhi[9])
{
    if (k->distance_form[0] != 0.0) {
        /* 3-2-1 by distances: the platform frame is that of B1, B2, B3. */
        memcpy(plo, elo, 3 * sizeof(double));
        memcpy(phi, ehi, 3 * sizeof(double));
        return frame_from_points(elo, ehi, rlo, rhi) && within_unit(rlo, rhi, 9);
    }
    double rowlo[9], rowhi[9], glo[9], ghi[9], g1lo[3], g1hi[3], g2lo[3], g2hi[3], g3lo[3], g3hi[3];
    matmul_general(k->pose_lin_lo, k->pose_lin_hi, elo, ehi, 3, 3, 3, 0, rowlo, rowhi);
    double m1 = iv_mag(k->pose_eta_lo[0], k->pose_eta_hi[0]), m2 = iv_mag(k->pose_eta_lo[1], k->pose_eta_hi[1]);
    for (int c = 0; c < 3; c++) { /* g_m = rows_m + [-1, 1] |eta_m| */
        iv_add(rowlo[c], rowhi[c], rd_down(-m1), rd_up(m1), &g1lo[c], &g1hi[c]);
        iv_add(rowlo[3 + c], rowhi[3 + c], rd_down(-m2), rd_up(m2), &g2lo[c], &g2hi[c]);
    }
    if (!within_unit(g1lo, g1hi, 3) || !within_unit(g2lo, g2hi, 3)) /* unit vectors */
        return 0;
    cross(g1lo, g1hi, g2lo, g2hi, g3lo, g3hi);
    if (!within_unit(g3lo, g3hi, 3))
        return 0;
    for (int r = 0; r < 3; r++) { /* columns g_1, g_2, g_3 */
        glo[r * 3] = g1lo[r], ghi[r * 3] = g1hi[r];
        glo[r * 3 + 1] = g2lo[r], ghi[r * 3 + 1] = g2hi[r];
        glo[r * 3 + 2] = g3lo[r], ghi[r * 3 + 2] = g3hi[r];
    }
    matmul_general(glo, ghi, k->frame_lo, k->frame_hi, 3, 3, 3, 1, rlo, rhi); /* R = G F^T */
    if (!within_unit(rlo, rhi, 9))
        return 0;
    for (int c = 0; c < 3; c++) { /* p = sum_k beta_k B_k + kappa g_3 */
        double l, h;
        iv_mul(k->pose_kappa_lo[0], k->pose_kappa_hi[0], g3lo[c], g3hi[c], &l, &h);
        iv_add(rowlo[6 + c], rowhi[6 + c], l, h, &plo[c], &phi[c]);
    }
    return 1;
}

/* [kinematics.quat_to_matrix] */
static void quat_to_matrix(const double q_in[4], double r[9])
{
    double n = sqrt(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]);
    double x = q_in[0] / n, y = q_in[1] / n, z = q_in[2] / n, w = q_in[3] / n;
    r[0] = 1 - 2 * (y * y + z * z), r[1] = 2 * (x * y - z * w), r[2] = 2 * (x * z + y * w);
    r[3] = 2 * (x * y + z * w), r[4] = 1 - 2 * (x * x + z * z), r[5] = 2 * (y * z - x * w);
    r[6] = 2 * (x * z - y * w), r[7] = 2 * (y * z + x * w), r[8] = 1 - 2 * (x * x + y * y);
}

/* [kinematics.matrix_to_quat] Shepperd's method, w >= 0. */
static void matrix_to_quat(const double r[9], double q[4])
{
    double t = r[0] + r[4] + r[8], d[4] = {t, r[0], r[4], r[8]}, s;
    int k = 0;
    for (int i = 1; i < 4; i++)
        if (d[i] > d[k])
            k = i;
    if (k == 0) {
        s = sqrt(1.0 + t) * 2;
        q[0] = (r[7] - r[5]) / s, q[1] = (r[2] - r[6]) / s, q[2] = (r[3] - r[1]) / s, q[3] = 0.25 * s;
    } else if (k == 1) {
        s = sqrt(1.0 + r[0] - r[4] - r[8]) * 2;
        q[0] = 0.25 * s, q[1] = (r[1] + r[3]) / s, q[2] = (r[2] + r[6]) / s, q[3] = (r[7] - r[5]) / s;
    } else if (k == 2) {
        s = sqrt(1.0 + r[4] - r[0] - r[8]) * 2;
        q[0] = (r[1] + r[3]) / s, q[1] = 0.25 * s, q[2] = (r[5] + r[7]) / s, q[3] = (r[2] - r[6]) / s;
    } else {
        s = sqrt(1.0 + r[8] - r[0] - r[4]) * 2;
        q[0] = (r[2] + r[6]) / s, q[1] = (r[5] + r[7]) / s, q[2] = 0.25 * s, q[3] = (r[3] - r[1]) / s;
    }
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    double sg = q[3] / n < 0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; i++)
        q[i] = sg * (q[i] / n);
}

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* [Formulation.x_to_pose] float pose of B-points (an estimate). */
static void x_to_pose(const KernelConstants *k, const double x[N], double p[3], double q[4])
{
    double u[3], v[3], n[3], e1[3], e2[3], e3[3], f[9], r[9], rq[9];
    for (int c = 0; c < 3; c++) {
        u[c] = x[3 + c] - x[c];
        v[c] = x[6 + c] - x[c];
    }
    double nu = norm3(u);
    for (int c = 0; c < 3; c++)
        e1[c] = u[c] / nu;
    n[0] = u[1] * v[2] - u[2] * v[1], n[1] = u[2] * v[0] - u[0] * v[2], n[2] = u[0] * v[1] - u[1] * v[0];
    double nn = norm3(n);
    for (int c = 0; c < 3; c++)
        e3[c] = n[c] / nn;
    e2[0] = e3[1] * e1[2] - e3[2] * e1[1], e2[1] = e3[2] * e1[0] - e3[0] * e1[2], e2[2] = e3[0] * e1[1] - e3[1] * e1[0];
    for (int i = 0; i < 3; i++)
        f[i * 3] = e1[i], f[i * 3 + 1] = e2[i], f[i * 3 + 2] = e3[i];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[i * 3 + j] = f[i * 3] * k->frame_float[j * 3] + f[i * 3 + 1] * k->frame_float[j * 3 + 1] +
                           f[i * 3 + 2] * k->frame_float[j * 3 + 2];
    matrix_to_quat(r, q);
    quat_to_matrix(q, rq);
    for (int c = 0; c < 3; c++)
        p[c] = x[c] - (rq[c * 3] * k->ref_points[0] + rq[c * 3 + 1] * k->ref_points[1] + rq[c * 3 + 2] * k->ref_points[2]);
}

/* [kinematics.orientation_bound] angle between R(q) and every rotation in
 * [rlo, rhi]: ||R1 - R2||_F = 2 sqrt(2) sin(theta/2) and asin(s) <= s /
 * sqrt(1 - s^2); each step rounded up (Lemmas 1 and 2). */
static double orientation_bound(const double qlo[9], const double qhi[9], const double rlo[9], const double rhi[9])
{ /* [qlo, qhi]: rotation_enclosure(q) */
    double t[9];
    for (int i = 0; i < 9; i++) {
        double l, h;
        iv_sub(qlo[i], qhi[i], rlo[i], rhi[i], &l, &h);
        double m = iv_mag(l, h);
        t[i] = rd_mul_up(m, m);
    }
    double s2 = rd_up(rd_upper_bound(t, 9, 1) / 8.0);
    if (!(s2 < 0.25))
        return PI_DOUBLE;
    double b = rd_up(2.0 * rd_up(sqrt(s2)) / rd_down(sqrt(rd_down(1.0 - s2))));
    return rd_min(b, PI_DOUBLE);
}

#define COS_TERM_FLOOR 0x1p-70 /* kinematics.COS_TERM_FLOOR */

/* [kinematics.cos_enclosure] cos(x) for a double 0 <= x <= pi: the Taylor
 * series in interval arithmetic (Lemma 1) up to the first term below
 * COS_TERM_FLOOR (at most degree 32), plus the Lagrange remainder |x|^(2k+2)
 * / (2k+2)! of the series stopped after term k; no libm accuracy is assumed. */
static void cos_enclosure(double x, double *lo, double *hi)
{
    double x2lo, x2hi, tlo = 1.0, thi = 1.0, slo = 1.0, shi = 1.0, a, b;
    int k = 0;
    iv_sqr(x, x, &x2lo, &x2hi);
    while (k < 16 && !(thi < COS_TERM_FLOOR)) { /* terms (-1)^k x^(2k) / (2k)! */
        k++;
        double d = (double)((2 * k - 1) * (2 * k));
        iv_mul(tlo, thi, x2lo, x2hi, &a, &b);
        iv_div(a, b, d, d, &tlo, &thi);
        if (k % 2)
            iv_sub(slo, shi, tlo, thi, &slo, &shi);
        else
            iv_add(slo, shi, tlo, thi, &slo, &shi);
    }
    double rlo, rhi, d = (double)((2 * k + 1) * (2 * k + 2));
    iv_mul(tlo, thi, x2lo, x2hi, &a, &b);
    iv_div(a, b, d, d, &rlo, &rhi);
    iv_add(slo, shi, -rhi, rhi, lo, hi);
}

/* [fastpath._half_angle_sin2] sin^2(x / 2) = (1 - cos x) / 2, 0 <= x <= pi. */
static void half_angle_sin2(double x, double *lo, double *hi)
{
    double clo, chi;
    cos_enclosure(x, &clo, &chi);
    *lo = rd_down(rd_down(1.0 - chi) / 2.0);
    *hi = rd_up(rd_up(1.0 - clo) / 2.0);
}

/* [fastpath.ball_relation] where the poses of a certified solution (its
 * position bounds [plo, phi], its estimate's quaternion qs and orientation
 * bound ob) lie against the ball of centre (c, qc) and radii lin, ang: the
 * box's farthest and nearest points against lin (Lemmas 1, 2), and the
 * angle theta_c between qc and qs, through ||R_c - R_q||_F^2 / 8 =
 * sin^2(theta_c / 2), against ang - ob and ang + ob (the triangle
 * inequality). BALL_INSIDE, BALL_OUTSIDE or BALL_BOUNDARY. */
static int ball_relation_at(const double plo[3], const double phi[3], const double blo[9], const double bhi[9],
                            double ob, const double c[3], const double alo[9], const double ahi[9], double lin,
                            double ang)
{ /* [blo, bhi], [alo, ahi]: rotation_enclosure of the estimate's and the centre's quaternions */
    double far2[3], near2[3], mig2[9], mag2[9], lo, hi;
    for (int i = 0; i < 3; i++) {
        double l = rd_down(plo[i] - c[i]), h = rd_up(phi[i] - c[i]);
        double M = iv_mag(l, h), m = iv_mig(l, h);
        far2[i] = rd_mul_up(M, M);
        near2[i] = rd_mul_down(m, m);
    }
    double far = rd_upper_bound(far2, 3, 1), near;
    rd_sum_bounds(near2, near2, 3, 1, &near, &hi);
    for (int i = 0; i < 9; i++) {
        double l, h;
        iv_sub(alo[i], ahi[i], blo[i], bhi[i], &l, &h);
        double m = iv_mig(l, h), M = iv_mag(l, h);
        mig2[i] = rd_mul_down(m, m);
        mag2[i] = rd_mul_up(M, M);
    }
    double f2lo;
    rd_sum_bounds(mig2, mig2, 9, 1, &f2lo, &hi);
    double s2lo = rd_down(f2lo / 8.0), s2hi = rd_up(rd_upper_bound(mag2, 9, 1) / 8.0);
    double beyond = rd_up(ang + ob), within = rd_down(ang - ob);
    /* inside first (the tracker's usual case, one cosine); inside and outside exclude each other */
    if (far <= rd_mul_down(lin, lin) && within >= 0.0) {
        half_angle_sin2(within, &lo, &hi);
        if (s2hi <= lo)
            return BALL_INSIDE;
    }
    if (near > rd_mul_up(lin, lin))
        return BALL_OUTSIDE;
    if (beyond < PI_DOUBLE) {
        half_angle_sin2(beyond, &lo, &hi);
        if (s2lo > hi)
            return BALL_OUTSIDE;
    }
    return BALL_BOUNDARY;
}

int ball_relation(const KernelConstants *k, const double plo[3], const double phi[3], const double qs[4], double ob,
                  const double c[3], const double qc[4], double lin, double ang)
{
    double alo[9], ahi[9], blo[9], bhi[9];
    rotation_enclosure(k, qc, alo, ahi);
    rotation_enclosure(k, qs, blo, bhi);
    return ball_relation_at(plo, phi, blo, bhi, ob, c, alo, ahi, lin, ang);
}

/* -------------------------------------------------------------------------
 * [fastpath.certify_fast_path]
 * ---------------------------------------------------------------------- */

/* [Formulation.pose_to_x] */
static void pose_to_x(const KernelConstants *k, const double pos[3], const double q[4], double x[N])
{
    double r[9];
    quat_to_matrix(q, r);
    for (int b = 0; b < 3; b++)
        for (int c = 0; c < 3; c++)
            x[b * 3 + c] = pos[c] + (k->ref_points[b * 3] * r[c * 3] + k->ref_points[b * 3 + 1] * r[c * 3 + 1] +
                                     k->ref_points[b * 3 + 2] * r[c * 3 + 2]);
}

/* [DKSolver._readings, kinematics.make_pose] the checks of certify's inputs
 * and the centre's normalisation (an overflow-free norm, as math.hypot);
 * returns 0 when Python would refuse the inputs. */
static int checked_centre(const KernelConstants *k, const KernelInputs *in, double q[4])
{
    for (int i = 0; i < 6; i++)
        if (!isfinite(in->readings[i]) || !isfinite(in->errors[i]) || !(in->errors[i] >= 0.0) ||
            !(in->readings[i] + k->leg_offsets[i] > 0.0))
            return 0;
    double m = 0.0, s = 0.0;
    for (int i = 0; i < 3; i++)
        if (!isfinite(in->position[i]))
            return 0;
    for (int i = 0; i < 4; i++) {
        if (!isfinite(in->orientation[i]))
            return 0;
        m = rd_max(m, fabs(in->orientation[i]));
    }
    if (m == 0.0)
        return 0;
    for (int i = 0; i < 4; i++)
        s += (in->orientation[i] / m) * (in->orientation[i] / m);
    double n = m * sqrt(s);
    if (!(n >= 1e-6))
        return 0;
    if (in->orientation[3] < 0)
        n = -n;
    for (int i = 0; i < 4; i++)
        q[i] = in->orientation[i] / n;
    return 1;
}

/* [fastpath._cross_matrix] -[u]_x, the matrix of w -> w x u, of an
 * interval 3-vector: each entry +-u_k exactly. */
static void cross_matrix(const double ulo[3], const double uhi[3], double alo[9], double ahi[9])
{
    static const int table[6][4] = {{0, 1, 2, 1}, {0, 2, 1, -1}, {1, 0, 2, -1}, {1, 2, 0, 1}, {2, 0, 1, 1}, {2, 1, 0, -1}};
    for (int i = 0; i < 9; i++)
        alo[i] = ahi[i] = 0.0;
    for (int t = 0; t < 6; t++) {
        int i = table[t][0] * 3 + table[t][1], kk = table[t][2];
        alo[i] = table[t][3] > 0 ? ulo[kk] : -uhi[kk];
        ahi[i] = table[t][3] > 0 ? uhi[kk] : -ulo[kk];
    }
}

/* [fastpath._norm_up] upper bound of the Euclidean norm of n magnitudes (Lemma 2). */
static double norm_up(const double *mag, int n)
{
    double t[N * N];
    for (int i = 0; i < n; i++)
        t[i] = rd_mul_up(mag[i], mag[i]);
    return rd_up(sqrt(rd_upper_bound(t, n, 1)));
}

/* A float left inverse P = (A^T A)^-1 A^T of a float 6 x 3 matrix (any P
 * keeps mean_value_orientation sound: Delta = P A - I is enclosed). 0 when
 * A^T A is singular. */
static int left_inverse(const double a[18], double p[18])
{
    double g[9], inv[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double t = 0.0;
            for (int r = 0; r < 6; r++)
                t += a[r * 3 + i] * a[r * 3 + j];
            g[i * 3 + j] = t;
        }
    inv[0] = g[4] * g[8] - g[5] * g[7];
    inv[1] = g[2] * g[7] - g[1] * g[8];
    inv[2] = g[1] * g[5] - g[2] * g[4];
    inv[3] = g[5] * g[6] - g[3] * g[8];
    inv[4] = g[0] * g[8] - g[2] * g[6];
    inv[5] = g[2] * g[3] - g[0] * g[5];
    inv[6] = g[3] * g[7] - g[4] * g[6];
    inv[7] = g[1] * g[6] - g[0] * g[7];
    inv[8] = g[0] * g[4] - g[1] * g[3];
    double det = g[0] * inv[0] + g[1] * inv[3] + g[2] * inv[6];
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return 0;
    for (int i = 0; i < 3; i++)
        for (int r = 0; r < 6; r++) {
            double t = 0.0;
            for (int j = 0; j < 3; j++)
                t += inv[i * 3 + j] * a[r * 3 + j];
            p[i * 6 + r] = t / det;
        }
    return 1;
}

/* [fastpath._right_point] [alo, ahi] (m x 9) times the point matrix c (9 x
 * 9), as (c^T a^T)^T: the point-times-interval product of Lemma 3. */
static int right_point(const double *alo, const double *ahi, const double c[N * N], int m, double *lo, double *hi)
{
    double ct[N * N], atlo[3 * N], athi[3 * N], rlo[3 * N], rhi[3 * N];
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++)
            ct[i * N + j] = c[j * N + i];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < N; j++) {
            atlo[j * m + i] = alo[i * N + j];
            athi[j * m + i] = ahi[i * N + j];
        }
    if (!matmul_point(ct, atlo, athi, N, N, m, rlo, rhi))
        return 0;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < N; j++) {
            lo[i * N + j] = rlo[j * m + i];
            hi[i * N + j] = rhi[j * m + i];
        }
    return 1;
}

/* [fastpath.mean_value_pose] position enclosure [mlo, mhi] and orientation
 * bound (around R(q)) of every solution in [elo, ehi] for right-hand sides
 * in [rlo, rhi], from the mean-value form x* = x + C s + e, s in [rhs - g(x)
 * - q(X - x), rhs - g(x)] (g is quadratic, q >= 0), |e| <= |I - C J(x)| |x*
 * - x|; the rotation through a = P (u - u~, v - v~) + eps, whose norm is
 * largest at a vertex of the six readings' box; the position p = x_1 - u1~
 * + (x* - x)_1 + u1~ x a - (1 - cos t) n x (n x u1~), a linear function of
 * s on each axis plus small terms (the docstring of the numpy twin gives
 * the argument); [rqlo, rqhi] is rotation_enclosure(q). Returns 0 where it
 * does not apply. Lemmas 1-3 at every step. */
static int mean_value_pose(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N],
                           const double elo[N], const double ehi[N], const double rqlo[9], const double rqhi[9],
                           double prior, const Analysis *at_x, double mlo[3], double mhi[3], double *bound)
{
    double p[27], j[N * N], cbuf[N * N], r0buf[N * N], plo[27], phi[27], glo[N], ghi[N], slo[N], shi[N];
    const double *c = cbuf, *r0 = r0buf;
    if (k->distance_form[0] != 0.0 || !(prior <= 1.0))
        return 0;
    if (at_x != NULL && at_x->has_c) { /* analyse's C and |I - C J(x)| at this x: the same bits */
        c = at_x->c;
        r0 = at_x->r0;
    } else {
        offsets(k, x, p);
        jacobian(k, p, j);
        if (!inv9(j, cbuf))
            return 0;
        at_x = NULL;
    }
    /* s = rhs - g(x) - [0, q(X - x)] */
    double dlo[N], dhi[N], dmid[N], drad[N], qlo[27], qhi[27], quad_lo[N], quad[N];
    for (int i = 0; i < N; i++) {
        dlo[i] = rd_down(elo[i] - x[i]);
        dhi[i] = rd_up(ehi[i] - x[i]);
        iv_midrad(dlo[i], dhi[i], &dmid[i], &drad[i]);
    }
    rd_matmul_bounds(k->coef, dmid, drad, 9, 3, 3, qlo, qhi);
    squared_rows(qlo, qhi, quad_lo, quad);
    if (at_x != NULL) { /* rhs - g(x) is analyse's g(x) - rhs negated: the same bits (Lemma 1 is symmetric) */
        for (int e = 0; e < N; e++) {
            slo[e] = -at_x->f_hi[e];
            shi[e] = -at_x->f_lo[e];
        }
    } else {
        offsets_enclosure(k, x, x, plo, phi);
        squared_rows(plo, phi, glo, ghi);
        for (int e = 0; e < N; e++)
            iv_sub(rlo[e], rhi[e], glo[e], ghi[e], &slo[e], &shi[e]);
    }
    for (int e = 0; e < N; e++)
        slo[e] = rd_down(slo[e] - quad[e]);
    /* |e| <= |I - C J(x)| |x* - x| */
    double emag[N], t[N];
    if (at_x == NULL && !identity_gap(k, c, plo, phi, r0buf))
        return 0;
    for (int i = 0; i < N; i++) {
        for (int jj = 0; jj < N; jj++)
            t[jj] = rd_mul_up(r0[i * N + jj], iv_mag(dlo[jj], dhi[jj]));
        emag[i] = rd_upper_bound(t, N, 1);
    }
    /* the edges u~ = R(q) f_2, v~ = R(q) f_3, u1~ = R(q) b_1, and A: w -> (w x u~, w x v~) */
    double flo[9], fhi[9], uvlo[6], uvhi[6], u1lo[3], u1hi[3], alo[18], ahi[18], amid[18], pinv[18];
    double blo[9], bhi[9]; /* the true reference points: nominal +- their platform tolerance */
    for (int i = 0; i < 9; i++) {
        blo[i] = rd_down(k->ref_points[i] - k->ref_tol[i]);
        bhi[i] = rd_up(k->ref_points[i] + k->ref_tol[i]);
    }
    for (int i = 0; i < 3; i++) {
        iv_sub(blo[3 + i], bhi[3 + i], blo[i], bhi[i], &flo[i], &fhi[i]);
        iv_sub(blo[6 + i], bhi[6 + i], blo[i], bhi[i], &flo[3 + i], &fhi[3 + i]);
    }
    matmul_general(rqlo, rqhi, flo, fhi, 3, 3, 1, 0, uvlo, uvhi);
    matmul_general(rqlo, rqhi, flo + 3, fhi + 3, 3, 3, 1, 0, uvlo + 3, uvhi + 3);
    matmul_general(rqlo, rqhi, blo, bhi, 3, 3, 1, 0, u1lo, u1hi);
    cross_matrix(uvlo, uvhi, alo, ahi);
    cross_matrix(uvlo + 3, uvhi + 3, alo + 9, ahi + 9);
    for (int i = 0; i < 18; i++)
        amid[i] = iv_mid(alo[i], ahi[i]);
    if (!left_inverse(amid, pinv))
        return 0;
    double palo[9], pahi[9], mag[N * N];
    if (!matmul_point(pinv, alo, ahi, 3, 6, 3, palo, pahi))
        return 0;
    for (int i = 0; i < 9; i++) {
        double d = (i % 4) == 0 ? 1.0 : 0.0, l, h;
        iv_sub(palo[i], pahi[i], d, d, &l, &h);
        mag[i] = iv_mag(l, h);
    }
    double dn = norm_up(mag, 9);
    for (int i = 0; i < 18; i++)
        mag[i] = fabs(pinv[i]);
    double pnorm = norm_up(mag, 18);
    for (int i = 0; i < 6; i++)
        mag[i] = iv_mag(uvlo[i], uvhi[i]);
    double kterm = rd_up(pnorm * norm_up(mag, 6));
    if (!(dn < 1.0))
        return 0;
    /* P L (3 x 9), c0 = P (L x - (u~, v~)), M = P L C */
    double edges[54] = {0}, pllo[27], plhi[27], lxlo[6], lxhi[6], c0lo[3], c0hi[3], mmlo[27], mmhi[27];
    for (int i = 0; i < 3; i++) {
        edges[i * 9 + 3 + i] = edges[(3 + i) * 9 + 6 + i] = 1.0;
        edges[i * 9 + i] = edges[(3 + i) * 9 + i] = -1.0;
    }
    if (!matmul_point(pinv, edges, edges, 3, 6, 9, pllo, plhi))
        return 0;
    for (int i = 0; i < 3; i++) {
        iv_sub(x[3 + i], x[3 + i], x[i], x[i], &lxlo[i], &lxhi[i]);
        iv_sub(x[6 + i], x[6 + i], x[i], x[i], &lxlo[3 + i], &lxhi[3 + i]);
    }
    for (int i = 0; i < 6; i++)
        iv_sub(lxlo[i], lxhi[i], uvlo[i], uvhi[i], &lxlo[i], &lxhi[i]);
    if (!matmul_point(pinv, lxlo, lxhi, 3, 6, 1, c0lo, c0hi))
        return 0;
    if (!right_point(pllo, plhi, c, 3, mmlo, mmhi)) /* P L C */
        return 0;
    double pe[3], fixlo[3], fixhi[3], collo[18], colhi[18], sm[N], sr[N];
    for (int i = 0; i < 3; i++) {
        for (int jj = 0; jj < N; jj++)
            t[jj] = rd_mul_up(iv_mag(pllo[i * 9 + jj], plhi[i * 9 + jj]), emag[jj]);
        pe[i] = rd_upper_bound(t, N, 1);
    }
    for (int i = 0; i < N; i++)
        iv_midrad(slo[i], shi[i], &sm[i], &sr[i]);
    for (int i = 0; i < 3; i++) {
        double tl[N], th[N], al, ah, bl, bh;
        for (int jj = 0; jj < 6; jj++)
            iv_mul(mmlo[i * 9 + jj], mmhi[i * 9 + jj], sm[jj], sm[jj], &tl[jj], &th[jj]);
        rd_sum_bounds(tl, th, 6, 1, &al, &ah);
        for (int jj = 6; jj < N; jj++)
            iv_mul(mmlo[i * 9 + jj], mmhi[i * 9 + jj], slo[jj], shi[jj], &tl[jj - 6], &th[jj - 6]);
        rd_sum_bounds(tl, th, 3, 1, &bl, &bh);
        iv_add(c0lo[i], c0hi[i], al, ah, &fixlo[i], &fixhi[i]);
        iv_add(fixlo[i], fixhi[i], bl, bh, &fixlo[i], &fixhi[i]);
        for (int jj = 0; jj < 6; jj++)
            iv_mul(mmlo[i * 9 + jj], mmhi[i * 9 + jj], sr[jj], sr[jj], &collo[i * 6 + jj], &colhi[i * 6 + jj]);
    }
    /* the largest |P (u - u~, v - v~)| over the 64 vertices: at vertex v it is fm + sum_j sign_vj cm_j within
     * rad, the midpoints' float sum of 7 terms within (2n + 2) u of their absolute sum (Lemma 2), one bound
     * for all the vertices */
    double fm[3], cm[18], rad[3], z2 = 0.0;
    for (int i = 0; i < 3; i++) {
        double r[7], ab[7];
        iv_midrad(rd_down(fixlo[i] - pe[i]), rd_up(fixhi[i] + pe[i]), &fm[i], &r[0]);
        ab[0] = fabs(fm[i]);
        for (int jj = 0; jj < 6; jj++) {
            iv_midrad(collo[i * 6 + jj], colhi[i * 6 + jj], &cm[i * 6 + jj], &r[1 + jj]);
            ab[1 + jj] = fabs(cm[i * 6 + jj]);
        }
        rad[i] = rd_up(rd_upper_bound(r, 7, 1) + rd_up(rd_upper_bound(ab, 7, 1) * (16.0 * RD_U)));
    }
    for (int v = 0; v < 64; v++) {
        double sq[3];
        for (int i = 0; i < 3; i++) {
            double y = fm[i];
            for (int jj = 0; jj < 6; jj++)
                y += ((v >> jj) & 1) ? cm[i * 6 + jj] : -cm[i * 6 + jj];
            double a = rd_up(fabs(y) + rad[i]);
            sq[i] = rd_mul_up(a, a);
        }
        z2 = rd_max(z2, rd_upper_bound(sq, 3, 1));
    }
    double z = rd_up(sqrt(z2)), b = prior, sin_t = INFINITY;
    for (int it = 0; it < 3; it++) { /* each bound is a prior for the next */
        double sig = rd_up(rd_up(z + rd_up(kterm * rd_up(b * b / 2.0))) / rd_down(1.0 - dn));
        if (!(sig < 0.5))
            return 0;
        sin_t = rd_min(sin_t, sig);
        b = rd_min(b, rd_up(sig / rd_down(sqrt(rd_down(1.0 - rd_up(sig * sig))))));
    }
    /* the position: (x_1 - u1~) + [u1~]_x c0 + G (C s + e) + [u1~]_x eps - h, G = E_1 + [u1~]_x P L */
    double uxlo[9], uxhi[9], gl[27], gh[27], gclo[27], gchi[27], baselo[3], basehi[3], linlo[3], linhi[3], ucl[3], uch[3];
    cross_matrix(u1lo, u1hi, uxlo, uxhi); /* -[u1~]_x: negate to [u1~]_x */
    for (int i = 0; i < 9; i++) {
        double l = -uxhi[i], h = -uxlo[i];
        uxlo[i] = l;
        uxhi[i] = h;
    }
    matmul_general(uxlo, uxhi, pllo, plhi, 3, 3, 9, 0, gl, gh);
    for (int i = 0; i < 3; i++)
        iv_add(1.0, 1.0, gl[i * 9 + i], gh[i * 9 + i], &gl[i * 9 + i], &gh[i * 9 + i]); /* + E_1 */
    if (!right_point(gl, gh, c, 3, gclo, gchi)) /* G C */
        return 0;
    matmul_general(gclo, gchi, slo, shi, 3, 9, 1, 0, linlo, linhi);
    matmul_general(uxlo, uxhi, c0lo, c0hi, 3, 3, 1, 0, ucl, uch);
    for (int i = 0; i < 3; i++) {
        double l, h;
        iv_sub(x[i], x[i], u1lo[i], u1hi[i], &l, &h);
        iv_add(l, h, ucl[i], uch[i], &baselo[i], &basehi[i]);
        mag[i] = iv_mag(u1lo[i], u1hi[i]);
    }
    double u1n = norm_up(mag, 3), half = rd_up(b * b / 2.0);
    double eps = rd_up(rd_up(dn * sin_t) + rd_up(kterm * half)), tail = rd_up(u1n * rd_up(eps + half));
    for (int i = 0; i < 3; i++) {
        for (int jj = 0; jj < N; jj++)
            t[jj] = rd_mul_up(iv_mag(gl[i * 9 + jj], gh[i * 9 + jj]), emag[jj]);
        double small = rd_up(rd_upper_bound(t, N, 1) + tail), l, h;
        iv_add(baselo[i], basehi[i], linlo[i], linhi[i], &l, &h);
        mlo[i] = rd_down(l - small);
        mhi[i] = rd_up(h + small);
    }
    *bound = rd_min(b, PI_DOUBLE);
    return 1;
}

/* [fastpath.solution_of] The pose estimate at x when it lies in the
 * existence box [elo, ehi], else at the box's midpoint; the position
 * enclosure of every pose in the box, and the orientation bound around the
 * estimate: the smaller of orientation_bound and mean_value_pose's (whose
 * position enclosure is intersected with the box's). at_x: analyse's
 * result at x, whose C the mean-value form reuses when x is the estimate, or
 * NULL. Returns 0 when pose_enclosure hands the case back. */
static int solution_at(const KernelConstants *k, const double elo[N], const double ehi[N], const double x[N],
                       const double rlo[N], const double rhi[N], const Analysis *at_x, double pos[3], double quat[4],
                       double plo[3], double phi[3], double *bound, double rqlo[9], double rqhi[9])
{ /* [rqlo, rqhi]: out, rotation_enclosure(quat) */
    double xs[N], rot_lo[9], rot_hi[9];
    int in_e = 1;
    for (int i = 0; i < N; i++)
        in_e &= elo[i] <= x[i] && x[i] <= ehi[i];
    for (int i = 0; i < N; i++)
        xs[i] = in_e ? x[i] : iv_mid(elo[i], ehi[i]);
    x_to_pose(k, xs, pos, quat);
    if (!pose_enclosure(k, elo, ehi, plo, phi, rot_lo, rot_hi))
        return 0;
    double mlo[3], mhi[3], mv;
    rotation_enclosure(k, quat, rqlo, rqhi); /* R(q), shared by both bounds and the ball test */
    double frobenius = orientation_bound(rqlo, rqhi, rot_lo, rot_hi);
    *bound = frobenius;
    if (mean_value_pose(k, rlo, rhi, xs, elo, ehi, rqlo, rqhi, frobenius, in_e ? at_x : NULL, mlo, mhi, &mv)) {
        *bound = rd_min(frobenius, mv);
        for (int i = 0; i < 3; i++) { /* both enclose every solution: keep their intersection */
            plo[i] = rd_max(plo[i], mlo[i]);
            phi[i] = rd_min(phi[i], mhi[i]);
        }
    }
    return 1;
}

int solution_of(const KernelConstants *k, const double elo[N], const double ehi[N], const double x[N],
                const double rlo[N], const double rhi[N], double pos[3], double quat[4], double plo[3], double phi[3],
                double *bound)
{
    double rqlo[9], rqhi[9];
    return solution_at(k, elo, ehi, x, rlo, rhi, NULL, pos, quat, plo, phi, bound, rqlo, rqhi);
}

int certify_fast_path(const KernelConstants *k, const KernelInputs *in, KernelOutputs *out)
{
    double *rlo = out->rhs_lo, *rhi = out->rhs_hi, target[N], q[4];
    memset(out, 0, sizeof *out);
    if (!checked_centre(k, in, q))
        return KERNEL_INVALID;
    int leg = rhs(k, in->readings, in->errors, rlo, rhi);
    if (leg >= 0) {
        out->leg[0] = leg;
        return KERNEL_RHO_CAP;
    }
    leg = leg_out_of_range(k, in->readings, in->errors);
    if (leg >= 0) {
        out->leg[0] = leg;
        return KERNEL_LEG_RANGE;
    }
    double rclo[9], rchi[9], rqlo[9], rqhi[9]; /* the centre's rotation, then the estimate's */
    rotation_enclosure(k, q, rclo, rchi);
    if (!x_box_of_pose(k, in->position, rclo, rchi, in->linear_radius[0], in->angular_radius[0], out->box_lo, out->box_hi))
        return KERNEL_FALLBACK;
    for (int i = 0; i < N; i++)
        target[i] = iv_mid(rlo[i], rhi[i]);
    pose_to_x(k, in->position, q, out->x);
    if (!newton(k, target, out->x, 12, 1e-14))
        return KERNEL_SEARCH;
    Analysis a;
    if (!analyse(k, rlo, rhi, out->x, (int)k->krawczyk_steps[0], &a))
        return KERNEL_FALLBACK;
    /* [search.found_from_analysis] */
    if (!a.existence || a.uniqueness_proof == PROOF_NONE)
        return KERNEL_SEARCH;
    out->found[0] = 1;
    out->existence_proof[0] = a.existence_proof;
    out->uniqueness_proof[0] = a.uniqueness_proof;
    out->uniqueness_radius[0] = a.uniqueness_radius;
    memcpy(out->existence_lo, a.elo, sizeof a.elo);
    memcpy(out->existence_hi, a.ehi, sizeof a.ehi);
    for (int i = 0; i < N; i++) { /* inside the proved cube */
        out->cube_lo[i] = rd_up(out->x[i] - a.uniqueness_radius);
        out->cube_hi[i] = rd_down(out->x[i] + a.uniqueness_radius);
    }
    if (!subset(a.elo, a.ehi, out->cube_lo, out->cube_hi))
        return KERNEL_SEARCH; /* the existence box is not known to lie in the uniqueness cube */
    out->has_cube[0] = 1;
    /* the uniqueness-region test */
    if (!subset(out->box_lo, out->box_hi, out->cube_lo, out->cube_hi))
        return KERNEL_SEARCH;
    /* the ball's box lies in the uniqueness cube: the existence box holds the ball's only candidate */
    double ilo[N], ihi[N];
    memcpy(ilo, a.elo, sizeof ilo);
    memcpy(ihi, a.ehi, sizeof ihi);
    if (!intersect(ilo, ihi, out->box_lo, out->box_hi))
        return KERNEL_OUTSIDE;
    if (!solution_at(k, a.elo, a.ehi, out->x, rlo, rhi, &a, out->pose_position, out->pose_orientation, out->position_lo,
                     out->position_hi, out->orientation_bound, rqlo, rqhi))
        return KERNEL_FALLBACK;
    int where = ball_relation_at(out->position_lo, out->position_hi, rqlo, rqhi, out->orientation_bound[0],
                                 in->position, rclo, rchi, in->linear_radius[0], in->angular_radius[0]);
    if (where != BALL_INSIDE)
        return where == BALL_OUTSIDE ? KERNEL_OUTSIDE : KERNEL_BOUNDARY;
    return KERNEL_UNIQUE;
}

/* [search._krawczyk_batch] K(X) of n boxes (n, 9) at their midpoints, with C
 * the float inverse of J(mid) (any C keeps K(X) an enclosure; where J(mid)
 * is singular C = 0 and K(X) proves nothing). unique[i] = 1 when K(X) lies
 * in the interior of X: exactly one solution in X (Krawczyk 1969, Neumaier
 * 1990 Thm. 5.1.8; K(X) in int X also implies C and J(X) nonsingular). A box
 * reached after `seconds` (or with a non-finite intermediate) gets K(X) =
 * X and unique = 0. */
void krawczyk_batch(const KernelConstants *k, const double rlo[N], const double rhi[N], const double *lo,
                    const double *hi, long n, double *klo, double *khi, unsigned char *unique, double seconds)
{
    const double deadline = monotonic_s() + seconds;
    for (long b = 0; b < n; b++) {
        const double *bl = lo + N * b, *bh = hi + N * b;
        double *kl = klo + N * b, *kh = khi + N * b;
        double mid[N], p[27], j[N * N], c[N * N], plo[27], phi[27], cflo[N], cfhi[N];
        int ok = monotonic_s() <= deadline;
        if (ok) {
            for (int i = 0; i < N; i++)
                mid[i] = iv_mid(bl[i], bh[i]);
            offsets(k, mid, p);
            jacobian(k, p, j);
            if (!inv9(j, c))
                for (int i = 0; i < N * N; i++)
                    c[i] = 0.0;
            ok = c_times_f(k, rlo, rhi, mid, c, plo, phi, cflo, cfhi) && krawczyk(k, bl, bh, mid, c, cflo, cfhi, kl, kh);
        }
        if (!ok)
            for (int i = 0; i < N; i++) {
                kl[i] = bl[i];
                kh[i] = bh[i];
            }
        unique[b] = ok && interior(kl, kh, bl, bh);
    }
}

/* [bisection.choose_variable] the variable to split in each of n boxes:
 * the largest smear max_e |J_ej(X)| w_j (Kearfott and Manuel 1990; Merlet
 * §3.4), or the widest variable every rounds-th split (depth % rounds ==
 * rounds - 1) or when the smear's choice is under 1e-3 of the largest
 * width. Float choices only: no bound depends on them. */
void choose_variable(const KernelConstants *k, const double *lo, const double *hi, const double *depth, long n,
                     int rounds, double *choice)
{
    for (long b = 0; b < n; b++) {
        const double *bl = lo + N * b, *bh = hi + N * b;
        double plo[27], phi[27], jlo[N * N], jhi[N * N], w[N];
        offsets_enclosure(k, bl, bh, plo, phi);
        jacobian_enclosure(k, plo, phi, jlo, jhi);
        int best = 0, widest = 0;
        double best_s = -1.0;
        for (int j = 0; j < N; j++) {
            w[j] = bh[j] - bl[j];
            double m = 0.0;
            for (int e = 0; e < N; e++)
                m = rd_max(m, iv_mag(jlo[e * N + j], jhi[e * N + j]));
            double smear = m * w[j];
            if (smear > best_s || (smear != smear && best_s == best_s)) { /* numpy.argmax: the first maximum, NaN first */
                best_s = smear;
                best = j;
            }
            if (w[j] > w[widest])
                widest = j;
        }
        long d = (long)depth[b];
        int use_widest = d % rounds == rounds - 1 || w[best] <= 1e-3 * w[widest];
        choice[b] = use_widest ? widest : best;
    }
}

/* -------------------------------------------------------------------------
 * Exports for search.c (parts.h): the functions above, by name
 * ---------------------------------------------------------------------- */

int fp_analyse(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N], int krawczyk_steps,
               Analysis *a)
{
    return analyse(k, rlo, rhi, x, krawczyk_steps, a);
}

int fp_c_times_f(const KernelConstants *k, const double rlo[N], const double rhi[N], const double x[N], const double c[N * N],
                 double plo[27], double phi[27], double cflo[N], double cfhi[N])
{
    return c_times_f(k, rlo, rhi, x, c, plo, phi, cflo, cfhi);
}

int fp_krawczyk(const KernelConstants *k, const double blo[N], const double bhi[N], const double mid[N], const double c[N * N],
                const double cflo[N], const double cfhi[N], double klo[N], double khi[N])
{
    return krawczyk(k, blo, bhi, mid, c, cflo, cfhi, klo, khi);
}

void fp_offsets(const KernelConstants *k, const double x[N], double p[27]) { offsets(k, x, p); }
void fp_jacobian(const KernelConstants *k, const double p[27], double j[N * N]) { jacobian(k, p, j); }
int fp_inv9(const double a[N * N], double c[N * N]) { return inv9(a, c); }

void fp_rotation_enclosure(const KernelConstants *k, const double q[4], double rlo[9], double rhi[9])
{
    rotation_enclosure(k, q, rlo, rhi);
}

void fp_offsets_enclosure(const KernelConstants *k, const double blo[N], const double bhi[N], double plo[27], double phi[27])
{
    offsets_enclosure(k, blo, bhi, plo, phi);
}

void fp_jacobian_enclosure(const KernelConstants *k, const double plo[27], const double phi[27], double jlo[N * N],
                           double jhi[N * N])
{
    jacobian_enclosure(k, plo, phi, jlo, jhi);
}

int fp_matmul_point(const double *a, const double *ylo, const double *yhi, int m, int n, int p, double *lo, double *hi)
{
    return matmul_point(a, ylo, yhi, m, n, p, lo, hi);
}
