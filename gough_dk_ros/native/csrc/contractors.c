/*
 * HC4 on batches of boxes: the twin of contractors._hc4 and _hc4_pass,
 * operation for operation, so that both return the same bounds (the
 * cross-check in test_kernel.py compares them exactly). Every bound is
 * one correctly rounded operation and one outward step (Lemma 1 of
 * rounding.h), or an exact one (a product or quotient by -1, 0 or 1, a
 * negation, a min or max).
 *
 * np_max and np_min are numpy's maximum and minimum: a NaN operand gives
 * NaN, so that a NaN (inf - inf on an unbounded box) reaches the final
 * test and empties the box, as in the reference.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "contractors.h"

#include "clock.h"
#include "interval.h"

static inline double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }

/* contractors._hc4_pass on one box: writes the contracted box to nlo, nhi
 * (empty: +inf, -inf). The equations are projected one after the other,
 * each on the box the ones before it narrowed (HC4-revise's order): an
 * equation narrows each of its variables once, so the box is narrowed as
 * each projection comes. */
static void hc4_pass(const Hc4System *s, const double *lo0, const double *hi0, double *nlo, double *nhi)
{
    double lo[9], hi[9];
    int bad = 0;
    for (int v = 0; v < 9; v++) {
        lo[v] = lo0[v];
        hi[v] = hi0[v];
    }
    for (int e = 0; e < s->m; e++) {
        const double *c = s->coef + 3 * e;
        double tl[3][3], th[3][3], sl[3], sh[3], ul[3], uh[3];
        /* t_kc = c_ek x_kc (exact when unit, else Lemma 1) */
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++) {
                double a = 0.0, b = 0.0;
                if (c[k] != 0.0) {
                    double p1 = c[k] * lo[3 * k + j], p2 = c[k] * hi[3 * k + j];
                    a = np_min(p1, p2);
                    b = np_max(p1, p2);
                }
                if (!s->unit) {
                    a = rd_down(a);
                    b = rd_up(b);
                }
                tl[k][j] = a;
                th[k][j] = b;
            }
        /* u_c = sum_k t_kc - a_ec, s_c = u_c^2 (Lemma 1 each) */
        for (int j = 0; j < 3; j++) {
            double l = rd_down(rd_down(rd_down(tl[0][j] + tl[1][j]) + tl[2][j]) - s->ahi[3 * e + j]);
            double h = rd_up(rd_up(rd_up(th[0][j] + th[1][j]) + th[2][j]) - s->alo[3 * e + j]);
            int pos = l >= 0.0, neg = h <= 0.0;
            ul[j] = l;
            uh[j] = h;
            sl[j] = pos ? rd_down(l * l) : (neg ? rd_down(h * h) : 0.0);
            sh[j] = pos ? rd_up(h * h) : (neg ? rd_up(l * l) : rd_up(np_max(l * l, h * h)));
        }
        /* sum_c s_c in rhs_e */
        double totl = np_max(rd_down(rd_down(sl[0] + sl[1]) + sl[2]), s->rlo[e]);
        double toth = np_min(rd_up(rd_up(sh[0] + sh[1]) + sh[2]), s->rhi[e]);
        bad |= totl > toth;
        for (int j = 0; j < 3; j++) {
            int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            /* s_c in tot - (the other two), s_c >= 0 */
            double ol = rd_down(sl[j1] + sl[j2]), oh = rd_up(sh[j1] + sh[j2]);
            double snl = np_max(np_max(rd_down(totl - oh), sl[j]), 0.0);
            double snh = np_min(rd_up(toth - ol), sh[j]);
            bad |= snl > snh;
            /* u_c in +-sqrt(s_c) (sqrt correctly rounded), intersected with u_c */
            double qlo = np_max(rd_down(sqrt(np_max(snl, 0.0))), 0.0);
            double qhi = rd_up(sqrt(np_max(snh, 0.0)));
            double pl = np_max(ul[j], qlo), ph = np_min(uh[j], qhi);
            double nl = np_max(ul[j], -qhi), nh = np_min(uh[j], -qlo);
            int pe = pl > ph, ne = nl > nh;
            bad |= pe & ne;
            double u2l = pe ? nl : (ne ? pl : np_min(pl, nl));
            double u2h = pe ? nh : (ne ? ph : np_max(ph, nh));
            /* t_k in (u + a) - (the other two t) */
            double vl = rd_down(u2l + s->alo[3 * e + j]), vh = rd_up(u2h + s->ahi[3 * e + j]);
            for (int k = 0; k < 3; k++) {
                int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
                double otl = rd_down(tl[k1][j] + tl[k2][j]), oth = rd_up(th[k1][j] + th[k2][j]);
                double tnl = np_max(tl[k][j], rd_down(vl - oth));
                double tnh = np_min(th[k][j], rd_up(vh - otl));
                if (c[k] == 0.0)
                    continue; /* no information on x_kc */
                bad |= tnl > tnh;
                /* x_kc in t_k / c_ek (exact when unit, else Lemma 1) */
                double ql, qh;
                if (s->unit) {
                    double qa = tnl / c[k], qb = tnh / c[k];
                    ql = c[k] > 0.0 ? qa : qb;
                    qh = c[k] > 0.0 ? qb : qa;
                } else if (c[k] > 0.0) {
                    ql = rd_div_down(tnl, c[k]);
                    qh = rd_div_up(tnh, c[k]);
                } else {
                    ql = rd_div_down(tnh, c[k]);
                    qh = rd_div_up(tnl, c[k]);
                }
                int v = 3 * k + j;
                lo[v] = np_max(lo[v], ql);
                hi[v] = np_min(hi[v], qh);
            }
        }
        if (bad)
            break; /* the box is empty: the remaining equations cannot change that */
    }
    int dead = bad;
    for (int v = 0; v < 9; v++) {
        nlo[v] = lo[v];
        nhi[v] = hi[v];
        dead |= nlo[v] > nhi[v] || nlo[v] != nlo[v] || nhi[v] != nhi[v];
    }
    if (dead)
        for (int v = 0; v < 9; v++) {
            nlo[v] = RD_INF;
            nhi[v] = -RD_INF;
        }
}

