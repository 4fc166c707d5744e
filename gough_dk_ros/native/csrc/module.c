/*
 * gough_dk_ros.native._kernel: the Python binding of the compiled twins. Arguments are
 * C-contiguous float64 buffers (numpy arrays) of at least the layout's size;
 * the binding checks that, calls one C function and returns an int. Nothing
 * is allocated per call. gough_dk_ros/native/ and the reference modules are the callers.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>

#include "calibrated.h"
#include "contractors.h"
#include "fastpath.h"
#include "hulls.h"
#include "regions.h"
#include "rounding.h"
#include "search.h"

static int get_doubles(PyObject *obj, Py_buffer *view, Py_ssize_t count, int writable, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return 0;
    const char *f = view->format ? view->format : "B";
    if (f[0] == '<' || f[0] == '=' || f[0] == '@')
        f++;
    if (view->itemsize != sizeof(double) || strcmp(f, "d") != 0 || view->len < count * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected at least %zd float64 values in a C-contiguous buffer", what, count);
        PyBuffer_Release(view);
        return 0;
    }
    return 1;
}

#define COUNT(type) ((Py_ssize_t)(sizeof(type) / sizeof(double)))

static PyObject *py_certify_fast_path(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer k, in, out;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "certify_fast_path(constants, inputs, outputs)");
        return NULL;
    }
    if (!get_doubles(args[0], &k, COUNT(KernelConstants), 0, "constants"))
        return NULL;
    if (!get_doubles(args[1], &in, COUNT(KernelInputs), 0, "inputs")) {
        PyBuffer_Release(&k);
        return NULL;
    }
    if (!get_doubles(args[2], &out, COUNT(KernelOutputs), 1, "outputs")) {
        PyBuffer_Release(&k);
        PyBuffer_Release(&in);
        return NULL;
    }
    int d = certify_fast_path((const KernelConstants *)k.buf, (const KernelInputs *)in.buf, (KernelOutputs *)out.buf);
    PyBuffer_Release(&k);
    PyBuffer_Release(&in);
    PyBuffer_Release(&out);
    return PyLong_FromLong(d);
}

static PyObject *py_newton(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer k, t, x;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "newton(constants, target, x)");
        return NULL;
    }
    if (!get_doubles(args[0], &k, COUNT(KernelConstants), 0, "constants"))
        return NULL;
    if (!get_doubles(args[1], &t, 9, 0, "target")) {
        PyBuffer_Release(&k);
        return NULL;
    }
    if (!get_doubles(args[2], &x, 9, 1, "x")) {
        PyBuffer_Release(&k);
        PyBuffer_Release(&t);
        return NULL;
    }
    int ok = newton((const KernelConstants *)k.buf, (const double *)t.buf, (double *)x.buf, 12, 1e-14);
    PyBuffer_Release(&k);
    PyBuffer_Release(&t);
    PyBuffer_Release(&x);
    return PyBool_FromLong(ok);
}

/* A buffer argument of a batch call: its position, its name, at least
 * `least` float64 values (0: any), writable; or (`flags`) a writable uint8
 * array. */
typedef struct {
    int arg;
    const char *name;
    Py_ssize_t least;
    int writable, flags;
} BufferSpec;

static void release_buffers(Py_buffer *b, int n)
{
    while (n-- > 0)
        PyBuffer_Release(&b[n]);
}

/* b[i] for each of the n specs; on a refusal the error is set, the buffers
 * already taken are released, and 0 returned. */
static int get_buffers(PyObject *const *args, const BufferSpec *spec, int n, Py_buffer *b)
{
    for (int i = 0; i < n; i++) {
        int ok;
        if (!spec[i].flags) {
            ok = get_doubles(args[spec[i].arg], &b[i], spec[i].least, spec[i].writable, spec[i].name);
        } else {
            ok = PyObject_GetBuffer(args[spec[i].arg], &b[i], PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) == 0;
            if (ok && b[i].itemsize != 1) {
                PyErr_Format(PyExc_ValueError, "%s: expected a uint8 array", spec[i].name);
                PyBuffer_Release(&b[i]);
                ok = 0;
            }
        }
        if (!ok) {
            release_buffers(b, i);
            return 0;
        }
    }
    return 1;
}

#define DOUBLES(b) ((b).len / (Py_ssize_t)sizeof(double))

/* Set a ValueError, release the n buffers, return NULL. */
static PyObject *refuse(Py_buffer *b, int n, const char *message)
{
    PyErr_SetString(PyExc_ValueError, message);
    release_buffers(b, n);
    return NULL;
}

/* hc4(coef, anchor_lo, anchor_hi, rhs_lo, rhs_hi, lo, hi, unit, passes, tol,
 * seconds): contractors.hc4 on the boxes (N, 9) lo, hi, in place. */
