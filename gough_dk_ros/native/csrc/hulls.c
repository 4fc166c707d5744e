/*
 * hulls._hull_groups, compiled, by another route to the same result (see
 * hulls.h and the Python docstring for why the result is the finest
 * grouping of the connected components into pairwise disjoint hulls).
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

/* Union-find over the boxes, with path halving. */
static int64_t find(int64_t *up, int64_t i)
{
    while (up[i] != i) {
        up[i] = up[up[i]];
        i = up[i];
    }
    return i;
}

static void join(int64_t *up, int64_t a, int64_t b)
{
    a = find(up, a);
    b = find(up, b);
    if (a != b)
        up[a < b ? b : a] = a < b ? a : b; /* the smaller index stays the root */
}

/* Heap sort of the indices by lo[.][0] (no recursion, no allocation). */
static void sift(const double *lo, int d, int64_t *idx, int64_t root, int64_t end)
{
    for (int64_t child; (child = 2 * root + 1) <= end; root = child) {
        if (child + 1 <= end && lo[idx[child] * d] < lo[idx[child + 1] * d])
            child++;
        if (!(lo[idx[root] * d] < lo[idx[child] * d]))
            return;
        int64_t t = idx[root];
        idx[root] = idx[child];
        idx[child] = t;
    }
}

static void sort_by_low(const double *lo, int d, int64_t *idx, int64_t n)
{
    for (int64_t start = n / 2 - 1; start >= 0; start--)
        sift(lo, d, idx, start, n - 1);
    for (int64_t end = n - 1; end > 0; end--) {
        int64_t t = idx[0];
        idx[0] = idx[end];
        idx[end] = t;
        sift(lo, d, idx, 0, end - 1);
    }
}

/* The sweep's axis: where the boxes are most spread against their widths
 * (the leaves of a region search share some coordinates). */
static int sweep_axis(const double *lo, const double *hi, int64_t n, int d)
{
    int axis = 0;
    double best = -1.0;
    for (int j = 0; j < d; j++) {
        double mn = lo[j], mx = hi[j], w = 0.0;
        for (int64_t i = 0; i < n; i++) {
            mn = lo[i * d + j] < mn ? lo[i * d + j] : mn;
            mx = hi[i * d + j] > mx ? hi[i * d + j] : mx;
            w += hi[i * d + j] - lo[i * d + j];
        }
        double spread = (mx - mn) / (w / (double)n + 1e-300);
        if (spread > best) {
            best = spread;
            axis = j;
        }
    }
    return axis;
}

/* Join, in the union-find up (n,), every two of the n boxes that meet: a
 * sweep along one axis (boxes sorted by their low end there; a box meets
 * only earlier boxes whose high end reaches it), or every pair when a NaN
 * on that axis would break the order. Returns the number of joins that
 * merged two sets. */
static int64_t join_meeting(const double *lo, const double *hi, int64_t n, int d, int64_t *up, int64_t *order,
                            int64_t *active)
{
    int axis = sweep_axis(lo, hi, n, d), sweep = 1;
    for (int64_t i = 0; i < n; i++) {
        order[i] = i;
        sweep &= lo[i * d + axis] == lo[i * d + axis] && hi[i * d + axis] == hi[i * d + axis];
    }
    if (sweep)
        sort_by_low(lo + axis, d, order, n);
    int64_t nact = 0, merged = 0;
    for (int64_t t = 0; t < n; t++) {
        int64_t i = order[t], kept = 0;
        for (int64_t u = 0; u < nact; u++) {
            int64_t j = active[u];
            if (sweep && hi[j * d + axis] < lo[i * d + axis])
                continue; /* ends before every later box starts: leaves the sweep */
            active[kept++] = j;
            if (meets(lo + j * d, hi + j * d, lo + i * d, hi + i * d, d) && find(up, i) != find(up, j)) {
                join(up, i, j);
                merged++;
            }
        }
        nact = kept;
        active[nact++] = i;
    }
    return merged;
}

int64_t hull_groups(const double *lo, const double *hi, int64_t n, int d, int64_t *labels, HullWork *w)
{
    /* The finest grouping of the connected components into pairwise disjoint
     * hulls is unique (hulls.py), so it is computed here another way than the
     * reference, with the same result: the boxes that meet are joined
     * (join_meeting), then the hulls of the groups that meet, until none do.
     * Buffers: parent (the boxes' union-find), ids (a group's root box),
     * hits (the groups' union-find, then the ranks), owner and live (the
     * sweep's order and active list), glo and ghi (the groups' hulls). */
    int64_t *up = w->parent;
    for (int64_t i = 0; i < n; i++)
        up[i] = i;
    join_meeting(lo, hi, n, d, up, w->owner, w->live);
    for (;;) {
        int64_t g = 0; /* the groups: their root boxes and hulls, compact */
        for (int64_t i = 0; i < n; i++)
            if (find(up, i) == i) {
                w->hits[i] = g; /* the root's group index, for a moment */
                w->ids[g] = i;
                for (int j = 0; j < d; j++) {
                    w->glo[g * d + j] = lo[i * d + j];
                    w->ghi[g * d + j] = hi[i * d + j];
                }
                g++;
            }
        for (int64_t i = 0; i < n; i++) {
            int64_t r = find(up, i);
            if (r != i)
                extend(w->glo + w->hits[r] * d, w->ghi + w->hits[r] * d, lo + i * d, hi + i * d, d);
        }
        int64_t *gup = w->hits; /* the groups' union-find (the ranks are rebuilt below) */
        for (int64_t k = 0; k < g; k++)
            gup[k] = k;
        if (join_meeting(w->glo, w->ghi, g, d, gup, w->owner, w->live) == 0)
            break;
        for (int64_t k = 0; k < g; k++) /* merge the boxes' sets as their groups merged */
            join(up, w->ids[k], w->ids[find(gup, k)]);
    }
    /* number the groups in order of first appearance (hits reused as the ranks) */
    for (int64_t g = 0; g < n; g++)
        w->hits[g] = -1;
    int64_t groups = 0;
    for (int64_t i = 0; i < n; i++) {
        int64_t r = find(up, i);
        if (w->hits[r] < 0)
            w->hits[r] = groups++;
        labels[i] = w->hits[r];
    }
    return groups;
}
