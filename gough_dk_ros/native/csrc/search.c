/*
 * The point search, compiled (search.h): the twin of search.prune with
 * search.PointEnds. Each function names the Python function it mirrors in
 * brackets. Every bound comes from the contractors of contractors.c and the
 * operators of fastpath.c (parts.h), which cite their lemmas; what this file
 * adds is the order of the work and float choices (where to probe, what to
 * split, how large a cube to cut around an unprovable point), none of which
 * a proof depends on.
 *
 * What is proved, and where:
 * - a box is dropped when 2B or Krawczyk empties it (no solution in it), or
 *   when it lies in a known solution's uniqueness region (no other solution
 *   there, Merlet §3.3);
 * - a solution is certified by existence.analyse (Kantorovich, inflation,
 *   Krawczyk) or by K(X) in the interior of X (Krawczyk 1969; Neumaier
 *   1990, Thm. 5.1.8), as in the numpy search;
 * - an unprovable cube around a Newton point is cut from the search and
 *   listed as such, which leaves the search incomplete (never "unique").
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "search.h"

#include <math.h>
#include <string.h>

#include "clock.h"
#include "interval.h"
#include "parts.h"

#define N 9

/* the layout of a known row (search.h) */
enum { K_KIND = 0, K_ELO = 1, K_EHI = 10, K_NREG = 19, K_REG = 20, K_X = 56, K_PROOF = 65 };
#define REG_LO(row, r) ((row) + K_REG + 18 * (r))
#define REG_HI(row, r) ((row) + K_REG + 18 * (r) + 9)

#define NEWTON_PROBE_ITERS 6 /* search._newton_probe's iters */
#define POLISH_ITERS 4       /* newton(..., max_iter=4) after a probe and in _certify_box */
#define NEWTON_TOL 1e-14     /* existence.newton's default tol */
#define TIGHTEN_STEPS 3      /* _certify_box: tighten(..., steps=3) */
#define REGION_CUBE 1.5      /* search._REGION_CUBE */
#define ROUND_S_PER_BOX 2e-5 /* search._ROUND_S_PER_BOX: the least a box of a round is taken to cost */
#define GS_ITERS 6           /* Gauss-Seidel steps on a box, while each shrinks it ... */
#define GS_PROGRESS 0.7      /* ... to at most this share of its width */

typedef struct {
    SearchProblem *p;
    SearchResult *r;
    double deadline;
    long top;       /* boxes on the stack */
    long n_batches; /* and the batches they form */
} Run;

static double *known_row(const Run *u, int i) { return u->p->known + (long)SEARCH_KNOWN * i; }

static double max_width(const double *lo, const double *hi)
{
    double w = hi[0] - lo[0];
    for (int i = 1; i < N; i++)
        w = rd_max(w, hi[i] - lo[i]);
    return w;
}

static double min_width(const double *lo, const double *hi)
{
    double w = hi[0] - lo[0];
    for (int i = 1; i < N; i++)
        w = rd_min(w, hi[i] - lo[i]);
    return w;
}

static int contains(const double *lo, const double *hi, const double *x)
{
    for (int i = 0; i < N; i++)
        if (!(lo[i] <= x[i] && x[i] <= hi[i]))
            return 0;
    return 1;
}

static int subset9(const double *alo, const double *ahi, const double *blo, const double *bhi)
{
    for (int i = 0; i < N; i++)
        if (!(blo[i] <= alo[i] && ahi[i] <= bhi[i]))
            return 0;
    return 1;
}

static int meets(const double *alo, const double *ahi, const double *blo, const double *bhi)
{
    for (int i = 0; i < N; i++)
        if (!(rd_max(alo[i], blo[i]) <= rd_min(ahi[i], bhi[i])))
            return 0;
    return 1;
}

static int is_empty(const double *lo, const double *hi) /* [contractors.box_empty] */
{
    for (int i = 0; i < N; i++)
        if (lo[i] > hi[i])
            return 1;
    return 0;
}

static int late(const Run *u) { return monotonic_s() > u->deadline; }

static double seconds_left(const Run *u)
{
    double s = u->deadline - monotonic_s();
    return s > 0.0 ? s : 0.0;
}

/* ---- the boxes: batches on a stack, as the numpy loop keeps them ------------------------- */

/* A batch of boxes (SEARCH_BOX doubles each) in a buffer of `cap`. */
typedef struct {
    double *b;
    long n, cap;
} Batch;

static double *box_at(const Batch *q, long i) { return q->b + (long)SEARCH_BOX * i; }

static int append(Run *u, Batch *q, const double *lo, const double *hi, double depth, double tried)
{
    if (q->n >= q->cap) {
        u->r->overflow = 1;
        return 0;
    }
    double *b = box_at(q, q->n++);
    memcpy(b, lo, N * sizeof(double));
    memcpy(b + N, hi, N * sizeof(double));
    b[18] = depth;
    b[19] = tried;
    return 1;
}

static void leave_unresolved(Run *u, const double *lo, const double *hi)
{
    SearchProblem *p = u->p;
    if (u->r->unresolved < p->unresolved_capacity) {
        double *d = p->unresolved + 18 * u->r->unresolved;
        memcpy(d, lo, N * sizeof(double));
        memcpy(d + N, hi, N * sizeof(double));
    }
    u->r->unresolved++;
}