static PyObject *py_hc4(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[7] = {
        {0, "coef", 0, 0, 0}, {1, "anchor_lo", 0, 0, 0}, {2, "anchor_hi", 0, 0, 0}, {3, "rhs_lo", 0, 0, 0},
        {4, "rhs_hi", 0, 0, 0}, {5, "lo", 0, 1, 0}, {6, "hi", 0, 1, 0},
    };
    Py_buffer b[7];
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "hc4(coef, anchor_lo, anchor_hi, rhs_lo, rhs_hi, lo, hi, unit, passes, tol, seconds)");
        return NULL;
    }
    int unit = PyObject_IsTrue(args[7]);
    long passes = PyLong_AsLong(args[8]);
    double tol = PyFloat_AsDouble(args[9]), seconds = PyFloat_AsDouble(args[10]);
    if (unit < 0 || PyErr_Occurred() || !get_buffers(args, spec, 7, b))
        return NULL;
    Py_ssize_t m = DOUBLES(b[3]), cells = DOUBLES(b[5]);
    int sizes_ok = b[4].len == b[3].len && b[6].len == b[5].len && cells % 9 == 0 && m <= 1000;
    for (int i = 0; i < 3; i++)
        sizes_ok = sizes_ok && b[i].len == 3 * b[3].len;
    if (!sizes_ok || passes < 0 || passes > 1000000)
        return refuse(b, 7, "hc4: expected coef and anchors (m, 3), rhs (m,), boxes (N, 9) and 0 <= passes");
    Hc4System s = {(int)m, unit, b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf};
    Py_BEGIN_ALLOW_THREADS
    hc4(&s, b[5].buf, b[6].buf, (long)(cells / 9), (int)passes, tol, seconds);
    Py_END_ALLOW_THREADS
    release_buffers(b, 7);
    Py_RETURN_NONE;
}

/* shared_contract(rows, rhs_lo, rhs_hi, anchor_lo, anchor_hi, lo, hi):
 * contractors.shared_contract on the boxes (N, 9), in place. */
static PyObject *py_shared_contract(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[7] = {
        {0, "rows", 0, 0, 0}, {1, "rhs_lo", 0, 0, 0}, {2, "rhs_hi", 0, 0, 0}, {3, "anchor_lo", 18, 0, 0},
        {4, "anchor_hi", 18, 0, 0}, {5, "lo", 0, 1, 0}, {6, "hi", 0, 1, 0},
    };
    Py_buffer b[7];
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "shared_contract(rows, rhs_lo, rhs_hi, anchor_lo, anchor_hi, lo, hi)");
        return NULL;
    }
    if (!get_buffers(args, spec, 7, b))
        return NULL;
    Py_ssize_t count = DOUBLES(b[1]), cells = DOUBLES(b[5]);
    int ok = b[0].len == 3 * b[1].len && b[2].len == b[1].len && b[6].len == b[5].len && cells % 9 == 0;
    for (Py_ssize_t i = 0; ok && i < 3 * count; i++) { /* endpoint and point indices in range */
        double v = ((const double *)b[0].buf)[i];
        ok = v >= 0 && v < (i % 3 == 0 ? 3 : 9) && v == (double)(int)v;
    }
    if (!ok)
        return refuse(b, 7, "shared_contract: expected rows (P, 3) of indices, rhs (P,), boxes (N, 9)");
    SharedSystem s = {(int)count, b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf};
    Py_BEGIN_ALLOW_THREADS
    shared_contract(&s, b[5].buf, b[6].buf, (long)(cells / 9));
    Py_END_ALLOW_THREADS
    release_buffers(b, 7);
    Py_RETURN_NONE;
}

/* point_search(constants, hc4_coef, hc4_alo, hc4_ahi, hc4_rlo, hc4_rhi,
 * shared_rows, shared_rlo, shared_rhi, shared_alo, shared_ahi, filter_a,
 * filter_b, rhs_lo, rhs_hi, target, domain_lo, domain_hi, settings, stack,
 * batch_sizes, work, children, known, unresolved, result):
 * search.branch_and_prune on the compiled path (search.h). An empty
 * shared_rlo means no shared-point equations, an empty filter_b no linear
 * filters. settings: hc4_passes, hc4_tol, krawczyk_width, newton_width,
 * newton_ratio, leaf_width, smear_rounds, max_boxes, uncertain, seconds,
 * hc4_unit, n_known, batch, gs_width, shave (1 for 3B), shave_width. result (6,) gets boxes, unresolved, timed_out,
 * ambiguous, n_known, overflow. */
