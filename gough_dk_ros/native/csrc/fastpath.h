/*
 * The compiled twin of gough_dk_ros/fastpath.py: flat structs of doubles in,
 * flat structs out, nothing allocated. gough_dk_ros/native/fastpath.py fills the
 * constants of one robot once (by the names below, read back from the
 * module's layout()), then calls certify_fast_path once per sample.
 */
#ifndef GOUGH_DK_FASTPATH_H
#define GOUGH_DK_FASTPATH_H

/* X(name, count): the constants of one Formulation (formulation.py names). */
#define KERNEL_CONSTANTS(X)                                                                 \
    X(coef, 27)            /* (9, 3) equation rows c_e */                                   \
    X(anchor, 27)          /* (9, 3) nominal anchors a_e (float estimates) */               \
    X(anchor_lo, 27)       /* (9, 3) anchor_iv: the anchors as boxes */                     \
    X(anchor_hi, 27)                                                                        \
    X(quad_mid, 81)        /* (9, 9) quad_midrad */                                         \
    X(quad_rad, 81)                                                                         \
    X(lipschitz, 1)                                                                         \
    X(residual, 6)                                                                          \
    X(offset_tol, 6)                                                                        \
    X(leg_offsets, 6)                                                                       \
    X(rho_cap, 6)                                                                           \
    X(dist2_lo, 3)                                                                          \
    X(dist2_hi, 3)                                                                          \
    X(leg_min, 6)          /* robot.leg_range[:, 0] */                                      \
    X(leg_max, 6)          /* robot.leg_range[:, 1] */                                      \
    X(ref_points, 9)       /* (3, 3) b_rk, platform frame */                                \
    X(ref_norms, 3)        /* upper bounds of |b_rk| */                                     \
    X(ref_spread, 3)                                                                        \
    X(rot_rows, 144)       /* (9, 16) kinematics._ROT_ROWS */                               \
    X(frame_lo, 9)         /* (3, 3) platform_frame */                                      \
    X(frame_hi, 9)                                                                          \
    X(frame_float, 9)      /* (3, 3) platform_frame_float */                                \
    X(pose_lin_lo, 9)      /* pose_coef: (3, 3), (2,), () */                                \
    X(pose_lin_hi, 9)                                                                       \
    X(pose_eta_lo, 2)                                                                       \
    X(pose_eta_hi, 2)                                                                       \
    X(pose_kappa_lo, 1)                                                                     \
    X(pose_kappa_hi, 1)                                                                     \
    X(distance_form, 1)    /* 1.0 for a 3-2-1 platform given by distances */                \
    X(ref_tol, 9)          /* (3, 3) the reference points' platform tolerances */          \
    X(krawczyk_steps, 1)   /* DKSolver._krawczyk_steps */

/* The inputs of one sample (fastpath.certify_fast_path's arguments). */
#define KERNEL_INPUTS(X)                                                                    \
    X(readings, 6)                                                                          \
    X(errors, 6)                                                                            \
    X(position, 3)                                                                          \
    X(orientation, 4)                                                                       \
    X(linear_radius, 1)                                                                     \
    X(angular_radius, 1)

/* What it proved (fastpath.FastPath and its Found and Solution). Proof codes:
 * 0 none, 1 Kantorovich, 2 Krawczyk, 3 inflation. */
#define KERNEL_OUTPUTS(X)                                                                   \
    X(decision, 1)                                                                          \
    X(leg, 1)                                                                               \
    X(found, 1)                                                                             \
    X(has_cube, 1)                                                                          \
    X(existence_proof, 1)                                                                   \
    X(uniqueness_proof, 1)                                                                  \
    X(uniqueness_radius, 1)                                                                 \
    X(rhs_lo, 9)                                                                            \
    X(rhs_hi, 9)                                                                            \
    X(box_lo, 9)                                                                            \
    X(box_hi, 9)                                                                            \
    X(x, 9)                                                                                 \
    X(existence_lo, 9)                                                                      \
    X(existence_hi, 9)                                                                      \
    X(cube_lo, 9)                                                                           \
    X(cube_hi, 9)                                                                           \
    X(pose_position, 3)                                                                     \
    X(pose_orientation, 4)                                                                  \
    X(position_lo, 3)                                                                       \
    X(position_hi, 3)                                                                       \
    X(orientation_bound, 1)