/* [PointEnds.give_up] every open box (the batch's and the stack's) is
 * unresolved, and the search timed out. */
static void give_up(Run *u, const Batch *work)
{
    u->r->timed_out = 1;
    for (long i = 0; work != NULL && i < work->n; i++)
        leave_unresolved(u, box_at(work, i), box_at(work, i) + N);
    for (long i = 0; i < u->top; i++) {
        const double *b = u->p->stack + (long)SEARCH_BOX * i;
        leave_unresolved(u, b, b + N);
    }
    u->top = 0;
    u->n_batches = 0;
}

/* Push the boxes of `q` on the stack as one batch. */
static int push_batch(Run *u, const Batch *q)
{
    SearchProblem *p = u->p;
    if (q->n == 0)
        return 1;
    if (u->top + q->n > p->stack_capacity || u->n_batches >= p->batch_capacity) {
        u->r->overflow = 1;
        return 0;
    }
    memcpy(p->stack + (long)SEARCH_BOX * u->top, q->b, (size_t)q->n * SEARCH_BOX * sizeof(double));
    u->top += q->n;
    p->batch_sizes[u->n_batches++] = (double)q->n;
    return 1;
}

/* Pop at most `most` boxes of the top batch into `q` (its first ones, as
 * the numpy loop takes them; the rest stays a batch). */
static void pop_batch(Run *u, Batch *q, long most)
{
    SearchProblem *p = u->p;
    long s = (long)p->batch_sizes[u->n_batches - 1], base = u->top - s, take = s < most ? s : most;
    memcpy(q->b, p->stack + (long)SEARCH_BOX * base, (size_t)take * SEARCH_BOX * sizeof(double));
    q->n = take;
    if (take < s) {
        memmove(p->stack + (long)SEARCH_BOX * base, p->stack + (long)SEARCH_BOX * (base + take),
                (size_t)(s - take) * SEARCH_BOX * sizeof(double));
        p->batch_sizes[u->n_batches - 1] = (double)(s - take);
    } else {
        u->n_batches--;
    }
    u->top -= take;
}

/* ---- the known solutions -------------------------------------------------- */

/* A point in a uniqueness region of a known solution or an unprovable cube. */
static int in_known_region(const Run *u, const double *x)
{
    for (int i = 0; i < u->r->n_known; i++) {
        const double *row = known_row(u, i);
        for (int r = 0; r < (int)row[K_NREG]; r++)
            if (contains(REG_LO(row, r), REG_HI(row, r), x))
                return 1;
    }
    return 0;
}

static double *new_known(Run *u)
{
    if (u->r->n_known >= u->p->known_capacity) {
        u->r->overflow = 1;
        return NULL;
    }
    double *row = known_row(u, u->r->n_known);
    memset(row, 0, SEARCH_KNOWN * sizeof(double));
    return row;
}

/* [search.register] Add the found solution in `f` (a row outside the list)
 * unless it is known; 1 if added, 0 if known, -1 if ambiguous. Unprovable
 * cubes (kind 1) are not solutions and take no part. The numpy list keeps
 * the found solutions before the unproved ones; the order only changes the
 * order of the cuts. */
static int register_found(Run *u, const double *f)
{
    const int nf = (int)f[K_NREG];
    for (int i = 0; i < u->r->n_known; i++) {
        const double *g = known_row(u, i);
        if (g[K_KIND] != 0.0)
            continue;
        for (int r = 0; r < (int)g[K_NREG]; r++)
            if (subset9(f + K_ELO, f + K_EHI, REG_LO(g, r), REG_HI(g, r)))
                return 0;
        for (int r = 0; r < nf; r++)
            if (subset9(g + K_ELO, g + K_EHI, REG_LO(f, r), REG_HI(f, r)))
                return 0;
    }
    for (int i = 0; i < u->r->n_known; i++) {
        const double *g = known_row(u, i);
        if (g[K_KIND] == 0.0 && meets(f + K_ELO, f + K_EHI, g + K_ELO, g + K_EHI))
            return -1;
    }
    double *row = new_known(u);
    if (row == NULL)
        return 0;
    memcpy(row, f, SEARCH_KNOWN * sizeof(double));
    u->r->n_known++;
    return 1;
}

/* [search._cut] Cut, in place, a box that sticks out of a uniqueness region
 * along a single axis to the part outside; 0 when the box lies inside a
 * region (drop it). */
static int cut(const Run *u, double *lo, double *hi)
{
    for (int i = 0; i < u->r->n_known; i++) {
        const double *row = known_row(u, i);
        for (int r = 0; r < (int)row[K_NREG]; r++) {
            const double *rlo = REG_LO(row, r), *rhi = REG_HI(row, r);
            int n_in = 0, ax = 0;
            for (int j = 0; j < N; j++) {
                if (lo[j] >= rlo[j] && hi[j] <= rhi[j])
                    n_in++;
                else
                    ax = j;
            }
            if (n_in == N)
                return 0;
            if (n_in == N - 1) {
                if (lo[ax] >= rlo[ax] && lo[ax] <= rhi[ax] && hi[ax] > rhi[ax])
                    lo[ax] = rhi[ax];
                else if (hi[ax] <= rhi[ax] && hi[ax] >= rlo[ax] && lo[ax] < rlo[ax])
                    hi[ax] = rlo[ax];
            }
        }
    }
    return 1;
}

