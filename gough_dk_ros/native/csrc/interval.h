/*
 * Interval operations on (lo, hi) pairs of doubles: the C twins of the
 * operations of gough_dk_ros/interval.py that the fast path uses, built only
 * on the primitives of rounding.h (each bound is Lemma 1 or Lemma 2 there).
 *
 * Inputs are never empty here: the kernel checks every intersection and
 * hands the rare empty or non-finite case back to the numpy reference
 * (KERNEL_FALLBACK).
 */
#ifndef GOUGH_DK_INTERVAL_H
#define GOUGH_DK_INTERVAL_H

#include "rounding.h"

#define IV_MAX DBL_MAX

/* Interval.__add__ / __sub__ (Lemma 1). */
static inline void iv_add(double alo, double ahi, double blo, double bhi, double *lo, double *hi)
{
    *lo = rd_down(alo + blo);
    *hi = rd_up(ahi + bhi);
}

static inline void iv_sub(double alo, double ahi, double blo, double bhi, double *lo, double *hi)
{
    *lo = rd_down(alo - bhi);
    *hi = rd_up(ahi - blo);
}

/* interval._mul_bounds: min and max of the four endpoint products (0 * inf
 * = 0), then one outward step (Lemma 1; down and up are monotone). */
static inline void iv_mul(double alo, double ahi, double blo, double bhi, double *lo, double *hi)
{
    double p1 = rd_product(alo, blo), p2 = rd_product(alo, bhi);
    double p3 = rd_product(ahi, blo), p4 = rd_product(ahi, bhi);
    *lo = rd_down(rd_min(rd_min(p1, p2), rd_min(p3, p4)));
    *hi = rd_up(rd_max(rd_max(p1, p2), rd_max(p3, p4)));
}

/* Interval.__truediv__ for a divisor without 0 (the caller checks): min and
 * max of the four rounded quotients (Lemma 1). Returns 0 if 0 is in b. */
static inline int iv_div(double alo, double ahi, double blo, double bhi, double *lo, double *hi)
{
    if (blo <= 0.0 && bhi >= 0.0)
        return 0;
    double l = rd_div_down(alo, blo), h = rd_div_up(alo, blo);
    l = rd_min(l, rd_div_down(alo, bhi));
    h = rd_max(h, rd_div_up(alo, bhi));
    l = rd_min(l, rd_div_down(ahi, blo));
    h = rd_max(h, rd_div_up(ahi, blo));
    l = rd_min(l, rd_div_down(ahi, bhi));
    h = rd_max(h, rd_div_up(ahi, bhi));
    *lo = l;
    *hi = h;
    return 1;
}

/* Interval.sqr: dependency-aware, never below 0 (Lemma 1). */
static inline void iv_sqr(double alo, double ahi, double *lo, double *hi)
{
    double l, h;
    if (alo >= 0.0) {
        l = rd_mul_down(alo, alo);
        h = rd_mul_up(ahi, ahi);
    } else if (ahi <= 0.0) {
        l = rd_mul_down(ahi, ahi);
        h = rd_mul_up(alo, alo);
    } else {
        l = 0.0;
        h = rd_max(rd_mul_up(alo, alo), rd_mul_up(ahi, ahi));
    }
    *lo = l > 0.0 ? l : 0.0;
    *hi = h;
}

/* Interval.mid: a double inside [lo, hi], near its centre. */
static inline double iv_mid(double lo, double hi)
{
    double m = 0.5 * lo + 0.5 * hi;
    if (m != m)
        m = 0.0;
    double a = lo > -IV_MAX ? lo : -IV_MAX, b = hi < IV_MAX ? hi : IV_MAX;
    return m < a ? a : (m > b ? b : m);
}

/* Interval.midrad: every element of [lo, hi] is within rad of mid. */
static inline void iv_midrad(double lo, double hi, double *m, double *r)
{
    double c = iv_mid(lo, hi);
    *m = c;
    *r = rd_max(rd_up(hi - c), rd_up(c - lo));
}

/* Interval.mag and Interval.mig (exact). */
static inline double iv_mag(double lo, double hi) { return rd_max(fabs(lo), fabs(hi)); }

static inline double iv_mig(double lo, double hi)
{
    if (lo <= 0.0 && hi >= 0.0)
        return 0.0;
    return rd_min(fabs(lo), fabs(hi));
}

#endif
