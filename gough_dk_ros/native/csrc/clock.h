/*
 * The monotonic clock of the budgets (deadlines in the kernels are "seconds
 * from the call", so the Python side needs no shared epoch). A .c file that
 * includes this defines _POSIX_C_SOURCE first (clock_gettime under -std=c99).
 */
#ifndef GOUGH_DK_CLOCK_H
#define GOUGH_DK_CLOCK_H

#include <time.h>

static inline double monotonic_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

#endif