void hc4(const Hc4System *s, double *lo, double *hi, long n, int passes, double tol, double seconds)
{
    const double deadline = monotonic_s() + seconds;
    for (long i = 0; i < n; i++) {
        double *l = lo + 9 * i, *h = hi + 9 * i;
        if (i && monotonic_s() > deadline)
            break;
        int empty = 0;
        for (int v = 0; v < 9; v++)
            empty |= l[v] > h[v];
        if (empty) {
            for (int v = 0; v < 9; v++) {
                l[v] = RD_INF;
                h[v] = -RD_INF;
            }
            continue;
        }
        for (int k = 0; k < passes; k++) {
            if (k && monotonic_s() > deadline)
                break;
            double nl[9], nh[9];
            hc4_pass(s, l, h, nl, nh);
            int keep = !(nl[0] > nh[0]); /* an empty box is final (all of its bounds are inf) */
            if (keep && tol > 0.0) {
                int shrank = 0;
                for (int v = 0; v < 9; v++) {
                    double w = h[v] - l[v];
                    shrank |= (w - np_max(nh[v] - nl[v], 0.0)) > tol * w;
                }
                keep = shrank;
            }
            for (int v = 0; v < 9; v++) {
                l[v] = nl[v];
                h[v] = nh[v];
            }
            if (!keep)
                break;
        }
    }
}

/* Interval.__mul__ by the point 2.0 or 0.5 (interval._mul_bounds' point
 * path): both products, then one outward step each (Lemma 1). */
static inline void times_point(double a, double lo, double hi, double *olo, double *ohi)
{
    double p1 = a * lo, p2 = a * hi;
    *olo = rd_down(np_min(p1, p2));
    *ohi = rd_up(np_max(p1, p2));
}

/* contractors.shared_contract on one box, the operations of the numpy
 * version on Interval objects one by one (each op of interval.h is Lemma 1,
 * the sum over c Lemma 2). Every row uses the box as it came in; the rows'
 * results are intersected with it. */
static void shared_one(const SharedSystem *s, double *lo, double *hi)
{
    double elo[27], ehi[27], nlo[9], nhi[9];
    for (int i = 0; i < 18; i++) {
        elo[i] = s->alo[i];
        ehi[i] = s->ahi[i];
    }
    for (int i = 0; i < 9; i++) {
        elo[18 + i] = lo[i];
        ehi[18 + i] = hi[i];
        nlo[i] = lo[i];
        nhi[i] = hi[i];
    }
    for (int p = 0; p < s->count; p++) {
        int k = (int)s->rows[3 * p], e = (int)s->rows[3 * p + 1], f = (int)s->rows[3 * p + 2];
        double dlo[3], dhi[3], mlo[3], mhi[3], tlo[3], thi[3], slo, shi;
        for (int c = 0; c < 3; c++) {
            double blo, bhi, ulo, uhi;
            iv_sub(elo[3 * f + c], ehi[3 * f + c], elo[3 * e + c], ehi[3 * e + c], &dlo[c], &dhi[c]); /* D */
            iv_add(elo[3 * f + c], ehi[3 * f + c], elo[3 * e + c], ehi[3 * e + c], &mlo[c], &mhi[c]); /* S */
            times_point(2.0, lo[3 * k + c], hi[3 * k + c], &blo, &bhi);                              /* 2 B_kc */
            iv_sub(blo, bhi, mlo[c], mhi[c], &ulo, &uhi);
            iv_mul(dlo[c], dhi[c], ulo, uhi, &tlo[c], &thi[c]);
        }
        rd_sum_bounds(tlo, thi, 3, 1, &slo, &shi);
        for (int c = 0; c < 3; c++) {
            double olo = rd_down(slo - tlo[c]), ohi = rd_up(shi - thi[c]); /* the other two terms */
            int usable = (dlo[c] > 0.0 || dhi[c] < 0.0) && isfinite(olo) && isfinite(ohi);
            if (!usable)
                continue; /* numpy: no bound (-inf, inf) from this row */
            double qlo, qhi, wlo, whi, xlo, xhi;
            iv_sub(s->rlo[p], s->rhi[p], olo, ohi, &wlo, &whi); /* D_c u_c in r - the others */
            if (!iv_div(wlo, whi, dlo[c], dhi[c], &qlo, &qhi)) /* 0 is not in D_c (usable) */
                continue;
            iv_add(qlo, qhi, mlo[c], mhi[c], &xlo, &xhi);
            times_point(0.5, xlo, xhi, &xlo, &xhi); /* B_kc = (u_c + S_c) / 2 */
            nlo[3 * k + c] = np_max(nlo[3 * k + c], xlo);
            nhi[3 * k + c] = np_min(nhi[3 * k + c], xhi);
        }
    }
    for (int i = 0; i < 9; i++) {
        lo[i] = nlo[i];
        hi[i] = nhi[i];
    }
}

void shared_contract(const SharedSystem *s, double *lo, double *hi, long n)
{
    for (long i = 0; i < n; i++)
        shared_one(s, lo + 9 * i, hi + 9 * i);
}
