/*
 * The point search of certify and solve_all, compiled: the twin of
 * search.prune with search.PointEnds (gough_dk_ros/search.py), one call for
 * a whole search. Boxes are taken in batches, depth first, as the numpy
 * loop takes them, and each batch goes through the same phases: the cuts and the
 * carving by the known solutions' uniqueness regions, 2B (the shared-point
 * equations, HC4, the linear filters) or 3B on top, the Newton probes and their
 * existence tests, Krawczyk (exclusion, contraction, proof), the leaves,
 * and smear bisection. Python allocates every buffer; nothing is allocated
 * here.
 */
#ifndef GOUGH_DK_SEARCH_H
#define GOUGH_DK_SEARCH_H

#include "contractors.h"
#include "fastpath.h"

/* One box on the stack: lo[9], hi[9], depth, tried (the width at its last
 * Newton probe). */
#define SEARCH_BOX 20

/* Known solutions (search.Found, kind 0) and unprovable regions
 * (search.Unproved, kind 1), in the order the numpy search lists them
 * (found, then unproved): for each, the existence box, up to two uniqueness
 * regions, the point, the proofs. Stored as doubles, SEARCH_KNOWN a row. */
#define SEARCH_REGIONS 2
#define SEARCH_KNOWN (1 + 18 + 1 + 18 * SEARCH_REGIONS + 9 + 2)
/* row layout: kind, existence lo[9] hi[9], n_regions, regions (lo[9] hi[9]) x 2, x[9], existence and uniqueness proof */

typedef struct {
    /* the problem */
    const KernelConstants *k;
    const Hc4System *hc4;
    const SharedSystem *shared; /* NULL when the formulation has no shared-point pairs */
    int n_filters;              /* linear filters a . x >= b (LinearFilter.a, .b_prune) */
    const double *filter_a, *filter_b;
    const double *rlo, *rhi;    /* (9,) right-hand sides */
    const double *target;       /* (9,) their midpoint: where Newton aims */
    const double *domain_lo, *domain_hi;
    /* the settings (search.SearchSettings; leaf_width from PointEnds) */
    int hc4_passes;
    double hc4_tol, krawczyk_width, newton_width, newton_ratio, leaf_width;
    int smear_rounds;
    long max_boxes;
    int uncertain;              /* Formulation.uncertain_geometry */
    double seconds;             /* the budget left, from the call */
    long batch;                 /* boxes a round (SearchSettings.batch) */
    double gs_width;            /* interval Gauss-Seidel on the boxes no wider than this (0: none) */
    int shave;                  /* SearchSettings.consistency: 0 for 2B, 1 for 3B (contractors.shave) */
    double shave_width;         /* 3B on the boxes wider than this only (SearchSettings.shave_width) */
    /* the buffers */
    double *stack;              /* (stack_capacity, SEARCH_BOX): the open batches, one after the other */
    long stack_capacity;
    double *batch_sizes;        /* (batch_capacity,) */
    long batch_capacity;
    double *work;               /* (work_capacity, SEARCH_BOX): the round's batch, its slabs included */
    long work_capacity;
    double *children;           /* (children_capacity, SEARCH_BOX): the slabs, then the next batch */
    long children_capacity;
    double *known;              /* (known_capacity, SEARCH_KNOWN); the first n_known given */
    int known_capacity, n_known;
    double *unresolved;         /* (unresolved_capacity, 18): leaves and, on a time-out, the open boxes */
    long unresolved_capacity;
} SearchProblem;

typedef struct {
    long boxes;        /* boxes processed */
    long unresolved;   /* boxes left unresolved, all of them (the first unresolved_capacity stored) */
    int timed_out;     /* the budget ran out, or max_boxes was reached */
    int ambiguous;     /* certified boxes not told apart from a known solution */
    int n_known;       /* rows of the known buffer in use */
    int overflow;      /* a buffer was full: the search stopped as if timed out (sound: less is known) */
} SearchResult;

/* search.branch_and_prune on the compiled path. */
void point_search(SearchProblem *p, SearchResult *r);

/* existence.gauss_seidel: one interval Gauss-Seidel step on each box (n, 9),
 * in place; a box shown to hold no solution comes back empty (lo = inf,
 * hi = -inf). The search calls it box by box; this entry is for the test of
 * the twins. */
void gauss_seidel_batch(const KernelConstants *k, const double *rlo, const double *rhi, double *lo, double *hi,
                        long n);

#endif
