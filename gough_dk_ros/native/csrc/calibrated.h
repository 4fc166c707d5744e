/*
 * Certify with a calibrated robot's leg sets, compiled: the twin of
 * gough_dk_ros/calibrated.py (widening with _unit_dot, _rotation_terms,
 * _true_system and the Krawczyk step of prove_true_solution).
 */
#ifndef GOUGH_DK_CALIBRATED_H
#define GOUGH_DK_CALIBRATED_H

#include "fastpath.h"

/* calibrated._sets, packed (calibrated._packed_sets): for each of the six
 * legs, the centre x0 (7), the basis rows of A (3 x 7), b (3 x 7) and l (7),
 * the coefficient box C (7 lo, 7 hi) and the parameters x0 + T hull(0, C)
 * (7 lo, 7 hi). */
#define LS_X0 0
#define LS_TA 42
#define LS_TB 168
#define LS_TL 294
#define LS_CLO 336
#define LS_CHI 378
#define LS_XLO 420
#define LS_XHI 462
#define LS_SIZE 504

/* calibrated.widening: W (6,) over the rotations rot (3 x 3, row-major lo
 * and hi) and the positions base (6 x 3); inf for a leg it cannot bound. */
void ls_widening(const double *sets, const double rot_lo[9], const double rot_hi[9], const double base_lo[18],
                 const double base_hi[18], double w[6]);

/* calibrated._true_system: f (6,) and its Jacobian (6 x 6, row-major) over
 * the pose box y = (p, omega) about rot0; point: y is a point, and f is the
 * centred form in the coefficients. */
void ls_true_system(const double *sets, const double rot0_lo[9], const double rot0_hi[9], const double ylo[6],
                    const double yhi[6], const double readings[6], const double errors[6], int point, double flo[6],
                    double fhi[6], double jlo[36], double jhi[36]);

/* calibrated._krawczyk_numpy: Krawczyk's operator K (6,) of the true system
 * over the box y; 0 (nothing proved or contracted) when |omega|^2 may reach
 * 0.25, on a non-finite intermediate or a singular mid(J). */
int ls_krawczyk(const double *sets, const double rot0_lo[9], const double rot0_hi[9], const double ylo[6],
                const double yhi[6], const double readings[6], const double errors[6], double klo[6], double khi[6]);

/* calibrated.true_pose_unique: every matrix of the true system's Jacobian
 * over the pose box (positions [plo, phi], rotations within theta of R(q))
 * is regular (a Perron vector of |I - C J|), so the system has at most one
 * zero there for each geometry and length vector; 0 otherwise, or when
 * the box's |omega|^2 may reach 0.25. k: the robot's kernel constants (for
 * R(q)). */
int ls_unique(const KernelConstants *k, const double *sets, const double q[4], const double plo[3], const double phi[3],
              double theta, const double readings[6], const double errors[6]);

#endif
