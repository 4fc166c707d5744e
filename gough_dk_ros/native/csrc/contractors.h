/*
 * Contractors on batches of boxes, compiled: the twins of the functions of
 * gough_dk_ros/contractors.py with the same names. Boxes are rows of 9
 * lower and 9 upper bounds (row-major (N, 9) float64 arrays), contracted in
 * place; an empty box comes out as lo = +inf, hi = -inf.
 */
#ifndef GOUGH_DK_CONTRACTORS_H
#define GOUGH_DK_CONTRACTORS_H

/* The equations of contractors.hc4: sum_c (sum_k coef[e][k] x_{3k+c} -
 * a_ec)^2 in rhs_e, for e < m (Formulation.hc4_coef, hc4_anchor_iv and
 * hc4_rhs). unit: every coefficient is -1, 0 or 1 (products and quotients
 * by them are exact). */
typedef struct {
    int m;
    int unit;
    const double *coef;           /* (m, 3) */
    const double *alo, *ahi;      /* (m, 3) anchor boxes */
    const double *rlo, *rhi;      /* (m,) right-hand sides */
} Hc4System;

/* contractors._hc4 on n boxes: at most `passes` passes each, a box stops
 * once empty or (tol > 0) once no width shrank by more than tol of itself
 * in a pass. No pass starts once `seconds` have passed since the call, but
 * the first box's first: the boxes reached after that are left as they
 * are (sound: only less contracted; the numpy version, which runs a pass
 * on the whole batch at once, stops between passes). */
void hc4(const Hc4System *sys, double *lo, double *hi, long n, int passes, double tol, double seconds);

/* The equations of contractors.shared_contract: rows p < count of
 * Formulation.shared_rows, sum_c D_c (2 B_kc - S_c) in r_p with D = P_f -
 * P_e, S = P_f + P_e, the endpoints P numbered [A_0..A_5, B_r1, B_r2, B_r3]. */
typedef struct {
    int count;
    const double *rows;       /* (count, 3): k, e, f as small integers */
    const double *rlo, *rhi;  /* (count,) */
    const double *alo, *ahi;  /* (6, 3) anchor boxes of the legs */
} SharedSystem;

/* contractors.shared_contract on n non-empty boxes, in place. */
void shared_contract(const SharedSystem *sys, double *lo, double *hi, long n);

#endif
