/*
 * The two steps that decide a solution region under uncertain geometry
 * (gough_dk_ros/regions.py), compiled: the tightening of its box by the
 * exact second-order expansion (regions.tighten_region's steps, with
 * existence.quadratic_krawczyk), and the continuation proof
 * (regions.continuation_proof). Both work on one (9,) box; nothing is
 * allocated.
 */
#ifndef GOUGH_DK_REGIONS_H
#define GOUGH_DK_REGIONS_H

#include "fastpath.h"

/* existence.quadratic_krawczyk on one box about mid, with any C: every
 * solution of every member (anchors and right-hand sides in their boxes)
 * in the box lies in [klo, khi]. 0 on a non-finite intermediate. */
int quadratic_krawczyk(const KernelConstants *k, const double rlo[9], const double rhi[9], const double blo[9],
                       const double bhi[9], const double mid[9], const double c[81], double klo[9], double khi[9]);

/* regions.tighten_region's steps after 2B: X := X ∩ Kq(X), C the float
 * inverse of J(mid X), while a step shrinks a width by 1 %, at most `steps`
 * steps and none started after `seconds`. lo, hi (9,) in place; empty
 * (lo > hi) only if the box holds no solution. Returns the steps made. */
int tighten_steps(const KernelConstants *k, const double rlo[9], const double rhi[9], double lo[9], double hi[9],
                  int steps, double seconds);

/* regions.continuation_proof: the interval Jacobian over the box is regular
 * for every member (k: the anchors as boxes), and the member at the
 * midpoints (point: its constants; target: the right-hand sides' midpoint)
 * has a certified solution inside the box. 1 when both hold. */
int continuation_proof(const KernelConstants *k, const KernelConstants *point, const double target[9],
                       const double lo[9], const double hi[9]);

#endif