static PyObject *py_point_search(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    enum { NB = 26 };
    static const BufferSpec spec[NB] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "hc4_coef", 0, 0, 0}, {2, "hc4_alo", 0, 0, 0},
        {3, "hc4_ahi", 0, 0, 0}, {4, "hc4_rlo", 0, 0, 0}, {5, "hc4_rhi", 0, 0, 0}, {6, "shared_rows", 0, 0, 0},
        {7, "shared_rlo", 0, 0, 0}, {8, "shared_rhi", 0, 0, 0}, {9, "shared_alo", 18, 0, 0}, {10, "shared_ahi", 18, 0, 0},
        {11, "filter_a", 0, 0, 0}, {12, "filter_b", 0, 0, 0}, {13, "rhs_lo", 9, 0, 0}, {14, "rhs_hi", 9, 0, 0},
        {15, "target", 9, 0, 0}, {16, "domain_lo", 9, 0, 0}, {17, "domain_hi", 9, 0, 0}, {18, "settings", 16, 0, 0},
        {19, "stack", SEARCH_BOX, 1, 0}, {20, "batch_sizes", 1, 1, 0}, {21, "work", SEARCH_BOX, 1, 0},
        {22, "children", SEARCH_BOX, 1, 0}, {23, "known", SEARCH_KNOWN, 1, 0}, {24, "unresolved", 18, 1, 0},
        {25, "result", 6, 1, 0},
    };
    Py_buffer b[NB];
    if (nargs != NB) {
        PyErr_SetString(PyExc_TypeError, "point_search: expected 26 buffers (see csrc/module.c)");
        return NULL;
    }
    if (!get_buffers(args, spec, NB, b))
        return NULL;
    const double *set = b[18].buf;
    Py_ssize_t m = DOUBLES(b[4]), shared = DOUBLES(b[7]), filters = DOUBLES(b[12]);
    long known_cap = (long)(DOUBLES(b[23]) / SEARCH_KNOWN), n_known = (long)set[11], batch = (long)set[12];
    long work_cap = (long)(DOUBLES(b[21]) / SEARCH_BOX), children_cap = (long)(DOUBLES(b[22]) / SEARCH_BOX);
    int ok = b[5].len == b[4].len && b[1].len == 3 * b[4].len && b[2].len == b[1].len && b[3].len == b[1].len && m <= 1000;
    ok = ok && b[6].len == 3 * b[7].len && b[8].len == b[7].len && b[11].len == 9 * b[12].len;
    for (Py_ssize_t i = 0; ok && i < 3 * shared; i++) { /* endpoint and point indices in range */
        double v = ((const double *)b[6].buf)[i];
        ok = v >= 0 && v < (i % 3 == 0 ? 3 : 9) && v == (double)(int)v;
    }
    ok = ok && set[0] >= 0 && set[0] <= 1000000 && set[6] >= 1 && set[6] <= 1000 && set[7] >= 0 && n_known >= 0 &&
         n_known <= known_cap && batch >= 1 && work_cap >= 19 * batch && children_cap >= 2 * work_cap;
    if (!ok)
        return refuse(b, NB, "point_search: inconsistent sizes or settings");
    Hc4System h = {(int)m, set[10] != 0.0, b[1].buf, b[2].buf, b[3].buf, b[4].buf, b[5].buf};
    SharedSystem sh = {(int)shared, b[6].buf, b[7].buf, b[8].buf, b[9].buf, b[10].buf};
    SearchProblem p = {
        .k = b[0].buf, .hc4 = &h, .shared = shared > 0 ? &sh : NULL, .n_filters = (int)filters,
        .filter_a = b[11].buf, .filter_b = b[12].buf, .rlo = b[13].buf, .rhi = b[14].buf, .target = b[15].buf,
        .domain_lo = b[16].buf, .domain_hi = b[17].buf, .hc4_passes = (int)set[0], .hc4_tol = set[1],
        .krawczyk_width = set[2], .newton_width = set[3], .newton_ratio = set[4], .leaf_width = set[5],
        .smear_rounds = (int)set[6], .max_boxes = (long)set[7], .uncertain = set[8] != 0.0, .seconds = set[9],
        .batch = batch, .gs_width = set[13], .shave = set[14] != 0.0, .shave_width = set[15], .stack = b[19].buf, .stack_capacity = (long)(DOUBLES(b[19]) / SEARCH_BOX),
        .batch_sizes = b[20].buf, .batch_capacity = (long)DOUBLES(b[20]), .work = b[21].buf, .work_capacity = work_cap,
        .children = b[22].buf, .children_capacity = children_cap, .known = b[23].buf,
        .known_capacity = (int)known_cap, .n_known = (int)n_known, .unresolved = b[24].buf,
        .unresolved_capacity = (long)(DOUBLES(b[24]) / 18),
    };
    SearchResult r;
    Py_BEGIN_ALLOW_THREADS
    point_search(&p, &r);
    Py_END_ALLOW_THREADS
    double *out = b[25].buf;
    out[0] = (double)r.boxes;
    out[1] = (double)r.unresolved;
    out[2] = r.timed_out;
    out[3] = r.ambiguous;
    out[4] = r.n_known;
    out[5] = r.overflow;
    release_buffers(b, NB);
    Py_RETURN_NONE;
}

