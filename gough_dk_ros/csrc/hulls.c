/*
 * hulls._hull_groups, compiled (see hulls.h and the Python docstring for
 * why the result is the finest grouping of the connected components into
 * pairwise disjoint hulls).
 */
#include "hulls.h"

/* Closed boxes [alo, ahi] and [blo, bhi] meet (faces included). */
static int meets(const double *alo, const double *ahi, const double *blo, const double *bhi, int d)
{
    for (int j = 0; j < d; j++)
        if (!(alo[j] <= bhi[j] && blo[j] <= ahi[j]))
            return 0;
    return 1;
}

static void extend(double *glo, double *ghi, const double *lo, const double *hi, int d)
{
    for (int j = 0; j < d; j++) {
        glo[j] = lo[j] < glo[j] ? lo[j] : glo[j];
        ghi[j] = hi[j] > ghi[j] ? hi[j] : ghi[j];
    }
}

/* absorb(k, others): group g merges into k. */
static void absorb(HullWork *w, int d, int64_t k, int64_t g)
{
    extend(w->glo + k * d, w->ghi + k * d, w->glo + g * d, w->ghi + g * d, d);
    w->alive[g] = 0;
    w->parent[g] = k;
}

int64_t hull_groups(const double *lo, const double *hi, int64_t n, int d, int64_t *labels, HullWork *w)
{
    int64_t count = 0;
    for (int64_t i = 0; i < n; i++) {
        const double *l = lo + i * d, *h = hi + i * d;
        int64_t k = -1;
        for (int64_t g = 0; g < count; g++) {
            if (!w->alive[g] || !meets(w->glo + g * d, w->ghi + g * d, l, h, d))
                continue;
            if (k < 0)
                k = g;
            else
                absorb(w, d, k, g); /* g's test was against the box, which absorbing into k leaves alone */
        }
        if (k < 0) { /* a new group */
            k = count++;
            for (int j = 0; j < d; j++) {
                w->glo[k * d + j] = l[j];
                w->ghi[k * d + j] = h[j];
            }
            w->alive[k] = 1;
            w->parent[k] = k;
        } else {
            extend(w->glo + k * d, w->ghi + k * d, l, h, d);
        }
        w->owner[i] = k;
    }
    for (int changed = 1; changed;) { /* merge groups whose hulls meet, until none do */
        changed = 0;
        for (int64_t k = 0; k < count; k++) {
            if (!w->alive[k])
                continue;
            int64_t m = 0; /* every hit against k's hull as it is now, then the merges */
            for (int64_t g = 0; g < count; g++)
                if (g != k && w->alive[g] && meets(w->glo + g * d, w->ghi + g * d, w->glo + k * d, w->ghi + k * d, d))
                    w->hits[m++] = g;
            for (int64_t t = 0; t < m; t++)
                absorb(w, d, k, w->hits[t]);
            changed |= m > 0;
        }
    }
    /* number the groups in order of first appearance (hits reused as the ranks) */
    for (int64_t g = 0; g < count; g++)
        w->hits[g] = -1;
    int64_t groups = 0;
    for (int64_t i = 0; i < n; i++) {
        int64_t r = w->owner[i];
        while (w->parent[r] != r)
            r = w->parent[r];
        if (w->hits[r] < 0)
            w->hits[r] = groups++;
        labels[i] = w->hits[r];
    }
    return groups;
}