/* The region of a known with the largest smallest width (numpy's max(...,
 * key=min width): the first of equals), or -1 when it has none. */
static int largest_region(const double *row)
{
    int best = -1;
    double w = -RD_INF;
    for (int r = 0; r < (int)row[K_NREG]; r++) {
        double m = min_width(REG_LO(row, r), REG_HI(row, r));
        if (m > w) {
            w = m;
            best = r;
        }
    }
    return best;
}

/* [search._carve] A box that holds a known solution's point is replaced by
 * the slabs of the box outside that solution's largest uniqueness region:
 * along axis i the parts below and above the region, within the region's
 * range on the axes before i. Their union with the region is the box, and
 * the region holds no other solution. Returns 1 when the box was carved
 * (its slabs appended to `slabs`). */
static int carve(Run *u, Batch *slabs, const double *lo, const double *hi, double depth, double tried)
{
    for (int i = 0; i < u->r->n_known; i++) {
        const double *row = known_row(u, i);
        int r = largest_region(row);
        if (r < 0)
            continue;
        const double *rlo = REG_LO(row, r), *rhi = REG_HI(row, r), *x = row + K_X;
        if (!contains(rlo, rhi, x) || !contains(lo, hi, x))
            continue;
        double blo[N], bhi[N], s[N];
        memcpy(blo, lo, sizeof blo);
        memcpy(bhi, hi, sizeof bhi);
        for (int j = 0; j < N; j++) {
            if (blo[j] < rlo[j]) {
                memcpy(s, bhi, sizeof s);
                s[j] = rlo[j];
                if (!append(u, slabs, blo, s, depth, tried))
                    return 1;
            }
            if (bhi[j] > rhi[j]) {
                memcpy(s, blo, sizeof s);
                s[j] = rhi[j];
                if (!append(u, slabs, s, bhi, depth, tried))
                    return 1;
            }
            blo[j] = rd_max(blo[j], rlo[j]);
            bhi[j] = rd_min(bhi[j], rhi[j]);
        }
        return 1;
    }
    return 0;
}

/* ---- 2B -------------------------------------------------------------------- */

/* [contractors.linear_contract] Each a . x >= b projected on each variable,
 * every row from the same box; empty where a row cannot hold. Lemma 2 for
 * the upper bound of a . x (terms of any sign), Lemma 1 for the rest. */
static void linear_contract(const SearchProblem *p, double *lo, double *hi)
{
    double new_lo[N], new_hi[N];
    for (int j = 0; j < N; j++) {
        new_lo[j] = -RD_INF;
        new_hi[j] = RD_INF;
    }
    int violated = 0;
    for (int m = 0; m < p->n_filters; m++) {
        const double *a = p->filter_a + N * m, b = p->filter_b[m];
        double tlo[N], thi[N], tot_lo, tot_hi;
        for (int j = 0; j < N; j++)
            iv_mul(a[j], a[j], lo[j], hi[j], &tlo[j], &thi[j]);
        rd_sum_bounds(tlo, thi, N, 1, &tot_lo, &tot_hi);
        for (int j = 0; j < N; j++) {
            if (a[j] == 0.0)
                continue;
            double need = rd_down(b - rd_up(tot_hi - thi[j])); /* a_j x_j >= b - (the others' upper bound) */
            if (a[j] > 0.0)
                new_lo[j] = rd_max(new_lo[j], rd_div_down(need, a[j]));
            else
                new_hi[j] = rd_min(new_hi[j], rd_div_up(need, a[j]));
        }
        violated |= tot_hi < b;
    }
    for (int j = 0; j < N; j++) {
        lo[j] = violated ? RD_INF : rd_max(lo[j], new_lo[j]);
        hi[j] = violated ? -RD_INF : rd_min(hi[j], new_hi[j]);
    }
}

/* [contractors.contract] the shared-point equations, HC4 on the equations
 * of `sys` (at most `passes` passes, stopping once no width shrank by
 * `tol`), the linear filters; 0 when the box came out empty. */
static int contract_2b(Run *u, const Hc4System *sys, double *lo, double *hi, int passes, double tol)
{
    const SearchProblem *p = u->p;
    if (p->shared != NULL)
        shared_contract(p->shared, lo, hi, 1);
    hc4(sys, lo, hi, 1, passes, tol, seconds_left(u));
    if (p->n_filters > 0 && !is_empty(lo, hi))
        linear_contract(p, lo, hi);
    return !is_empty(lo, hi);
}