/* krawczyk_batch(constants, rhs_lo, rhs_hi, lo, hi, klo, khi, unique, seconds):
 * search._krawczyk_batch on the boxes (N, 9); unique is a uint8 array (N,). */
static PyObject *py_krawczyk_batch(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[8] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "rhs_lo", 9, 0, 0}, {2, "rhs_hi", 9, 0, 0},
        {3, "lo", 0, 0, 0}, {4, "hi", 0, 0, 0}, {5, "klo", 0, 1, 0}, {6, "khi", 0, 1, 0}, {7, "unique", 0, 1, 1},
    };
    Py_buffer b[8];
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "krawczyk_batch(constants, rhs_lo, rhs_hi, lo, hi, klo, khi, unique, seconds)");
        return NULL;
    }
    double seconds = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred() || !get_buffers(args, spec, 8, b))
        return NULL;
    Py_ssize_t cells = DOUBLES(b[3]);
    if (cells % 9 || b[4].len != b[3].len || b[5].len != b[3].len || b[6].len != b[3].len || b[7].len != cells / 9)
        return refuse(b, 8, "krawczyk_batch: expected boxes (N, 9), K bounds (N, 9) and uint8 flags (N,)");
    Py_BEGIN_ALLOW_THREADS
    krawczyk_batch(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, (long)(cells / 9), b[5].buf, b[6].buf, b[7].buf,
                   seconds);
    Py_END_ALLOW_THREADS
    release_buffers(b, 8);
    Py_RETURN_NONE;
}

/* gauss_seidel(constants, rhs_lo, rhs_hi, lo, hi): one interval Gauss-Seidel
 * step on each box (N, 9), in place (existence.gauss_seidel); a box shown to
 * hold no solution comes back empty. */
static PyObject *py_gauss_seidel(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[5] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "rhs_lo", 9, 0, 0}, {2, "rhs_hi", 9, 0, 0},
        {3, "lo", 0, 1, 0}, {4, "hi", 0, 1, 0},
    };
    Py_buffer b[5];
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "gauss_seidel(constants, rhs_lo, rhs_hi, lo, hi)");
        return NULL;
    }
    if (!get_buffers(args, spec, 5, b))
        return NULL;
    Py_ssize_t cells = DOUBLES(b[3]);
    if (cells % 9 || b[4].len != b[3].len)
        return refuse(b, 5, "gauss_seidel: expected boxes lo, hi (N, 9)");
    Py_BEGIN_ALLOW_THREADS
    gauss_seidel_batch(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, (long)(cells / 9));
    Py_END_ALLOW_THREADS
    release_buffers(b, 5);
    Py_RETURN_NONE;
}

/* quadratic_krawczyk(constants, rhs_lo, rhs_hi, lo, hi, mid, c, klo, khi) -> bool:
 * existence.quadratic_krawczyk on one box (regions.h). */
static PyObject *py_quadratic_krawczyk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[9] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "rhs_lo", 9, 0, 0}, {2, "rhs_hi", 9, 0, 0},
        {3, "lo", 9, 0, 0}, {4, "hi", 9, 0, 0}, {5, "mid", 9, 0, 0}, {6, "c", 81, 0, 0},
        {7, "klo", 9, 1, 0}, {8, "khi", 9, 1, 0},
    };
    Py_buffer b[9];
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "quadratic_krawczyk(constants, rhs_lo, rhs_hi, lo, hi, mid, c, klo, khi)");
        return NULL;
    }
    if (!get_buffers(args, spec, 9, b))
        return NULL;
    int ok = quadratic_krawczyk(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, b[5].buf, b[6].buf, b[7].buf,
                                b[8].buf);
    release_buffers(b, 9);
    return PyBool_FromLong(ok);
}

/* tighten_steps(constants, rhs_lo, rhs_hi, lo, hi, steps, seconds) -> steps made:
 * regions.tighten_region's steps on one box (9,), in place (regions.h). */
static PyObject *py_tighten_steps(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[5] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "rhs_lo", 9, 0, 0}, {2, "rhs_hi", 9, 0, 0},
        {3, "lo", 9, 1, 0}, {4, "hi", 9, 1, 0},
    };
    Py_buffer b[5];
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "tighten_steps(constants, rhs_lo, rhs_hi, lo, hi, steps, seconds)");
        return NULL;
    }
    long steps = PyLong_AsLong(args[5]);
    double seconds = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred() || !get_buffers(args, spec, 5, b))
        return NULL;
    if (steps < 0 || steps > 1000)
        return refuse(b, 5, "tighten_steps: expected 0 <= steps <= 1000");
    int made;
    Py_BEGIN_ALLOW_THREADS
    made = tighten_steps(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, (int)steps, seconds);
    Py_END_ALLOW_THREADS
    release_buffers(b, 5);
    return PyLong_FromLong(made);
}

/* continuation_proof(constants, point_constants, target, lo, hi) -> bool:
 * regions.continuation_proof on one box (regions.h). */