#define KERNEL_FIELD(name, n) double name[n];
typedef struct { KERNEL_CONSTANTS(KERNEL_FIELD) } KernelConstants;
typedef struct { KERNEL_INPUTS(KERNEL_FIELD) } KernelInputs;
typedef struct { KERNEL_OUTPUTS(KERNEL_FIELD) } KernelOutputs;
#undef KERNEL_FIELD

/* Decisions: fastpath.Decision, then two the kernel hands back to Python. */
#define PI_DOUBLE 0x1.921fb54442d18p+1 /* math.pi: the double nearest pi */

enum {
    KERNEL_UNIQUE = 0,
    KERNEL_OUTSIDE = 1,
    KERNEL_BOUNDARY = 2,
    KERNEL_SEARCH = 3,
    KERNEL_LEG_RANGE = 4,
    KERNEL_RHO_CAP = 5,  /* a length beyond the model's bound: Formulation.rhs raises the InputError */
    KERNEL_FALLBACK = 6, /* an empty or non-finite intermediate: the numpy reference decides */
    KERNEL_INVALID = 7,  /* an input DKSolver.certify refuses: its own checks raise the message */
};

enum { PROOF_NONE = 0, PROOF_KANTOROVICH = 1, PROOF_KRAWCZYK = 2, PROOF_INFLATION = 3 };

/* fastpath.Ball: where a box of poses lies against certify's ball */
enum { BALL_INSIDE = 0, BALL_OUTSIDE = 1, BALL_BOUNDARY = 2 };

/* fastpath.ball_relation: a certified solution (position bounds plo, phi;
 * estimate qs; orientation bound ob) against the ball of centre (c, qc) and
 * radii lin, ang. */
int ball_relation(const KernelConstants *k, const double plo[3], const double phi[3], const double qs[4], double ob,
                  const double c[3], const double qc[4], double lin, double ang);

/* The inputs are checked as DKSolver.certify checks them (finite readings
 * with reading + offset > 0, finite half-widths >= 0, a finite centre whose
 * quaternion has a norm of at least 1e-6; KERNEL_INVALID otherwise), and the
 * quaternion is normalised as make_pose does (w >= 0). */
int certify_fast_path(const KernelConstants *k, const KernelInputs *in, KernelOutputs *out);

/* fastpath.solution_of: pose estimate (pos, quat), position bounds (plo,
 * phi) and orientation bound of the existence box [elo, ehi] with the Newton
 * point x, for the right-hand sides [rlo, rhi]; 0 when the numpy version must
 * take the case. */
int solution_of(const KernelConstants *k, const double elo[9], const double ehi[9], const double x[9],
                const double rlo[9], const double rhi[9], double pos[3], double quat[4], double plo[3], double phi[3],
                double *bound);

/* existence.newton: plain float Newton on g(x) = target from x (in place);
 * returns 1 when converged. */
int newton(const KernelConstants *k, const double target[9], double x[9], int max_iter, double tol);

/* search._probe_numpy: Newton from the midpoints of n boxes (n, 9), iters
 * steps, into x (n, 9); conv (n,) is 1 where it converged. Boxes reached
 * after `seconds` get conv = 0. */
void newton_probe(const KernelConstants *k, const double target[9], const double *lo, const double *hi, long n,
                  int iters, double *x, unsigned char *conv, double seconds);

/* search._krawczyk_batch: K(X) of n boxes (n, 9) lo, hi, for the right-hand
 * sides rlo, rhi (9,), into klo, khi (n, 9); unique (n,) is 1 where K(X) lies
 * in the interior of X. Boxes reached after `seconds` are left as they are. */
void krawczyk_batch(const KernelConstants *k, const double rlo[9], const double rhi[9], const double *lo,
                    const double *hi, long n, double *klo, double *khi, unsigned char *unique, double seconds);

/* bisection.choose_variable on n boxes (n, 9) with their depths (n,);
 * choice (n,) gets each box's variable index. */
void choose_variable(const KernelConstants *k, const double *lo, const double *hi, const double *depth, long n,
                     int rounds, double *choice);

#endif