/* [contractors.shave with search._SHAVE_IN_LOOP] 3B: for each variable and
 * each bound, the slice at that bound gets 2B on the system's own nine
 * equations (Formulation.hc4_rhs lists them first; a subset of the
 * equations holds every solution too); an empty slice holds no
 * solution, so the bound moves to the slice's far end (and the next slice
 * there is twice as wide); otherwise the bound moves to the slice's
 * contracted end (every solution in the slice lies inside 2B's result) and
 * the slice halves. Every slice of a round is cut from the same box, and
 * the new bounds are then contracted together by 2B. A bound is final once
 * its slice is narrower than SHAVE_MIN_SLICE of its width; SHAVE_ROUNDS
 * rounds at most, and the deadline is checked each round (every round's
 * box holds every solution of the box it started from). 0 when empty. */
#define SHAVE_MIN_SLICE (1.0 / 16) /* search._SHAVE_IN_LOOP: min_slice_ratio */
#define SHAVE_ROUNDS 8             /* max_rounds */
#define SHAVE_TOL 1e-3             /* contractors.shave's tol */
static int shave_box(Run *u, double *lo, double *hi)
{
    int passes = u->p->hc4_passes;
    const Hc4System *all = u->p->hc4;
    Hc4System nine = *all;
    nine.m = all->m < N ? all->m : N;
    if (!contract_2b(u, all, lo, hi, passes, SHAVE_TOL))
        return 0;
    double width0[N], min_s[N], s_lo[N], s_hi[N];
    for (int v = 0; v < N; v++) {
        double w = hi[v] - lo[v];
        width0[v] = isfinite(w) ? w : 0.0;
        min_s[v] = rd_max(SHAVE_MIN_SLICE * width0[v], 1e-300);
        s_lo[v] = s_hi[v] = 0.25 * width0[v];
    }
    for (int round = 0; round < SHAVE_ROUNDS; round++) {
        if (late(u))
            return 1;
        double new_lo[N], new_hi[N];
        memcpy(new_lo, lo, sizeof new_lo);
        memcpy(new_hi, hi, sizeof new_hi);
        int active = 0;
        for (int v = 0; v < N; v++) {
            if (!(width0[v] > 0.0))
                continue;
            if (s_lo[v] >= min_s[v]) {
                double cut = rd_min(lo[v] + s_lo[v], hi[v]), slo[N], shi[N];
                memcpy(slo, lo, sizeof slo);
                memcpy(shi, hi, sizeof shi);
                shi[v] = cut;
                active = 1;
                if (!contract_2b(u, &nine, slo, shi, passes, SHAVE_TOL)) {
                    new_lo[v] = cut >= hi[v] ? RD_INF : cut;
                    s_lo[v] *= 2.0;
                } else {
                    new_lo[v] = rd_max(lo[v], slo[v]);
                    s_lo[v] *= 0.5;
                }
            }
            if (s_hi[v] >= min_s[v]) {
                double cut = rd_max(hi[v] - s_hi[v], lo[v]), slo[N], shi[N];
                memcpy(slo, lo, sizeof slo);
                memcpy(shi, hi, sizeof shi);
                slo[v] = cut;
                active = 1;
                if (!contract_2b(u, &nine, slo, shi, passes, SHAVE_TOL)) {
                    new_hi[v] = cut <= lo[v] ? -RD_INF : cut;
                    s_hi[v] *= 2.0;
                } else {
                    new_hi[v] = rd_min(hi[v], shi[v]);
                    s_hi[v] *= 0.5;
                }
            }
        }
        if (!active)
            return 1;
        memcpy(lo, new_lo, sizeof new_lo);
        memcpy(hi, new_hi, sizeof new_hi);
        if (is_empty(lo, hi) || !contract_2b(u, all, lo, hi, passes, SHAVE_TOL))
            return 0;
        for (int v = 0; v < N; v++) {
            double w = rd_max(hi[v] - lo[v], min_s[v]);
            s_lo[v] = rd_min(s_lo[v], w);
            s_hi[v] = rd_min(s_hi[v], w);
        }
    }
    return 1;
}

/* [search._filter] 3B on a box wider than shave_width when the settings
 * say 3B, else 2B; 0 when empty. */
static int contract_box(Run *u, double *lo, double *hi)
{
    if (u->p->shave && max_width(lo, hi) > u->p->shave_width)
        return shave_box(u, lo, hi);
    return contract_2b(u, u->p->hc4, lo, hi, u->p->hc4_passes, u->p->hc4_tol);
}

/* Interval Newton by Gauss-Seidel on the preconditioned system (Hansen and
 * Sengupta 1981; Neumaier 1990, §4.3): with m the box's midpoint, C the
 * float inverse of J(m), A = C J(X) and b = -C (g(m) - rhs), every solution
 * x of the box satisfies A' (x - m) = b' for some A' in A and b' in b (mean
 * value theorem per equation, J(X) over the box and the anchor boxes, and
 * C J' in C J(X) for a point C), so row by row
 *     x_i - m_i in (b_i - sum_{j != i} A_ij (x_j - m_j)) / A_ii    (0 not in A_ii),
 * using the rows already narrowed. Lemma 1 for every product, quotient and
 * difference, Lemma 2 for the sums, Lemma 3 for C J(X). Returns 0 when the
 * box comes out empty (no solution in it); a row whose A_ii holds 0 is
 * skipped. No claim of existence is made here. */