static PyObject *py_continuation_proof(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[5] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "point_constants", COUNT(KernelConstants), 0, 0},
        {2, "target", 9, 0, 0}, {3, "lo", 9, 0, 0}, {4, "hi", 9, 0, 0},
    };
    Py_buffer b[5];
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "continuation_proof(constants, point_constants, target, lo, hi)");
        return NULL;
    }
    if (!get_buffers(args, spec, 5, b))
        return NULL;
    int ok;
    Py_BEGIN_ALLOW_THREADS
    ok = continuation_proof(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf);
    Py_END_ALLOW_THREADS
    release_buffers(b, 5);
    return PyBool_FromLong(ok);
}

/* newton_probe(constants, target, lo, hi, iters, x, conv, seconds): search's
 * Newton probes from the midpoints of the boxes (N, 9); x (N, 9) float64 and
 * conv (N,) uint8 are filled. */
static PyObject *py_newton_probe(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[6] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "target", 9, 0, 0}, {2, "lo", 0, 0, 0},
        {3, "hi", 0, 0, 0}, {5, "x", 0, 1, 0}, {6, "conv", 0, 1, 1},
    };
    Py_buffer b[6];
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "newton_probe(constants, target, lo, hi, iters, x, conv, seconds)");
        return NULL;
    }
    long iters = PyLong_AsLong(args[4]);
    double seconds = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred() || !get_buffers(args, spec, 6, b))
        return NULL;
    Py_ssize_t cells = DOUBLES(b[2]);
    if (cells % 9 || b[3].len != b[2].len || b[4].len != b[2].len || b[5].len != cells / 9 || iters < 1 || iters > 100)
        return refuse(b, 6, "newton_probe: expected boxes (N, 9), x (N, 9), uint8 flags (N,) and 1 <= iters <= 100");
    Py_BEGIN_ALLOW_THREADS
    newton_probe(b[0].buf, b[1].buf, b[2].buf, b[3].buf, (long)(cells / 9), (int)iters, b[4].buf, b[5].buf, seconds);
    Py_END_ALLOW_THREADS
    release_buffers(b, 6);
    Py_RETURN_NONE;
}

/* solution_of(constants, elo, ehi, x, rlo, rhi, out) -> bool:
 * fastpath.solution_of; out (14,) gets the pose position (3) and quaternion
 * (4), the position bounds lo (3) and hi (3), and the orientation bound. */
static PyObject *py_solution_of(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[7] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "elo", 9, 0, 0}, {2, "ehi", 9, 0, 0}, {3, "x", 9, 0, 0},
        {4, "rlo", 9, 0, 0}, {5, "rhi", 9, 0, 0}, {6, "out", 14, 1, 0},
    };
    Py_buffer b[7];
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "solution_of(constants, elo, ehi, x, rlo, rhi, out)");
        return NULL;
    }
    if (!get_buffers(args, spec, 7, b))
        return NULL;
    double *o = b[6].buf;
    int ok = solution_of(b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, b[5].buf, o, o + 3, o + 7, o + 10, o + 13);
    release_buffers(b, 7);
    return PyBool_FromLong(ok);
}

/* ball_relation(constants, plo, phi, q, ob, position, orientation, lin, ang) -> int:
 * fastpath.ball_relation (0 inside, 1 outside, 2 boundary). */
static PyObject *py_ball_relation(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[6] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "plo", 3, 0, 0}, {2, "phi", 3, 0, 0},
        {3, "q", 4, 0, 0}, {5, "position", 3, 0, 0}, {6, "orientation", 4, 0, 0},
    };
    Py_buffer b[6];
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "ball_relation(constants, plo, phi, q, ob, position, orientation, lin, ang)");
        return NULL;
    }
    double ob = PyFloat_AsDouble(args[4]), lin = PyFloat_AsDouble(args[7]), ang = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred() || !get_buffers(args, spec, 6, b))
        return NULL;
    if (!(isfinite(lin) && lin >= 0.0 && ang >= 0.0 && ang <= PI_DOUBLE && ob >= 0.0 && ob <= PI_DOUBLE))
        return refuse(b, 6, "ball_relation: expected lin >= 0 finite, 0 <= ang <= pi and 0 <= ob <= pi");
    int r = ball_relation(b[0].buf, b[1].buf, b[2].buf, b[3].buf, ob, b[4].buf, b[5].buf, lin, ang);
    release_buffers(b, 6);
    return PyLong_FromLong(r);
}

/* The leg sets' calls (calibrated.h): sets (LS_SIZE), inputs and outputs
 * packed as calibrated.py packs them. */
enum { LS_ROT = 0, LS_Y = 18, LS_READINGS = 30, LS_ERRORS = 36, LS_INPUTS = 42 };

/* leg_sets_widening(sets, inputs, w): inputs rot lo (9), hi (9), base lo
 * (18), hi (18); w (6,) gets calibrated.widening. */
