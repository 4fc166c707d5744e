/*
 * The parts of fastpath.c that search.c reuses: the existence analysis, the
 * Krawczyk operator and the float linear algebra, by their fastpath.c
 * functions (exported under an fp_ prefix). One home for each: search.c
 * calls these, it has no copies.
 */
#ifndef GOUGH_DK_PARTS_H
#define GOUGH_DK_PARTS_H

#include "fastpath.h"

/* [existence.Analysis] what existence.analyse proved around a point. */
typedef struct {
    int existence;               /* an existence box was proved */
    double elo[9], ehi[9];       /* ... and here it is */
    int existence_proof, uniqueness_proof;
    double uniqueness_radius;
    int has_c;                   /* c, r0 and f below were computed (J(x) was invertible) */
    double c[81], r0[81];        /* C, the float inverse of J(x), and |I - C J(x)| (mean_value_pose reuses them) */
    double f_lo[9], f_hi[9];     /* g(x) - rhs, the same */
} Analysis;

/* [existence.analyse]; 0 on an intermediate the kernel does not handle. */
int fp_analyse(const KernelConstants *k, const double rlo[9], const double rhi[9], const double x[9], int krawczyk_steps,
               Analysis *a);

/* [existence.krawczyk] K(X) about mid with C (any C), and C (g(mid) - rhs)
 * first (c_times_f); 0 on a non-finite intermediate. */
int fp_c_times_f(const KernelConstants *k, const double rlo[9], const double rhi[9], const double x[9], const double c[81],
                 double plo[27], double phi[27], double cflo[9], double cfhi[9]);
int fp_krawczyk(const KernelConstants *k, const double blo[9], const double bhi[9], const double mid[9], const double c[81],
                const double cflo[9], const double cfhi[9], double klo[9], double khi[9]);

/* Formulation.offsets at a point and the float Jacobian there; the float
 * inverse (0 when singular); kinematics.rotation_enclosure;
 * Formulation.offsets_enclosure over a box. */
void fp_offsets(const KernelConstants *k, const double x[9], double p[27]);
void fp_jacobian(const KernelConstants *k, const double p[27], double j[81]);
int fp_inv9(const double a[81], double c[81]);
void fp_rotation_enclosure(const KernelConstants *k, const double q[4], double rlo[9], double rhi[9]);
void fp_offsets_enclosure(const KernelConstants *k, const double blo[9], const double bhi[9], double plo[27], double phi[27]);

/* Formulation.jacobian_of_offsets from P's enclosure; a point matrix times
 * an interval matrix (interval.matmul, Lemma 3; 0 on a non-finite entry). */
void fp_jacobian_enclosure(const KernelConstants *k, const double plo[27], const double phi[27], double jlo[81], double jhi[81]);
int fp_matmul_point(const double *a, const double *ylo, const double *yhi, int m, int n, int p, double *lo, double *hi);

#endif