static int gauss_seidel(const KernelConstants *k, const double *rlo, const double *rhi, double *lo, double *hi)
{
    double m[N], pt[27], j[N * N], c[N * N], plo[27], phi[27], cflo[N], cfhi[N];
    double elo[27], ehi[27], jlo[N * N], jhi[N * N], alo[N * N], ahi[N * N], dlo[N], dhi[N];
    for (int i = 0; i < N; i++)
        m[i] = iv_mid(lo[i], hi[i]);
    fp_offsets(k, m, pt);
    fp_jacobian(k, pt, j);
    if (!fp_inv9(j, c) || !fp_c_times_f(k, rlo, rhi, m, c, plo, phi, cflo, cfhi))
        return 1;
    fp_offsets_enclosure(k, lo, hi, elo, ehi);
    fp_jacobian_enclosure(k, elo, ehi, jlo, jhi);
    if (!fp_matmul_point(c, jlo, jhi, N, N, N, alo, ahi))
        return 1;
    for (int i = 0; i < N; i++) {
        dlo[i] = rd_down(lo[i] - m[i]);
        dhi[i] = rd_up(hi[i] - m[i]);
    }
    for (int i = 0; i < N; i++) {
        double a_lo = alo[N * i + i], a_hi = ahi[N * i + i];
        if (a_lo <= 0.0 && a_hi >= 0.0)
            continue;
        double tlo[N + 1], thi[N + 1];
        int t = 0;
        tlo[t] = -cfhi[i]; /* b_i = -(C F(m))_i, exact */
        thi[t++] = -cflo[i];
        for (int k = 0; k < N; k++) {
            if (k == i)
                continue;
            double l, h;
            iv_mul(alo[N * i + k], ahi[N * i + k], dlo[k], dhi[k], &l, &h);
            tlo[t] = -h; /* minus the term, exact */
            thi[t++] = -l;
        }
        double slo, shi, ylo, yhi;
        rd_sum_bounds(tlo, thi, t, 1, &slo, &shi);
        if (!iv_div(slo, shi, a_lo, a_hi, &ylo, &yhi))
            continue;
        dlo[i] = rd_max(dlo[i], ylo);
        dhi[i] = rd_min(dhi[i], yhi);
        if (!(dlo[i] <= dhi[i]))
            return 0;
    }
    for (int i = 0; i < N; i++) {
        lo[i] = rd_max(lo[i], rd_down(m[i] + dlo[i]));
        hi[i] = rd_min(hi[i], rd_up(m[i] + dhi[i]));
    }
    return !is_empty(lo, hi);
}

void gauss_seidel_batch(const KernelConstants *k, const double *rlo, const double *rhi, double *lo, double *hi,
                        long n)
{
    for (long i = 0; i < n; i++) {
        double *l = lo + N * i, *h = hi + N * i;
        if (!gauss_seidel(k, rlo, rhi, l, h))
            for (int c = 0; c < N; c++) { /* empty, as existence.gauss_seidel marks it */
                l[c] = RD_INF;
                h[c] = -RD_INF;
            }
    }
}

/* ---- existence ---------------------------------------------------------------- */

/* [search.found_from_analysis] as a known row; 0 when nothing was proved, 1
 * with a region, 2 without one (the existence box not known to lie in the
 * uniqueness cube). */
static int found_from_analysis(const Analysis *a, const double x[N], double *row)
{
    if (!a->existence || a->uniqueness_proof == PROOF_NONE)
        return 0;
    memset(row, 0, SEARCH_KNOWN * sizeof(double));
    memcpy(row + K_ELO, a->elo, sizeof a->elo);
    memcpy(row + K_EHI, a->ehi, sizeof a->ehi);
    memcpy(row + K_X, x, N * sizeof(double));
    row[K_PROOF] = a->existence_proof;
    row[K_PROOF + 1] = a->uniqueness_proof;
    double *clo = REG_LO(row, 0), *chi = REG_HI(row, 0), r = a->uniqueness_radius;
    for (int i = 0; i < N; i++) { /* inside the proved cube */
        clo[i] = rd_up(x[i] - r);
        chi[i] = rd_down(x[i] + r);
    }
    if (!subset9(a->elo, a->ehi, clo, chi))
        return 2;
    row[K_NREG] = 1;
    return 1;
}

/* [search._newton_probe, the unproved branch] the cube cut around a Newton
 * point whose existence cannot be proved: a few times the linearised
 * spread |J^-1| rad F of the solution set (float: only its size). */