static PyObject *py_leg_sets_widening(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[3] = {{0, "sets", LS_SIZE, 0, 0}, {1, "inputs", 54, 0, 0}, {2, "w", 6, 1, 0}};
    Py_buffer b[3];
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "leg_sets_widening(sets, inputs, w)");
        return NULL;
    }
    if (!get_buffers(args, spec, 3, b))
        return NULL;
    const double *in = b[1].buf;
    ls_widening(b[0].buf, in, in + 9, in + 18, in + 36, b[2].buf);
    release_buffers(b, 3);
    Py_RETURN_NONE;
}

/* leg_sets_system(sets, inputs, point, out): inputs rot0 lo (9), hi (9),
 * y lo (6), hi (6), readings (6), errors (6); out gets f lo, hi (6 each)
 * and the Jacobian lo, hi (36 each) of calibrated._true_system. */
static PyObject *py_leg_sets_system(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[3] = {{0, "sets", LS_SIZE, 0, 0}, {1, "inputs", LS_INPUTS, 0, 0}, {3, "out", 84, 1, 0}};
    Py_buffer b[3];
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "leg_sets_system(sets, inputs, point, out)");
        return NULL;
    }
    int point = PyObject_IsTrue(args[2]);
    if (point < 0 || !get_buffers(args, spec, 3, b))
        return NULL;
    const double *in = b[1].buf;
    double *out = b[2].buf;
    ls_true_system(b[0].buf, in + LS_ROT, in + LS_ROT + 9, in + LS_Y, in + LS_Y + 6, in + LS_READINGS,
                   in + LS_ERRORS, point, out, out + 6, out + 12, out + 48);
    release_buffers(b, 3);
    Py_RETURN_NONE;
}

/* leg_sets_krawczyk(sets, inputs, k) -> bool: inputs as leg_sets_system;
 * k gets K's lo (6) and hi (6); False when calibrated._krawczyk_numpy
 * gives None. */
static PyObject *py_leg_sets_krawczyk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[3] = {{0, "sets", LS_SIZE, 0, 0}, {1, "inputs", LS_INPUTS, 0, 0}, {2, "k", 12, 1, 0}};
    Py_buffer b[3];
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "leg_sets_krawczyk(sets, inputs, k)");
        return NULL;
    }
    if (!get_buffers(args, spec, 3, b))
        return NULL;
    const double *in = b[1].buf;
    double *k = b[2].buf;
    int ok = ls_krawczyk(b[0].buf, in + LS_ROT, in + LS_ROT + 9, in + LS_Y, in + LS_Y + 6, in + LS_READINGS,
                         in + LS_ERRORS, k, k + 6);
    release_buffers(b, 3);
    return PyBool_FromLong(ok);
}

/* leg_sets_unique(constants, sets, inputs) -> bool: inputs q (4), the
 * position bounds lo (3) and hi (3), theta, readings (6), errors (6);
 * calibrated.true_pose_unique compiled (ls_unique). */
static PyObject *py_leg_sets_unique(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[3] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "sets", LS_SIZE, 0, 0}, {2, "inputs", 23, 0, 0}};
    Py_buffer b[3];
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "leg_sets_unique(constants, sets, inputs)");
        return NULL;
    }
    if (!get_buffers(args, spec, 3, b))
        return NULL;
    const double *in = b[2].buf;
    int ok = ls_unique(b[0].buf, b[1].buf, in, in + 4, in + 7, in[10], in + 11, in + 17);
    release_buffers(b, 3);
    return PyBool_FromLong(ok);
}

/* choose_variable(constants, lo, hi, depth, rounds, choice): bisection's
 * choice for the boxes (N, 9); depth and choice are float64 arrays (N,). */
static PyObject *py_choose_variable(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const BufferSpec spec[5] = {
        {0, "constants", COUNT(KernelConstants), 0, 0}, {1, "lo", 0, 0, 0}, {2, "hi", 0, 0, 0},
        {3, "depth", 0, 0, 0}, {5, "choice", 0, 1, 0},
    };
    Py_buffer b[5];
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "choose_variable(constants, lo, hi, depth, rounds, choice)");
        return NULL;
    }
    long rounds = PyLong_AsLong(args[4]);
    if (PyErr_Occurred() || !get_buffers(args, spec, 5, b))
        return NULL;
    Py_ssize_t cells = DOUBLES(b[1]);
    if (cells % 9 || b[2].len != b[1].len || b[3].len * 9 != b[1].len || b[4].len != b[3].len || rounds < 1)
        return refuse(b, 5, "choose_variable: expected boxes (N, 9), depth and choice (N,), rounds >= 1");
    Py_BEGIN_ALLOW_THREADS
    choose_variable(b[0].buf, b[1].buf, b[2].buf, b[3].buf, (long)(cells / 9), (int)rounds, b[4].buf);
    Py_END_ALLOW_THREADS
    release_buffers(b, 5);
    Py_RETURN_NONE;
}

