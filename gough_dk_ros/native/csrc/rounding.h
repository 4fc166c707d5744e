/*
 * Outward rounding for the compiled kernel: the C twin of
 * gough_dk_ros/rounding.py, and the only rounding code in gough_dk_ros/csrc.
 *
 * The same three lemmas carry every bound (their statements and proofs are
 * in rounding.py's docstring):
 *
 *   Lemma 1  one correctly rounded + - * / sqrt, then one step to the next
 *            double outward (rd_up / rd_down) encloses the exact result,
 *            subnormals and overflow included;
 *   Lemma 2  a float sum of n terms, in any order, is within
 *            (2n + 2) u * fl(sum |a_i|) of the exact sum (rd_sum_bounds,
 *            rd_upper_bound);
 *   Lemma 3  a float matrix product, in any order, with inner dimension n
 *            is within (3n + 3) u fl(|A| |B|) + 3 n eta of the exact one
 *            (rd_matmul_bounds).
 *
 * Lemma 1 needs every operation rounded once, to binary64, to nearest:
 *   - no contraction of a*b + c into a fused multiply-add (built with
 *     -ffp-contract=off; test_kernel.py disassembles the built extension);
 *   - no reassociation or other value-changing optimisation (no -ffast-math,
 *     refused below);
 *   - no excess precision (x87): FLT_EVAL_METHOD must be 0, refused below;
 *   - the FPU in its default mode (round to nearest, gradual underflow):
 *     never changed here, and checked by rounding.check_fpu at import.
 */
#ifndef GOUGH_DK_ROUNDING_H
#define GOUGH_DK_ROUNDING_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
#error "Lemma 1 needs each double operation rounded once to binary64 (FLT_EVAL_METHOD == 0)"
#endif
#if defined(__FAST_MATH__)
#error "built with -ffast-math: the rounding lemmas do not hold"
#endif
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define RD_U 0x1p-53          /* unit round-off of binary64 */
#define RD_ETA 0x1p-1074      /* smallest subnormal */
#define RD_RAD_FLOOR 0x1p-600 /* rounding.RAD_FLOOR */
#define RD_INF ((double)INFINITY)

/* Lemma 1: the next double above x (numpy.nextafter(x, +inf)), by its bit
 * pattern: for a finite non-zero double, the neighbour away from (towards)
 * zero is the integer one above (below) its magnitude's pattern. Written
 * without branches on the sign (selects, not jumps: the signs of bounds are
 * unpredictable); +-0 goes to the smallest subnormal, NaN and +inf stay. */
static inline double rd_up(double x)
{
    uint64_t b;
    double y;
    memcpy(&b, &x, sizeof b);
    b = b + 1 - ((b >> 63) << 1); /* +1 on the pattern of a positive x, -1 on a negative one */
    memcpy(&y, &b, sizeof b);
    y = x == 0.0 ? RD_ETA : y;
    return (x != x || x == RD_INF) ? x : y;
}

/* Lemma 1: the next double below x (numpy.nextafter(x, -inf)). */
static inline double rd_down(double x)
{
    uint64_t b;
    double y;
    memcpy(&b, &x, sizeof b);
    b = b - 1 + ((b >> 63) << 1);
    memcpy(&y, &b, sizeof b);
    y = x == 0.0 ? -RD_ETA : y;
    return (x != x || x == -RD_INF) ? x : y;
}

/* a * b with 0 * inf = 0 (IEEE 1788 set semantics; inputs are never NaN). */
static inline double rd_product(double a, double b)
{
    double p = a * b;
    return p != p ? 0.0 : p;
}

static inline double rd_mul_up(double a, double b) { return rd_up(rd_product(a, b)); }
static inline double rd_mul_down(double a, double b) { return rd_down(rd_product(a, b)); }

/* Lemma 1 for a / b, b != 0; inf / inf gives the widest bound. */
static inline double rd_div_down(double a, double b)
{
    double q = rd_down(a / b);
    return q != q ? -RD_INF : q;
}

static inline double rd_div_up(double a, double b)
{
    double q = rd_up(a / b);
    return q != q ? RD_INF : q;
}

/* Lemma 1 for sqrt (IEEE 754 requires it correctly rounded), a >= 0. */
static inline double rd_sqrt_down(double a)
{
    double s = rd_down(sqrt(a));
    return s < 0.0 ? 0.0 : s;
}

static inline double rd_sqrt_up(double a) { return rd_up(sqrt(a)); }

static inline double rd_max(double a, double b) { return a > b ? a : b; }
static inline double rd_min(double a, double b) { return a < b ? a : b; }

/* Lemma 2 (rounding.sum_bounds): lo <= the exact sum of the n terms lo[i *
 * stride], hi >= that of hi[i * stride]; inf - inf gives the widest bound. */
static inline void rd_sum_bounds(const double *lo, const double *hi, int n, int stride, double *olo, double *ohi)
{
    const double c = (2 * n + 2) * RD_U; /* exact: a small integer times a power of two */
    double s_lo = 0.0, s_hi = 0.0, a_lo = 0.0, a_hi = 0.0;
    for (int i = 0; i < n; i++) {
        s_lo += lo[i * stride];
        s_hi += hi[i * stride];
        a_lo += fabs(lo[i * stride]);
        a_hi += fabs(hi[i * stride]);
    }
    double l = rd_down(s_lo - rd_up(a_lo * c));
    double h = rd_up(s_hi + rd_up(a_hi * c));
    *olo = l != l ? -RD_INF : l;
    *ohi = h != h ? RD_INF : h;
}

/* Lemma 2 (rounding.upper_bound): upper bound of the exact sum of n
 * non-negative doubles t[i * stride]. */
static inline double rd_upper_bound(const double *t, int n, int stride)
{
    double s = 0.0;
    for (int i = 0; i < n; i++)
        s += t[i * stride];
    return rd_up(s + rd_up(s * ((2 * n + 2) * RD_U)));
}

/* Lemma 3 (rounding.matmul_bounds): bounds of A y for every y with
 * |y - ym| <= yr, A (m x n), ym and yr (n x p), row-major; lo, hi (m x p).
 * Radii below RD_RAD_FLOOR are raised to it (a wider y: still sound, and no
 * subnormal arithmetic). r >= t2 + (t1 + t2)(3n + 6) u + (6n + 6) eta is the
 * bound of Lemma 3; the three inner operations act on non-negative numbers,
 * so their rounding is covered by the extra 4u in c and the extra 2 eta, and
 * the last addition is rounded up by Lemma 1. */
static inline void rd_matmul_bounds(const double *a, const double *ym, const double *yr, int m, int n, int p,
                                    double *lo, double *hi)
{
    const double c = (3 * n + 10) * RD_U;
    const double e = (6 * n + 8) * RD_ETA;
    for (int i = 0; i < m; i++) {
        for (int j = 0; j < p; j++) {
            double z = 0.0, t1 = 0.0, t2 = 0.0;
            for (int k = 0; k < n; k++) {
                double aik = a[i * n + k], aa = fabs(aik);
                double y = ym[k * p + j], r = yr[k * p + j];
                z += aik * y;
                t1 += aa * fabs(y);
                t2 += aa * (r > RD_RAD_FLOOR ? r : RD_RAD_FLOOR);
            }
            double r = rd_up((t2 + (t1 + t2) * c) + e);
            double l = rd_down(z - r), h = rd_up(z + r);
            lo[i * p + j] = l != l ? -RD_INF : l;
            hi[i * p + j] = h != h ? RD_INF : h;
        }
    }
}

#endif