static void unprovable_cube(Run *u, const double xp[N], double uniqueness_radius)
{
    const SearchProblem *p = u->p;
    double plo[27], phi[27], pt[27], j[N * N], c[N * N], f_rad[N], spread = 0.0;
    fp_offsets_enclosure(p->k, xp, xp, plo, phi);
    for (int e = 0; e < N; e++) {
        double glo = 0.0, ghi = 0.0;
        for (int i = 0; i < 3; i++) {
            double l, h;
            iv_sqr(plo[3 * e + i], phi[3 * e + i], &l, &h);
            glo += l;
            ghi += h;
        }
        f_rad[e] = 0.5 * (ghi - glo) + 0.5 * (p->rhi[e] - p->rlo[e]);
    }
    fp_offsets(p->k, xp, pt);
    fp_jacobian(p->k, pt, j);
    if (fp_inv9(j, c))
        for (int i = 0; i < N; i++) {
            double s = 0.0;
            for (int e = 0; e < N; e++)
                s += fabs(c[N * i + e]) * f_rad[e];
            spread = s > spread ? s : spread;
        }
    double r = rd_max(uniqueness_radius, 4.0 * spread);
    if (p->uncertain && 0.0 < REGION_CUBE * spread && REGION_CUBE * spread < uniqueness_radius)
        r = REGION_CUBE * spread;
    double *row = new_known(u);
    if (row == NULL)
        return;
    row[K_KIND] = 1.0;
    row[K_NREG] = 1;
    for (int i = 0; i < N; i++) {
        REG_LO(row, 0)[i] = xp[i] - r;
        REG_HI(row, 0)[i] = xp[i] + r;
    }
    memcpy(row + K_X, xp, N * sizeof(double));
    u->r->n_known++;
}

/* [search._newton_probe] Newton from the box's midpoint; a converged point
 * in no known region goes to the existence tests, and joins the known list
 * when certified. */
static void probe(Run *u, const double *lo, const double *hi)
{
    const SearchProblem *p = u->p;
    double x[N];
    unsigned char conv;
    newton_probe(p->k, p->target, lo, hi, 1, NEWTON_PROBE_ITERS, x, &conv, seconds_left(u));
    for (int i = 0; conv && i < N; i++) {
        double pad = hi[i] - lo[i];
        conv = x[i] >= lo[i] - pad && x[i] <= hi[i] + pad;
    }
    if (!conv || late(u))
        return;
    for (int i = 0; i < N; i++) /* np.round(pts, 9): the numpy search starts there */
        x[i] = nearbyint(x[i] * 1e9) / 1e9;
    if (in_known_region(u, x) || !newton(p->k, p->target, x, POLISH_ITERS, NEWTON_TOL))
        return;
    Analysis a;
    if (!fp_analyse(p->k, p->rlo, p->rhi, x, 1, &a))
        return; /* an intermediate the kernel does not handle: nothing proved, the box stays open */
    double f[SEARCH_KNOWN];
    int got = found_from_analysis(&a, x, f);
    if (got == 1) {
        if (register_found(u, f) < 0)
            u->r->ambiguous++;
    } else if (got == 0 && !a.existence && a.uniqueness_radius > 0.0) {
        unprovable_cube(u, x, a.uniqueness_radius);
    }
}

/* [search._certify_box] K(box) = kbox lies inside box: exactly one solution
 * in box. Tighten its enclosure, polish the point, and try to inflate its
 * uniqueness region; the result as a known row in f. */
static void certify_box(Run *u, const double *blo, const double *bhi, const double *klo, const double *khi, double *f)
{
    const SearchProblem *p = u->p;
    double elo[N], ehi[N];
    memcpy(elo, klo, sizeof elo);
    memcpy(ehi, khi, sizeof ehi);
    for (int s = 0; s < TIGHTEN_STEPS; s++) { /* [existence.tighten] */
        double m[N], pt[27], j[N * N], c[N * N], plo[27], phi[27], cflo[N], cfhi[N], nlo[N], nhi[N];
        for (int i = 0; i < N; i++)
            m[i] = iv_mid(elo[i], ehi[i]);
        fp_offsets(p->k, m, pt);
        fp_jacobian(p->k, pt, j);
        if (!fp_inv9(j, c) || !fp_c_times_f(p->k, p->rlo, p->rhi, m, c, plo, phi, cflo, cfhi) ||
            !fp_krawczyk(p->k, elo, ehi, m, c, cflo, cfhi, nlo, nhi))
            break;
        double tlo[N], thi[N];
        memcpy(tlo, elo, sizeof tlo);
        memcpy(thi, ehi, sizeof thi);
        int nonempty = 1;
        for (int i = 0; i < N; i++) {
            tlo[i] = rd_max(tlo[i], nlo[i]);
            thi[i] = rd_min(thi[i], nhi[i]);
            nonempty &= tlo[i] <= thi[i];
        }
        if (!nonempty)
            break; /* cannot happen for a box holding a solution; keep the last enclosure */
        memcpy(elo, tlo, sizeof elo);
        memcpy(ehi, thi, sizeof ehi);
    }
    double x[N];
    for (int i = 0; i < N; i++)
        x[i] = iv_mid(elo[i], ehi[i]);
    double x0[N];
    memcpy(x0, x, sizeof x0);
    if (!(newton(p->k, p->target, x, POLISH_ITERS, NEWTON_TOL) && contains(elo, ehi, x)))
        memcpy(x, x0, sizeof x);
    memset(f, 0, SEARCH_KNOWN * sizeof(double));
    memcpy(REG_LO(f, 0), blo, N * sizeof(double));
    memcpy(REG_HI(f, 0), bhi, N * sizeof(double));
    f[K_NREG] = 1;
    f[K_PROOF] = PROOF_KRAWCZYK;
    f[K_PROOF + 1] = PROOF_KRAWCZYK;
    Analysis a;
    if (fp_analyse(p->k, p->rlo, p->rhi, x, 1, &a) && a.existence && a.uniqueness_radius > 0.0) {
        double r = a.uniqueness_radius, *clo = REG_LO(f, 1), *chi = REG_HI(f, 1);
        for (int i = 0; i < N; i++) {
            clo[i] = rd_up(x[i] - r);
            chi[i] = rd_down(x[i] + r);
        }
        if (subset9(elo, ehi, clo, chi)) {
            f[K_NREG] = 2;
            if (2.0 * r > min_width(blo, bhi))
                f[K_PROOF + 1] = a.uniqueness_proof;
            double tlo[N], thi[N];
            int nonempty = 1;
            for (int i = 0; i < N; i++) {
                tlo[i] = rd_max(elo[i], a.elo[i]);
                thi[i] = rd_min(ehi[i], a.ehi[i]);
                nonempty &= tlo[i] <= thi[i];
            }
            if (nonempty) {
                memcpy(elo, tlo, sizeof elo);
                memcpy(ehi, thi, sizeof ehi);
            }
        }
    }
    memcpy(f + K_ELO, elo, sizeof elo);
    memcpy(f + K_EHI, ehi, sizeof ehi);
    memcpy(f + K_X, x, sizeof x);
}