/* hull_groups(lo, hi, labels) -> groups: hulls._hull_groups on the boxes
 * (N, d) lo, hi; labels is an int64 array (N,). */
static PyObject *py_hull_groups(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer l, h, lab;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "hull_groups(lo, hi, labels)");
        return NULL;
    }
    if (!get_doubles(args[0], &l, 0, 0, "lo"))
        return NULL;
    if (!get_doubles(args[1], &h, 0, 0, "hi")) {
        PyBuffer_Release(&l);
        return NULL;
    }
    if (PyObject_GetBuffer(args[2], &lab, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&l);
        PyBuffer_Release(&h);
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t n = lab.len / 8, cells = l.len / (Py_ssize_t)sizeof(double);
    const char *f = lab.format ? lab.format : "B";
    if (f[0] == '<' || f[0] == '=' || f[0] == '@')
        f++;
    if (lab.itemsize != 8 || (strcmp(f, "q") != 0 && strcmp(f, "l") != 0) || n < 1 || h.len != l.len || cells % n != 0 ||
        cells / n > 64) {
        PyErr_SetString(PyExc_ValueError, "hull_groups: expected boxes (N, d), d <= 64, and int64 labels (N,), N >= 1");
        goto done;
    }
    int d = (int)(cells / n);
    HullWork w;
    w.glo = PyMem_RawMalloc(sizeof(double) * (size_t)cells);
    w.ghi = PyMem_RawMalloc(sizeof(double) * (size_t)cells);
    w.parent = PyMem_RawMalloc(sizeof(int64_t) * (size_t)n);
    w.owner = PyMem_RawMalloc(sizeof(int64_t) * (size_t)n);
    w.hits = PyMem_RawMalloc(sizeof(int64_t) * (size_t)n);
    w.live = PyMem_RawMalloc(sizeof(int64_t) * (size_t)n);
    w.ids = PyMem_RawMalloc(sizeof(int64_t) * (size_t)n);
    if (w.glo && w.ghi && w.parent && w.owner && w.hits && w.live && w.ids) {
        int64_t g;
        Py_BEGIN_ALLOW_THREADS
        g = hull_groups(l.buf, h.buf, (int64_t)n, d, lab.buf, &w);
        Py_END_ALLOW_THREADS
        result = PyLong_FromLongLong(g);
    } else {
        PyErr_NoMemory();
    }
    PyMem_RawFree(w.glo);
    PyMem_RawFree(w.ghi);
    PyMem_RawFree(w.parent);
    PyMem_RawFree(w.owner);
    PyMem_RawFree(w.hits);
    PyMem_RawFree(w.live);
    PyMem_RawFree(w.ids);
done:
    PyBuffer_Release(&l);
    PyBuffer_Release(&h);
    PyBuffer_Release(&lab);
    return result;
}

/* The outward steps on every element of a buffer, for the test of the
 * bit-pattern nextafter against numpy's. */
static PyObject *py_outward(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer x, up, down;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "outward(x, up, down)");
        return NULL;
    }
    if (!get_doubles(args[0], &x, 0, 0, "x"))
        return NULL;
    Py_ssize_t n = x.len / (Py_ssize_t)sizeof(double);
    if (!get_doubles(args[1], &up, n, 1, "up")) {
        PyBuffer_Release(&x);
        return NULL;
    }
    if (!get_doubles(args[2], &down, n, 1, "down")) {
        PyBuffer_Release(&x);
        PyBuffer_Release(&up);
        return NULL;
    }
    const double *xs = x.buf;
    for (Py_ssize_t i = 0; i < n; i++) {
        ((double *)up.buf)[i] = rd_up(xs[i]);
        ((double *)down.buf)[i] = rd_down(xs[i]);
    }
    PyBuffer_Release(&x);
    PyBuffer_Release(&up);
    PyBuffer_Release(&down);
    Py_RETURN_NONE;
}

static int add_entry(PyObject *list, const char *name, size_t offset, int n)
{
    PyObject *t = Py_BuildValue("(snn)", name, (Py_ssize_t)(offset / sizeof(double)), (Py_ssize_t)n);
    if (!t)
        return 0;
    int r = PyList_Append(list, t);
    Py_DECREF(t);
    return r == 0;
}

static PyObject *py_layout(PyObject *self, PyObject *unused)
{
    PyObject *c = PyList_New(0), *i = PyList_New(0), *o = PyList_New(0);
    int ok = c && i && o;
#define ADD_C(name, n) ok = ok && add_entry(c, #name, offsetof(KernelConstants, name), n);
#define ADD_I(name, n) ok = ok && add_entry(i, #name, offsetof(KernelInputs, name), n);
#define ADD_O(name, n) ok = ok && add_entry(o, #name, offsetof(KernelOutputs, name), n);
    KERNEL_CONSTANTS(ADD_C)
    KERNEL_INPUTS(ADD_I)
    KERNEL_OUTPUTS(ADD_O)
#undef ADD_C
#undef ADD_I
#undef ADD_O
    PyObject *d = ok ? Py_BuildValue("{sOsOsO}", "constants", c, "inputs", i, "outputs", o) : NULL;
    Py_XDECREF(c);
    Py_XDECREF(i);
    Py_XDECREF(o);
    return d;
}

