/*
 * Regions from the leaves of a search: the twin of gough_dk_ros/hulls.py
 * (_hull_groups). The grouping is unique (the finest one into pairwise
 * disjoint hulls), so both find the same groups and number them alike,
 * in order of first appearance; the C finds them in O(n log n + pairs)
 * (a sweep and union-find), the reference box by box. Comparisons and
 * min/max only: no rounding.
 */
#ifndef GOUGH_DK_HULLS_H
#define GOUGH_DK_HULLS_H

#include <stdint.h>

/* Workspace of hull_groups for n boxes in d dimensions. */
typedef struct {
    double *glo, *ghi;  /* (n, d) group hulls */
    int64_t *parent, *owner, *hits, *live, *ids; /* (n,) each (hulls.c says what for) */
} HullWork;

/* Group n boxes (n, d) as hulls._hull_groups does; labels (n,) get each
 * box's group, numbered in order of first appearance. Returns the number
 * of groups. */
int64_t hull_groups(const double *lo, const double *hi, int64_t n, int d, int64_t *labels, HullWork *w);

#endif