/* [search._krawczyk_batch] for one box: K(X) at the midpoint with C the
 * float inverse of J(mid) (0 where singular); 1 if it lies in the interior
 * of X. 0 with K(X) = X on a non-finite intermediate. */
static int krawczyk_box(const Run *u, const double *lo, const double *hi, double *klo, double *khi)
{
    const SearchProblem *p = u->p;
    unsigned char unique = 0;
    krawczyk_batch(p->k, p->rlo, p->rhi, lo, hi, 1, klo, khi, &unique, seconds_left(u));
    return unique;
}

/* A small box that holds a known solution's point, and in which Krawczyk
 * proves exactly one solution: that solution is the known one, so nothing
 * else is in the box (1: done; it is registered, which finds it known).
 * Tried before carving such a box, which interval Newton has often shrunk
 * onto the solution. */
static int proved_known(Run *u, double *b)
{
    double *lo = b, *hi = b + N, klo[N], khi[N];
    if (max_width(lo, hi) > u->p->krawczyk_width)
        return 0;
    int holds = 0;
    for (int i = 0; i < u->r->n_known && !holds; i++)
        holds = known_row(u, i)[K_KIND] == 0.0 && contains(lo, hi, known_row(u, i) + K_X);
    if (!holds || !krawczyk_box(u, lo, hi, klo, khi))
        return 0;
    double f[SEARCH_KNOWN];
    certify_box(u, lo, hi, klo, khi, f);
    if (register_found(u, f) < 0)
        u->r->ambiguous++;
    return 1;
}

/* 2B, then interval Newton on a box no wider than gs_width; 0 when empty. */
static int contract(Run *u, double *b)
{
    const SearchProblem *p = u->p;
    /* interval Newton first where it applies: it empties most boxes near a solution
     * for a third of HC4's cost */
    if (max_width(b, b + N) <= p->gs_width && !gauss_seidel(p->k, p->rlo, p->rhi, b, b + N))
        return 0;
    if (!contract_box(u, b, b + N))
        return 0;
    double w = max_width(b, b + N);
    for (int it = 0; it < GS_ITERS && w <= u->p->gs_width; it++) { /* Newton converges fast once it contracts */
        if (!gauss_seidel(p->k, p->rlo, p->rhi, b, b + N))
            return 0;
        double w2 = max_width(b, b + N);
        if (w2 > GS_PROGRESS * w)
            break;
        w = w2;
    }
    return 1;
}

/* Krawczyk on a box no wider than krawczyk_width: K(X) in the interior of
 * X proves one solution (certified and registered: the box is done);
 * otherwise X = X ∩ K(X). Returns 0 when the box is done or empty. */
static int krawczyk_step(Run *u, double *b)
{
    double *lo = b, *hi = b + N, klo[N], khi[N];
    if (max_width(lo, hi) > u->p->krawczyk_width)
        return 1;
    if (krawczyk_box(u, lo, hi, klo, khi)) {
        double f[SEARCH_KNOWN];
        certify_box(u, lo, hi, klo, khi, f);
        if (register_found(u, f) < 0)
            u->r->ambiguous++;
        return 0;
    }
    for (int i = 0; i < N; i++) {
        lo[i] = rd_max(lo[i], klo[i]);
        hi[i] = rd_min(hi[i], khi[i]);
    }
    return !is_empty(lo, hi);
}

/* A box no wider than leaf_width is left unresolved (1). */
static int leaf(Run *u, const double *b)
{
    if (max_width(b, b + N) > u->p->leaf_width)
        return 0;
    leave_unresolved(u, b, b + N);
    return 1;
}

/* ---- the loop ------------------------------------------------------------------ */