static PyMethodDef methods[] = {
    {"certify_fast_path", (PyCFunction)(void (*)(void))py_certify_fast_path, METH_FASTCALL,
     "certify_fast_path(constants, inputs, outputs) -> decision code (fastpath.h)"},
    {"newton", (PyCFunction)(void (*)(void))py_newton, METH_FASTCALL,
     "newton(constants, target, x) -> converged; x is updated in place"},
    {"hc4", (PyCFunction)(void (*)(void))py_hc4, METH_FASTCALL,
     "hc4(coef, anchor_lo, anchor_hi, rhs_lo, rhs_hi, lo, hi, unit, passes, tol, seconds): contract in place"},
    {"shared_contract", (PyCFunction)(void (*)(void))py_shared_contract, METH_FASTCALL,
     "shared_contract(rows, rhs_lo, rhs_hi, anchor_lo, anchor_hi, lo, hi): contract in place"},
    {"point_search", (PyCFunction)(void (*)(void))py_point_search, METH_FASTCALL,
     "search.branch_and_prune, compiled: one call for a whole point search (csrc/search.h)"},
    {"krawczyk_batch", (PyCFunction)(void (*)(void))py_krawczyk_batch, METH_FASTCALL,
     "krawczyk_batch(constants, rhs_lo, rhs_hi, lo, hi, klo, khi, unique, seconds)"},
    {"gauss_seidel", (PyCFunction)(void (*)(void))py_gauss_seidel, METH_FASTCALL,
     "gauss_seidel(constants, rhs_lo, rhs_hi, lo, hi): one interval Gauss-Seidel step on each box, in place"},
    {"quadratic_krawczyk", (PyCFunction)(void (*)(void))py_quadratic_krawczyk, METH_FASTCALL,
     "quadratic_krawczyk(constants, rhs_lo, rhs_hi, lo, hi, mid, c, klo, khi) -> bool"},
    {"tighten_steps", (PyCFunction)(void (*)(void))py_tighten_steps, METH_FASTCALL,
     "tighten_steps(constants, rhs_lo, rhs_hi, lo, hi, steps, seconds) -> steps made"},
    {"continuation_proof", (PyCFunction)(void (*)(void))py_continuation_proof, METH_FASTCALL,
     "continuation_proof(constants, point_constants, target, lo, hi) -> bool"},
    {"newton_probe", (PyCFunction)(void (*)(void))py_newton_probe, METH_FASTCALL,
     "newton_probe(constants, target, lo, hi, iters, x, conv, seconds)"},
    {"solution_of", (PyCFunction)(void (*)(void))py_solution_of, METH_FASTCALL,
     "solution_of(constants, elo, ehi, x, rlo, rhi, out) -> bool"},
    {"ball_relation", (PyCFunction)(void (*)(void))py_ball_relation, METH_FASTCALL,
     "ball_relation(constants, plo, phi, q, ob, position, orientation, lin, ang) -> int"},
    {"leg_sets_widening", (PyCFunction)(void (*)(void))py_leg_sets_widening, METH_FASTCALL,
     "leg_sets_widening(sets, inputs, w)"},
    {"leg_sets_system", (PyCFunction)(void (*)(void))py_leg_sets_system, METH_FASTCALL,
     "leg_sets_system(sets, inputs, point, out)"},
    {"leg_sets_krawczyk", (PyCFunction)(void (*)(void))py_leg_sets_krawczyk, METH_FASTCALL,
     "leg_sets_krawczyk(sets, inputs, k) -> bool"},
    {"leg_sets_unique", (PyCFunction)(void (*)(void))py_leg_sets_unique, METH_FASTCALL,
     "leg_sets_unique(constants, sets, inputs) -> bool"},
    {"choose_variable", (PyCFunction)(void (*)(void))py_choose_variable, METH_FASTCALL,
     "choose_variable(constants, lo, hi, depth, rounds, choice)"},
    {"hull_groups", (PyCFunction)(void (*)(void))py_hull_groups, METH_FASTCALL,
     "hull_groups(lo, hi, labels) -> number of groups (labels filled in)"},
    {"outward", (PyCFunction)(void (*)(void))py_outward, METH_FASTCALL,
     "outward(x, up, down): the kernel's outward steps of every element"},
    {"layout", py_layout, METH_NOARGS, "{'constants'|'inputs'|'outputs': [(name, offset, count), ...]}"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernel", "The compiled twins of the numpy references (see gough_dk_ros/native/__init__.py).", -1, methods,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m && PyModule_AddStringConstant(m, "COMPILER", __VERSION__) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