/* Keep the boxes of `q` for which keep() is true, in order. */
#define COMPACT(q, i, keep_expr)                                                                                  \
    do {                                                                                                          \
        long w_ = 0;                                                                                              \
        for (long i = 0; i < (q)->n; i++)                                                                         \
            if (keep_expr) {                                                                                      \
                if (w_ != i)                                                                                      \
                    memcpy(box_at(q, w_), box_at(q, i), SEARCH_BOX * sizeof(double));                             \
                w_++;                                                                                             \
            }                                                                                                     \
        (q)->n = w_;                                                                                              \
    } while (0)

/* [search.prune with PointEnds] on batches, depth first, phase by phase
 * as the numpy loop: the filter (the cuts and the carving, then 2B), the
 * probes, Krawczyk on the small boxes, the leaves, the bisection. The
 * deadline is checked between phases and per box (sound either way: an
 * unprocessed box is unresolved). */
void point_search(SearchProblem *p, SearchResult *r)
{
    Run u = {p, r, monotonic_s() + p->seconds, 0, 0};
    memset(r, 0, sizeof *r);
    r->n_known = p->n_known;
    Batch work = {p->work, 0, p->work_capacity}, children = {p->children, 0, p->children_capacity};
    append(&u, &children, p->domain_lo, p->domain_hi, 0.0, RD_INF);
    push_batch(&u, &children);
    double per_box = ROUND_S_PER_BOX;
    while (u.n_batches > 0) {
        /* [search._batch_size] fewer boxes when the time left is shorter than a batch takes */
        double t_round = monotonic_s(), fit = (u.deadline - t_round) / per_box;
        pop_batch(&u, &work, fit < 1.0 ? 1 : (fit < (double)p->batch ? (long)fit : p->batch));
        long popped = work.n;
        if (late(&u) || r->boxes >= p->max_boxes || r->overflow) {
            give_up(&u, &work);
            break;
        }
        r->boxes += work.n;
        /* [PointEnds.filter] the cuts, 2B and interval Newton, then the carving (the
         * slabs join the batch, and are contracted in their turn): contracting first
         * lets a box shrink into a known uniqueness region and be dropped whole */
        if (r->n_known > 0)
            COMPACT(&work, i, cut(&u, box_at(&work, i), box_at(&work, i) + N));
        COMPACT(&work, i, contract(&u, box_at(&work, i)));
        if (r->n_known > 0) {
            children.n = 0;
            COMPACT(&work, i, cut(&u, box_at(&work, i), box_at(&work, i) + N));
            COMPACT(&work, i, !proved_known(&u, box_at(&work, i)));
            COMPACT(&work, i, !carve(&u, &children, box_at(&work, i), box_at(&work, i) + N, box_at(&work, i)[18],
                                     box_at(&work, i)[19]));
            for (long i = 0; i < children.n; i++)
                if (contract(&u, box_at(&children, i)))
                    append(&u, &work, box_at(&children, i), box_at(&children, i) + N, box_at(&children, i)[18],
                           box_at(&children, i)[19]);
        }
        if (late(&u)) {
            give_up(&u, &work);
            break;
        }
        /* [PointEnds.probe] */
        int before = r->n_known;
        for (long i = 0; i < work.n && !late(&u); i++) {
            double *b = box_at(&work, i), w = max_width(b, b + N);
            if (w <= p->newton_width && w * p->newton_ratio <= b[19]) {
                probe(&u, b, b + N);
                b[19] = w;
            }
        }
        if (r->n_known > before)
            COMPACT(&work, i, cut(&u, box_at(&work, i), box_at(&work, i) + N));
        if (late(&u)) {
            give_up(&u, &work);
            break;
        }
        /* Krawczyk on the small boxes: a proof, or X = X ∩ K(X) */
        COMPACT(&work, i, krawczyk_step(&u, box_at(&work, i)));
        /* [PointEnds.leaves] */
        COMPACT(&work, i, !leaf(&u, box_at(&work, i)));
        /* [bisection.bisect] at the midpoint of each box's chosen variable; the
         * halves form the next batch (the left halves, then the right ones) */
        children.n = 0;
        for (int half = 0; half < 2; half++)
            for (long i = 0; i < work.n; i++) {
                double *b = box_at(&work, i), choice, lo[N], hi[N];
                choose_variable(p->k, b, b + N, &b[18], 1, p->smear_rounds, &choice);
                int j = (int)choice;
                double m = 0.5 * b[j] + 0.5 * b[N + j];
                memcpy(lo, b, sizeof lo);
                memcpy(hi, b + N, sizeof hi);
                if (half == 0)
                    hi[j] = m;
                else
                    lo[j] = m;
                append(&u, &children, lo, hi, b[18] + 1, b[19]);
            }
        if (r->overflow || !push_batch(&u, &children)) {
            give_up(&u, &work);
            break;
        }
        /* the measured cost per box of this round, its fixed cost included */
        double cost = (monotonic_s() - t_round) / (double)popped;
        per_box = cost > ROUND_S_PER_BOX ? cost : ROUND_S_PER_BOX;
    }
    if (r->overflow && !r->timed_out)
        give_up(&u, NULL);
}
