"""The compiled kernel against its numpy reference, and the built binary.

- the built extension holds no fused multiply-add (the rounding lemmas
  assume one rounding per operation) and exports what the binding needs;
- its bit-pattern outward step equals ``numpy.nextafter`` on every edge case;
- on thousands of random cases (robots exact and uncertain, Gough and 3-2-1,
  balls small and large, centres near and far, readings in and out of the
  stroke) the compiled fast path decides as the numpy one does, with the
  same proofs, and the enclosures agree to the float noise of the Newton
  estimate (the two solve the same float Newton in another order);
- ``certify`` gives the same verdicts through both paths;
- a missing extension warns once and the package runs the numpy path.

Soundness itself is tested by the whole suite, which ``scripts/test`` runs
once with the kernel and once with ``GOUGH_DK_KERNEL=0``.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import math
from fractions import Fraction
import platform
import re
import shutil
import subprocess
import sys
import time
import types
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gough_dk_ros import InputError, Pose, Verdict, default_robot, inverse_kinematics, make_pose, native
from gough_dk_ros.bisection import _choose_compiled, _choose_numpy
from gough_dk_ros.contractors import _hc4, _hc4_compiled, _shared_compiled, _shared_numpy
from gough_dk_ros.search import (
    CONSISTENCIES, SearchSettings, _krawczyk_compiled, _krawczyk_numpy, _probe_compiled, _probe_numpy, branch_and_prune,
    found_from_analysis,
)
from gough_dk_ros.existence import analyse, gauss_seidel, newton
from gough_dk_ros.fastpath import Decision, _solution_numpy, certify_fast_path, solution_of
from gough_dk_ros.interval import Interval
from gough_dk_ros.kinematics import rotation_enclosure
from gough_dk_ros.robot.leg_sets import LegSet
from gough_dk_ros import rounding as rd
from gough_dk_ros.kinematics import orientation_bound
from gough_dk_ros.robot import (
    GRANDON_321_READINGS, PLANAR_66_POSE, Robot, canonical_triangle, grandon_321, planar_66_instance,
    random_planar_robot,
)
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.trilateration import solve_321

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too

built = pytest.mark.skipif(native._kernel is None, reason="the compiled kernel is not built")

TOL = 2.0**-40
"""Largest difference (m, or unitless for rotations) between the compiled
and the numpy enclosures: about 1e-12, the float noise of the Newton
estimate near a singularity (condition number times round-off); the bounds
themselves are each rounded outward."""


# -- the binary ---------------------------------------------------------------------


def test_the_kernel_is_built() -> None:
    """The README install builds it; CI must not silently run without it."""
    assert native._kernel is not None, native.status()


@built
def test_built_extension_has_no_fused_multiply_add() -> None:
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump is not installed")
    so = native._kernel.__file__
    asm = subprocess.run([objdump, "-d", so], capture_output=True, text=True, check=True).stdout
    # the disassembly is real: the kernel's functions and its float arithmetic are there
    assert "<certify_fast_path>:" in asm and "<newton>:" in asm
    if platform.machine() in ("x86_64", "AMD64", "i686"):
        assert re.search(r"\bmulsd\b", asm) and re.search(r"\baddsd\b", asm)
    fma = re.findall(r"\bv?f(?:n)?m(?:add|sub)\w*", asm)
    assert not fma, f"{len(fma)} fused multiply-add instructions in {so}: {sorted(set(fma))}"


@built
def test_outward_steps_equal_nextafter_bit_for_bit() -> None:
    tiny, big = 5e-324, np.finfo(float).max
    edge = [0.0, -0.0, tiny, -tiny, 2 * tiny, -2 * tiny, 2.0**-1022, -(2.0**-1022), np.nextafter(2.0**-1022, 0),
            1.0, -1.0, np.nextafter(1.0, 0), big, -big, np.inf, -np.inf, 1e-300, -1e300, 0.1, -0.1]
    x = np.concatenate([edge, np.random.default_rng(0).standard_normal(2000) * 10.0 ** np.random.default_rng(1).uniform(-320, 300, 2000)])
    up, down = np.empty_like(x), np.empty_like(x)
    native._kernel.outward(x, up, down)
    with np.errstate(over="ignore"):
        assert (up.view(np.int64) == np.nextafter(x, np.inf).view(np.int64)).all()
        assert (down.view(np.int64) == np.nextafter(x, -np.inf).view(np.int64)).all()


@built
def test_layout_is_filled_by_name() -> None:
    s = DKSolver(default_robot(), compiled=True)
    names = [e[0] for e in native._LAYOUT["constants"]]
    assert len(names) == len(set(names)) and s._compiled.constants.size == native._N_CONST


@built
def test_bad_buffers_are_refused() -> None:
    s = DKSolver(default_robot(), compiled=True)
    with pytest.raises(ValueError, match="outputs"):
        native._kernel.certify_fast_path(s._compiled.constants, np.zeros(21), np.zeros(3))
    with pytest.raises(ValueError, match="inputs"):
        native._kernel.certify_fast_path(s._compiled.constants, np.zeros(21, np.float32), np.zeros(400))
    with pytest.raises(TypeError):
        native._kernel.certify_fast_path(s._compiled.constants, np.zeros(21))
    # the batch calls: wrong shapes, a wrong flag type, a count out of range
    k, t, box, x, conv = s._compiled.constants, np.zeros(9), np.zeros((2, 9)), np.zeros((2, 9)), np.zeros(2, np.uint8)
    probe = native._kernel.newton_probe
    with pytest.raises(ValueError, match="newton_probe"):
        probe(k, t, box, np.zeros((3, 9)), 6, x, conv, 1.0)
    with pytest.raises(ValueError, match="iters"):
        probe(k, t, box, box, 0, x, conv, 1.0)
    with pytest.raises(ValueError, match="conv: expected a uint8"):
        probe(k, t, box, box, 6, x, np.zeros(2), 1.0)
    with pytest.raises(ValueError, match="target"):
        probe(k, np.zeros(3), box, box, 6, x, conv, 1.0)
    with pytest.raises(ValueError, match="krawczyk_batch"):
        native._kernel.krawczyk_batch(k, t, t, box, box, x, x, np.zeros(3, np.uint8), 1.0)
    with pytest.raises(ValueError, match="choose_variable"):
        native._kernel.choose_variable(k, box, box, np.zeros(2), 0, np.zeros(2))
    probe(k, t, box, box, 6, x, conv, 1.0)  # and the right call runs


# -- random cases ---------------------------------------------------------------------


def _robots(rng):
    """(robot, home pose) pairs: exact and uncertain, Gough and 3-2-1."""
    d = default_robot()
    out = [(d, make_pose([0, 0, 0.512414])), (planar_66_instance(), make_pose(*PLANAR_66_POSE))]
    out += [(random_planar_robot(rng), make_pose([0, 0, 0.65])) for _ in range(3)]
    tol = np.full((6, 3), 3e-5)
    out.append((dataclasses.replace(d, base_tolerance=tol, platform_tolerance=tol, name="uncertain"), make_pose([0.005, 0, 0.515])))
    base = [[0, 0, 0], [0.9841, 0, 0], [0.4036, 1.1498, 0], [1.7279, 1.2767, 0.0284], [1.5687, 1.2051, 0.1097], [0.8738, 0.4086, 0.1524]]
    tri = canonical_triangle(1.1017852420638357, 1.2608187346756694, 1.174983375089277)
    r321 = Robot(architecture="3-2-1", base_points=base, platform_points=tri[[0, 0, 0, 1, 1, 2]],
                 leg_range=[[0.05, 4.0]] * 6, sensor_error=[1e-5] * 6, name="321_points")
    out.append((r321, make_pose([0.5, 0.5, 1.0])))
    g = grandon_321()
    pd = np.asarray(g.platform_distances).mean(axis=1)
    x0 = solve_321(np.asarray(g.base_points)[None], np.asarray(GRANDON_321_READINGS)[None], pd[None])[0, 0].ravel()
    out.append((g, DKSolver(g, compiled=False).form.x_to_pose(x0)))
    return out


def _draw(rng, robot, home):
    """A random sample: truth near home, readings in the error box (some
    with zero errors, some with a leg far out of range), a ball around a
    centre near (sometimes outside) the truth."""
    rot = Rotation.from_quat(home.orientation)
    truth = make_pose(home.position + rng.uniform(-0.03, 0.03, 3),
                      (Rotation.from_rotvec(rng.uniform(-0.1, 0.1, 3)) * rot).as_quat())
    errs = robot.sensor_error * rng.choice([0.0, 0.5, 1.0, 3.0])
    reads = inverse_kinematics(robot, truth) + errs * rng.uniform(-1, 1, 6)
    if rng.random() < 0.03:
        reads[rng.integers(6)] += rng.choice([-0.2, 0.5, 5.0])
    lin, ang = 10 ** rng.uniform(-4, -1.5), 10 ** rng.uniform(-4, -1.3)
    off = rng.uniform(-1, 1, 3) * lin * (3.0 if rng.random() < 0.2 else 0.5)
    turn = Rotation.from_rotvec(rng.uniform(-1, 1, 3) * ang * 0.3)
    center = make_pose(truth.position + off, (turn * Rotation.from_quat(truth.orientation)).as_quat())
    return truth, reads, errs, center, lin, ang


def _close(a, b, what) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    d = np.abs(a - b)
    assert (d <= TOL).all() or np.array_equal(a, b), f"{what}: differ by {d.max():.3g}"


def _same_interval(a, b, what) -> None:
    _close(a.lo, b.lo, what + " lo")
    _close(a.hi, b.hi, what + " hi")


@built
def test_compiled_fast_path_matches_the_numpy_reference_on_random_cases() -> None:
    rng = np.random.default_rng(20261216)
    pairs = [(r, DKSolver(r, compiled=True), home) for r, home in _robots(rng)]
    seen = collections.Counter()
    for _ in range(3000):
        robot, s, home = pairs[rng.integers(len(pairs))]
        _, reads, errs, center, lin, ang = _draw(rng, robot, home)
        try:
            r, e = s._readings(reads, errs)
        except InputError:
            seen["refused"] += 1
            continue
        try:
            ref = certify_fast_path(s.form, r, e, center, lin, ang, s._krawczyk_steps)
        except InputError as exc:
            with pytest.raises(InputError, match=re.escape(str(exc))):
                s._compiled(r, e, center, lin, ang)
            seen["beyond the model"] += 1
            continue
        got = s._compiled(r, e, center, lin, ang)
        seen[got.decision.name] += 1
        assert got.decision is ref.decision and got.leg == ref.leg
        if got.decision is not Decision.UNIQUE:  # the compiled path keeps them only where a search follows
            _same_interval(got.rhs, ref.rhs, "rhs")
            if ref.box is not None:
                _same_interval(got.box, ref.box, "box")
        assert (got.found is None) == (ref.found is None)
        if ref.found is not None:
            g, f = got.found, ref.found
            assert (g.existence_proof, g.uniqueness_proof) == (f.existence_proof, f.uniqueness_proof)
            _close(g.x, f.x, "Newton estimate")
            _same_interval(g.existence, f.existence, "existence")
            assert len(g.regions) == len(f.regions)
            for gr, fr in zip(g.regions, f.regions):
                _same_interval(gr, fr, "uniqueness cube")
        if ref.solution is not None:
            g, f = got.solution, ref.solution
            _close(g.position_bounds, f.position_bounds, "position bounds")
            _close(g.orientation_bound, f.orientation_bound, "orientation bound")
            _close(g.pose.position, f.pose.position, "pose")
            _close(g.pose.orientation, f.pose.orientation, "orientation")
            assert g.certificate.existence_proof is f.certificate.existence_proof
    # every branch of the fast path was exercised
    for d in Decision:
        assert seen[d.name] >= 5, seen
    assert seen["beyond the model"] >= 1, seen


@built
def test_certify_verdicts_agree_through_both_paths() -> None:
    rng = np.random.default_rng(7)
    # Grandon's example is left to the fast-path test: its regions are
    # centimetres wide, so every certify searches for seconds.
    robots = [(r, home) for r, home in _robots(rng) if r.name != "grandon_321"]
    verdicts = collections.Counter()
    for robot, home in robots:
        comp, ref = DKSolver(robot, compiled=True), DKSolver(robot, compiled=False)
        for _ in range(25):
            truth, reads, errs, center, lin, ang = _draw(rng, robot, home)
            try:
                b = ref.certify(reads, errs, center=center, linear_radius=lin, angular_radius=ang, budget_s=30)
            except InputError as exc:
                with pytest.raises(InputError, match=re.escape(str(exc))):
                    comp.certify(reads, errs, center=center, linear_radius=lin, angular_radius=ang, budget_s=30)
                continue
            a = comp.certify(reads, errs, center=center, linear_radius=lin, angular_radius=ang, budget_s=30)
            verdicts[a.status] += 1
            assert a.status is b.status and a.proofs == b.proofs and a.complete == b.complete, (a.reason, b.reason)
            assert len(a.solutions) == len(b.solutions)
            for sa, sb in zip(a.solutions, b.solutions):
                _close(sa.position_bounds, sb.position_bounds, "position bounds")
    assert verdicts[Verdict.UNIQUE] > 50 and verdicts[Verdict.NONE] > 5, verdicts


@built
def test_compiled_newton_matches_numpy_newton() -> None:
    rng = np.random.default_rng(3)
    s = DKSolver(planar_66_instance(), compiled=True)
    truth = make_pose(*PLANAR_66_POSE)
    target = s.form.rhs(inverse_kinematics(s.robot, truth), np.zeros(6)).mid()
    converged = 0
    for _ in range(500):
        x0 = s.form.pose_to_x(truth) + rng.uniform(-0.05, 0.05, 9)
        xc, okc = s._compiled.newton(target, x0)
        xn, okn = newton(s.form, target, x0)
        assert okc == okn
        if okc:
            converged += 1
            _close(xc, xn, "Newton")
    assert converged > 400


# -- the contractors ------------------------------------------------------------------


def _exact_rhs(form, x: np.ndarray) -> Interval:
    """Right-hand sides of every HC4 equation, each the two doubles around
    its exact value at ``x`` (Fractions; anchors at their lower ends, inside
    their boxes): ``x`` is then an exact solution of the system."""
    xs = [Fraction(v) for v in x]
    values = []
    for c_e, a_e in zip(form.hc4_coef, form.hc4_anchor_iv.lo):
        offsets = [sum(Fraction(c_e[k]) * xs[3 * k + j] for k in range(3)) - Fraction(a_e[j]) for j in range(3)]
        values.append(float(sum(u * u for u in offsets)))  # float(Fraction) is correctly rounded
    v = np.array(values)
    return Interval._raw(np.nextafter(v, -np.inf), np.nextafter(v, np.inf))


def _exact_or_drawn(rng, form, robot, home):
    """``(x, exact, r)``: a pose near home and, half of the time, the
    right-hand sides of every HC4 equation exact at it (:func:`_exact_rhs`),
    else those of a random reading (``r`` None when it is refused)."""
    truth, reads, errs, *_ = _draw(rng, robot, home)
    x = form.pose_to_x(truth)
    if rng.random() < 0.5:
        return x, True, _exact_rhs(form, x)
    try:
        return x, False, form.hc4_rhs(form.rhs(reads, errs))
    except InputError:
        return x, False, None


def _boxes(rng, x: np.ndarray, n: int, around: bool):
    """``n`` random boxes near ``x`` (all containing it when ``around``),
    half-widths from 1e-7 to 0.3, and when not ``around`` a few empty,
    huge or unbounded ones."""
    w = 10 ** rng.uniform(-7, -0.5, (n, 1)) * rng.uniform(0.2, 1.0, (n, 9))
    shift = rng.uniform(-0.9, 0.9, (n, 9)) * w * (1.0 if around else rng.choice([0.5, 3.0], (n, 1)))
    lo, hi = x - w + shift, x + w + shift
    if not around:
        lo[0, 3], hi[0, 3] = 1.0, 0.0  # an empty component
        lo[1], hi[1] = -1e300, 1e300
        lo[2, :3], hi[2, :3] = -np.inf, np.inf
    return lo, hi


def _beside(rng, x: np.ndarray, top: float, shifts) -> tuple[np.ndarray, np.ndarray]:
    """40 random boxes near ``x``: half-widths from 1e-6 to ``10**top``,
    centres moved by up to one of ``shifts`` times the half-width (inside
    and beside ``x``)."""
    w = 10 ** rng.uniform(-6, top, (40, 1)) * rng.uniform(0.3, 1, (40, 9))
    shift = rng.uniform(-1, 1, (40, 9)) * w * rng.choice(shifts, (40, 1))
    return x - w + shift, x + w + shift


def _agree(got: np.ndarray, want: np.ndarray, rel: float) -> bool:
    """Equal within ``rel`` relative to ``1 + |want|``, or identical (inf and NaN included)."""
    return bool((np.abs(got - want) <= rel * (1 + np.abs(want))).all() or np.array_equal(got, want))


@built
def test_compiled_hc4_equals_the_numpy_reference_on_random_boxes() -> None:
    """The same bounds, exactly (the twin runs the same operations), on
    every robot of the random cases, for thousands of boxes; and on exact
    solutions (Fractions) neither loses the solution."""
    rng = np.random.default_rng(91)
    ext = native._kernel
    boxes = emptied = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(30):
            x, exact, r = _exact_or_drawn(rng, form, robot, home)
            if r is None:
                continue
            lo, hi = _boxes(rng, x, 40, around=exact)
            for passes, tol in ((1, 0.0), (3, 0.0), (12, 1e-3)):
                with np.errstate(all="ignore"):
                    want = _hc4(form, r, lo, hi, passes, tol)
                got = _hc4_compiled(ext, form, r, lo, hi, passes, tol)
                assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), (robot.name, passes)
                if exact:
                    assert ((got[0] <= x) & (x <= got[1])).all(), robot.name
                boxes += len(lo)
                emptied += int((got[0] > got[1]).any(axis=1).sum())
    assert boxes > 20_000 and 0 < emptied < boxes, (boxes, emptied)


@built
def test_compiled_shared_point_contractor_matches_the_numpy_reference() -> None:
    """contractors.shared_contract (the equations of legs sharing a point),
    compiled, on thousands of boxes of every robot: the same operations in
    the same order, so the same bounds up to the order numpy sums three
    terms in (Lemma 2 holds for any order)."""
    rng = np.random.default_rng(23)
    boxes = moved = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(30):
            truth, reads, errs, *_ = _draw(rng, robot, home)
            try:
                rows = form.shared_rows(form.rhs(reads, errs))
            except InputError:
                continue
            if rows is None:
                break
            x = form.pose_to_x(truth)
            lo, hi = _beside(rng, x, -0.5, [0.3, 1.5])
            with np.errstate(all="ignore"):
                want = _shared_numpy(form, rows, lo, hi)
            got = _shared_compiled(native._kernel, form, rows, lo, hi)
            for g, w_ in zip(got, want):
                assert _agree(g, w_, TOL), robot.name
            boxes += len(lo)
            moved += int(((want[0] > lo) | (want[1] < hi)).any(axis=1).sum())
    assert boxes > 5000 and moved > 0.1 * boxes, (boxes, moved)


@built
def test_compiled_krawczyk_batch_matches_the_numpy_reference() -> None:
    """The search's Krawczyk test: the same proofs on thousands of small
    boxes near solutions (inside and beside them), and K(X) within the float
    noise of the approximate inverse C (each K(X) is an enclosure for any C;
    the two compute C in another order)."""
    rng = np.random.default_rng(17)
    boxes = proved = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(25):
            truth, reads, errs, *_ = _draw(rng, robot, home)
            try:
                rhs = form.rhs(reads, errs)
            except InputError:
                continue
            x = form.pose_to_x(truth)
            lo, hi = _beside(rng, x, -1.5, [0.3, 1.5])
            with np.errstate(all="ignore"):
                want = _krawczyk_numpy(form, rhs, lo, hi)
            got = _krawczyk_compiled(native._kernel, form, rhs, lo, hi)
            assert np.array_equal(got[2], want[2]), robot.name
            for g, w_ in ((got[3].lo, want[3].lo), (got[3].hi, want[3].hi), (got[0], want[0]), (got[1], want[1])):
                assert _agree(g, w_, 1e-9), robot.name
            boxes += len(lo)
            proved += int(want[2].sum())
    assert boxes > 7000 and 0.05 * boxes < proved < 0.9 * boxes, (boxes, proved)


@built
def test_compiled_newton_probe_matches_the_numpy_reference() -> None:
    """The search's batched Newton probes (float estimates that seed the
    existence tests): on thousands of boxes of every robot, near solutions
    and far from them, the same boxes converge, to the same points within
    the float noise of the two solves (elimination against LAPACK)."""
    rng = np.random.default_rng(31)
    boxes = converged = differ = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(25):
            truth, reads, errs, *_ = _draw(rng, robot, home)
            try:
                target = form.rhs(reads, errs).mid()
            except InputError:
                continue
            x = form.pose_to_x(truth)
            lo, hi = _beside(rng, x, -0.7, [0.3, 1.5, 4.0])
            lo[0], hi[0] = -np.inf, np.inf  # a midpoint that is not finite
            lo[1], hi[1] = x - 1e300, x + 1e300
            for iters in (2, 6):
                xn, cn = _probe_numpy(form, target, lo, hi, iters)
                xc, cc = _probe_compiled(native._kernel, form, target, lo, hi, iters)
                both = cn & cc
                assert _agree(xc[both], xn[both], 1e-8), robot.name
                assert not (cn[:2] | cc[:2]).any(), robot.name
                boxes += len(lo)
                converged += int(both.sum())
                differ += int((cn != cc).sum())
    # a flag may differ only where the last step sits at the 1e-10 threshold
    assert boxes > 14_000 and 0.3 * boxes < converged < 0.9 * boxes and differ <= 0.002 * boxes, (boxes, converged, differ)


@built
def test_compiled_solution_matches_the_numpy_reference() -> None:
    """fastpath.solution_of (the result of a certified solution the search
    found): the same pose estimate, position bounds and orientation bound
    within the float noise (the mean-value bound included), on solutions of
    every robot, with the Newton point inside and outside the existence box."""
    rng = np.random.default_rng(37)
    compared = tighter = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(30):
            truth, reads, errs, *_ = _draw(rng, robot, home)
            try:
                rhs = form.rhs(reads, errs)
            except InputError:
                continue
            f = found_from_analysis(analyse(form, rhs, form.pose_to_x(truth)))
            if f is None:
                continue
            if rng.random() < 0.3:
                f = dataclasses.replace(f, x=f.x + 1.0)  # the estimate then comes from the box's midpoint
            got, want = solution_of(form, f, rhs), _solution_numpy(form, f, rhs)
            _close(got.pose.position, want.pose.position, "position")
            _close(got.pose.orientation, want.pose.orientation, "orientation")
            _close(got.position_bounds, want.position_bounds, "bounds")
            assert abs(got.orientation_bound - want.orientation_bound) <= TOL * (1 + want.orientation_bound)
            compared += 1
            pos, rot = form.pose_enclosure(f.existence)
            tighter += want.orientation_bound < 0.9 * orientation_bound(want.pose.orientation, rot)
    assert compared > 150 and tighter > 50, (compared, tighter)


@built
def test_compiled_bisection_choice_matches_the_numpy_reference() -> None:
    """The smear choice (float, but it shapes the search): the same variable
    on thousands of boxes of every robot, thin and wide, at every depth."""
    rng = np.random.default_rng(29)
    boxes = 0
    chosen = collections.Counter()
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        for _ in range(25):
            x = form.pose_to_x(_draw(rng, robot, home)[0])
            w = 10 ** rng.uniform(-6, 0, (40, 1)) * rng.uniform(0.01, 1, (40, 9))
            lo, hi = x - w, x + w * rng.uniform(0.5, 1, (40, 9))
            depth = rng.integers(0, 12, 40)
            want = _choose_numpy(form, lo, hi, depth, 4)
            assert np.array_equal(_choose_compiled(native._kernel, form, lo, hi, depth, 4), want), robot.name
            boxes += len(lo)
            chosen.update(want.tolist())
    assert boxes >= 8000 and len(chosen) == 9, chosen


@built
def test_compiled_gauss_seidel_matches_the_numpy_reference() -> None:
    """existence.gauss_seidel and its twin: on exact solutions (Fractions)
    neither loses the solution; elsewhere the same boxes emptied and the
    same bounds but for the float noise of the preconditioner (the two
    invert J(m) in another order), on thousands of boxes of every robot."""
    rng = np.random.default_rng(53)
    ext = native._kernel
    boxes = emptied = narrowed = 0
    for robot, home in _robots(rng):
        form = DKSolver(robot, compiled=False).form
        consts = native.constants(form)
        for _ in range(30):
            x, exact, r = _exact_or_drawn(rng, form, robot, home)
            if r is None:
                continue
            r = Interval._raw(r.lo[:9], r.hi[:9])  # the system's own nine
            lo, hi = _beside(rng, x, -1.0, (0.0, 0.5, 1.0, 3.0) if not exact else (0.0, 0.5))
            with np.errstate(all="ignore"):
                want = gauss_seidel(form, r, lo, hi)
            got = np.array(lo), np.array(hi)
            ext.gauss_seidel(consts, r.lo, r.hi, *got)
            gone, gone_ref = (got[0] > got[1]).any(axis=1), (want[0] > want[1]).any(axis=1)
            assert np.array_equal(gone, gone_ref), robot.name
            live = ~gone
            assert _agree(got[0][live], want[0][live], 1e-9) and _agree(got[1][live], want[1][live], 1e-9), robot.name
            if exact:
                assert ((got[0] <= x) & (x <= got[1])).all(), robot.name
                assert ((want[0] <= x) & (x <= want[1])).all(), robot.name
            boxes += len(lo)
            emptied += int(gone.sum())
            narrowed += int(((got[1] - got[0]) < 0.99 * (hi - lo)).any(axis=1)[live].sum())
    assert boxes > 8000 and 0 < emptied < boxes and narrowed > boxes // 10, (boxes, emptied, narrowed)


def _search_case(rng, robot, home, form):
    """A certify search certify would run: a ball of 10–50 mm and
    0.01–0.05 rad around a centre near the truth (the gaps' balls and
    larger), the fast path's pre-certified solution included; or None
    when the fast path decides it."""
    truth, reads, errs, center, *_ = _draw(rng, robot, home)
    lin, ang = rng.uniform(0.01, 0.05), rng.uniform(0.01, 0.05)
    try:
        with np.errstate(all="ignore"):
            fp = certify_fast_path(form, reads, errs, center, lin, ang, 1)
    except InputError:
        return None
    if fp.decision is not Decision.SEARCH:
        return None
    return fp.rhs, fp.box, [] if fp.found is None else [fp.found]


def _same_outcome(a, b, what) -> None:
    """Equal verdict material: solutions (their enclosures within the float
    noise), unresolved boxes, unproved regions, ambiguity, time-out."""
    assert (len(a.found), a.n_unresolved, len(a.unproved), a.ambiguous, a.timed_out) == (
        len(b.found), b.n_unresolved, len(b.unproved), b.ambiguous, b.timed_out), what
    key = lambda f: tuple(f.x.round(6))  # noqa: E731
    for fa, fb in zip(sorted(a.found, key=key), sorted(b.found, key=key)):
        assert (fa.existence_proof, fa.uniqueness_proof) == (fb.existence_proof, fb.uniqueness_proof), what
        _same_interval(fa.existence, fb.existence, what + " existence")


@built
@pytest.mark.skipif(native.disabled(), reason="the compiled search is turned off (GOUGH_DK_KERNEL=0)")
@pytest.mark.parametrize("consistency, searches, least_boxes", [("2B", 1000, 10_000), ("3B", 300, 300)])
def test_compiled_point_search_matches_the_numpy_loop_on_random_balls(consistency, searches, least_boxes) -> None:
    """search.branch_and_prune, compiled (native/csrc/search.c) against the numpy
    loop (prune with PointEnds), with 2B and with 3B (contractors.shave): on
    a thousand (3B: 300) certify searches of every robot, and solve_all on
    three, the same solutions, unresolved boxes and time-outs; the box
    counts are equal too (the two run the same phases in the same order),
    but for a handful where a probe's float noise decides a threshold."""
    rng = np.random.default_rng(17)
    robots = [(r, home, DKSolver(r, compiled=False).form) for r, home in _robots(rng) if r.name != "grandon_321"]
    searched, boxes, other_count, found = 0, collections.Counter(), 0, collections.Counter()
    settings_ = SearchSettings(max_boxes=3000, consistency=consistency)
    while searched < searches:
        robot, home, form = robots[rng.integers(len(robots))]
        case = _search_case(rng, robot, home, form)
        if case is None:
            continue
        rhs, box, pre = case
        got = branch_and_prune(form, rhs, box, found=list(pre), settings=settings_)
        with native.reference_only():
            want = branch_and_prune(form, rhs, box, found=list(pre), settings=settings_)
        _same_outcome(got, want, robot.name)
        other_count += got.boxes != want.boxes
        boxes[robot.name] += got.boxes
        found[len(got.found)] += 1
        searched += 1
    # solve_all on the default robot (at a generic pose: some of its assembly
    # modes at the symmetric home cannot be certified), planar_66 and a
    # random planar robot
    generic = make_pose([0.01, 0.01, 0.56], Rotation.from_euler("xyz", np.radians([10, -5, 15])).as_quat())
    for (robot, home, form), pose in zip(robots[:3], (generic, None, None)):
        rhs = form.rhs(inverse_kinematics(robot, pose or home), robot.sensor_error)
        filt = DKSolver(robot, compiled=False).filters(rhs, above_base=True, joint_limits=False)
        full = SearchSettings().global_search() if consistency == "3B" else SearchSettings()  # solve_all's 3B, and 2B
        got = branch_and_prune(form, rhs, form.search_domain(rhs), filt=filt, settings=full)
        with native.reference_only():
            want = branch_and_prune(form, rhs, form.search_domain(rhs), filt=filt, settings=full)
        _same_outcome(got, want, robot.name + " solve_all")
        assert got.complete and len(got.found) >= 2, robot.name
        other_count += got.boxes != want.boxes
    assert other_count <= 10, other_count
    assert sum(boxes.values()) > least_boxes and found[1] > searches // 2, (boxes, found)


@built
@pytest.mark.parametrize("consistency, per_robot", [("2B", 25), ("3B", 10)])
def test_the_compiled_search_keeps_exact_solutions(consistency, per_robot) -> None:
    """A pose whose right-hand sides are the two doubles around their exact
    values (Fractions) is an exact solution: the compiled search, 2B or 3B,
    never excludes it. It lies in a certified existence box, an unresolved
    box or an unprovable region, over boxes of 1–100 mm around it (and
    around a centre beside it)."""
    rng = np.random.default_rng(71)
    kept = collections.Counter()
    for robot, home in _robots(rng):
        form = copy.copy(DKSolver(robot, compiled=False).form)
        for _ in range(per_robot):
            x = form.pose_to_x(_draw(rng, robot, home)[0])
            exact = _exact_rhs(form, x)
            form.__dict__.pop("_search_tables", None)
            object.__setattr__(form, "extra_dist2", Interval._raw(exact.lo[9:], exact.hi[9:]))
            rhs = Interval._raw(exact.lo[:9], exact.hi[:9])
            w = 10 ** rng.uniform(-3, -1) * rng.uniform(0.3, 1.0, 9)
            mid = x + rng.uniform(-0.9, 0.9, 9) * w
            out = branch_and_prune(form, rhs, Interval._raw(mid - w, mid + w),
                                   settings=SearchSettings(max_boxes=3000, consistency=consistency))
            inside = lambda lo, hi: bool(((lo <= x) & (x <= hi)).all())  # noqa: E731
            if any(inside(f.existence.lo, f.existence.hi) for f in out.found):
                kept["certified"] += 1
            elif any(inside(u.lo[i], u.hi[i]) for u in out.unresolved for i in range(len(u.lo))):
                kept["unresolved"] += 1
            elif any(inside(r.lo, r.hi) for p in out.unproved for r in p.regions) or out.unlisted:
                kept["unproved"] += 1
            else:
                raise AssertionError(f"{robot.name}: the exact solution was excluded ({out})")
    assert kept["certified"] > 6 * per_robot, kept


@built
@pytest.mark.skipif(native.disabled(), reason="the compiled search is turned off (GOUGH_DK_KERNEL=0)")
@pytest.mark.parametrize("consistency", CONSISTENCIES)
@pytest.mark.parametrize("limit", ["past deadline", "1 ms", "max_boxes"])
def test_the_compiled_search_stops_at_its_limit_with_the_rest_unresolved(limit, consistency) -> None:
    """A deadline (or max_boxes) reached inside the compiled search, 2B or
    3B, ends it as timed out and incomplete, with the open boxes
    unresolved; what it certified before is a subset of the complete
    search's solutions."""
    robot = planar_66_instance()
    s = DKSolver(robot)
    rhs = s.form.rhs(inverse_kinematics(robot, make_pose(*PLANAR_66_POSE)), robot.sensor_error)
    domain = s.form.search_domain(rhs)
    full = branch_and_prune(s.form, rhs, domain, settings=SearchSettings(consistency=consistency))
    assert full.complete and len(full.found) >= 4
    t0 = time.perf_counter()
    deadline = {"past deadline": t0 - 1.0, "1 ms": t0 + 1e-3, "max_boxes": np.inf}[limit]
    out = branch_and_prune(s.form, rhs, domain, deadline=deadline, settings=SearchSettings(
        max_boxes={"2B": 200, "3B": 20}[consistency] if limit == "max_boxes" else 2_000_000, consistency=consistency))
    assert out.timed_out and not out.complete and out.n_unresolved >= 1, limit
    assert out.boxes < full.boxes and len(out.found) < len(full.found)
    for f in out.found:
        assert any(f.existence.intersect(g.existence).is_empty().any() == False for g in full.found)  # noqa: E712
    if limit == "past deadline":
        assert out.boxes <= 1 and not out.found  # checked before the first box's phases


def _leg_set_robot(rng):
    """A random planar robot with random leg sets around its geometry: a
    random orthonormal basis per leg and coefficient boxes of 1 µm to 1 mm."""
    robot = random_planar_robot(rng)
    sets = []
    for e in range(6):
        basis, _ = np.linalg.qr(rng.normal(size=(7, 7)))
        rad = 10 ** rng.uniform(-6, -3, 7)
        centre = np.r_[robot.base_points[e], robot.platform_points[e], robot.leg_offsets[e]]
        sets.append(LegSet(centre, basis, np.c_[-rad * rng.uniform(0.2, 1, 7), rad]))
    return dataclasses.replace(robot, leg_sets=tuple(sets))


@built
@pytest.mark.skipif(native.disabled(), reason="the compiled kernel is turned off (GOUGH_DK_KERNEL=0)")
def test_compiled_leg_set_steps_match_the_numpy_reference() -> None:
    """native/csrc/calibrated.c against calibrated.py on random leg sets,
    balls of 0.1–20 mm and 0.1–50 mrad and 4,000 cases: the widening, the
    true system (over a box and, centred, at a point) and Krawczyk's
    operator agree to the float noise (the widening and the system do the
    same operations in the same order; Krawczyk's float preconditioner is
    computed another way), both or neither give up, and the operator holds
    the exact pose of a member's readings when it proves one. The
    one-true-pose test (``ls_unique``) gives numpy's answer but within the
    float noise of the Perron test."""
    from gough_dk_ros.calibrated import (_krawczyk, _krawczyk_numpy, _true_system, _true_system_numpy,
                                         _widening_numpy, true_pose_unique, widening)

    rng = np.random.default_rng(2412)
    ext = native._kernel
    proved = unique_same = unique_yes = 0
    for case in range(4000):
        if case % 200 == 0:
            robot = _leg_set_robot(rng)
            consts = native.constants(DKSolver(robot).form)
        pose = make_pose([*rng.uniform(-0.05, 0.05, 2), rng.uniform(0.55, 0.75)],
                         Rotation.from_rotvec(rng.uniform(-0.2, 0.2, 3)).as_quat())
        lin, ang = 10 ** rng.uniform(-4, -1.7), 10 ** rng.uniform(-4, -1.3)
        rc = rotation_enclosure(pose.orientation)
        rot = Interval._raw(rd.down(rc.lo - ang), rd.up(rc.hi + ang))
        pos = Interval._raw(rd.down(pose.position - lin), rd.up(pose.position + lin))
        base = Interval._raw(np.tile(pos.lo, (6, 1)), np.tile(pos.hi, (6, 1)))
        _same_interval(Interval(widening(robot, rot, base)), Interval(_widening_numpy(robot, rot, base)), "widening")
        readings = inverse_kinematics(robot, pose) + rng.uniform(-1e-6, 1e-6, 6)
        errors = np.full(6, 2e-6)
        y = Interval._raw(np.r_[pos.lo, np.full(3, -ang)], np.r_[pos.hi, np.full(3, ang)])
        for point in (False, True):
            yy = Interval(y.mid()) if point else y
            fa, ja = _true_system(robot, rc, yy[0:3], yy[3:6], readings, errors, point)
            fb, jb = _true_system_numpy(robot, rc, yy[0:3], yy[3:6], readings, errors, point)
            _same_interval(fa, fb, f"f, point={point}")
            _same_interval(ja, jb, f"jacobian, point={point}")
        ka, kb = _krawczyk(ext, robot, rc, y, readings, errors), _krawczyk_numpy(robot, rc, y, readings, errors)
        assert (ka is None) == (kb is None), case
        if ka is None:
            continue
        _same_interval(ka, kb, "krawczyk")
        # every zero in y lies in K: the centre geometry (c = 0, a member) has the
        # pose (p, 0) with its lengths within the errors of the readings
        y_true = np.r_[pose.position, np.zeros(3)]
        assert np.all((ka.lo <= y_true) & (y_true <= ka.hi)), case
        proved += bool(ka.interior(y).all())
        # the one-true-pose test over the same pose box, both ways
        wide = 10 ** rng.uniform(-3, -0.3)  # up to 0.5 m: some boxes hold singular Jacobians
        sol = types.SimpleNamespace(position_bounds=np.column_stack([pose.position - wide, pose.position + wide]),
                                    orientation_bound=ang, pose=pose)
        got = true_pose_unique(robot, readings, errors, sol, consts)
        with native.reference_only():
            want = true_pose_unique(robot, readings, errors, sol, None)
        unique_same += got == want
        unique_yes += got
    assert proved > 150, proved  # the larger balls hold the pose but K is not inside them
    assert unique_same >= 3990 and 1000 < unique_yes < 4000, (unique_same, unique_yes)  # C's inverse is not LAPACK's


def _interval_robots(rng):
    """(robot, home) of the random cases whose geometry is uncertain, and
    the default robot at ±0.1 mm (a calibrated file's tolerances)."""
    tol = np.full((6, 3), 1e-4)
    wide = dataclasses.replace(default_robot(), base_tolerance=tol, platform_tolerance=tol, name="default ±0.1 mm")
    return [(r, h) for r, h in _robots(rng) if DKSolver(r, compiled=False).form.uncertain_geometry] + [
        (wide, make_pose([0.0, 0.0, 0.512414]))]


@built
def test_compiled_region_steps_match_the_numpy_reference() -> None:
    """native/csrc/regions.c against regions.py on robots of uncertain geometry:
    quadratic Krawczyk and the tightening keep an exact solution of a
    member (Fractions, anchors at their lower ends) and agree with numpy to
    the float noise of C; the continuation proof gives the same answer but
    where the Perron bound is within 1e-6 of 1 (the two estimate the Perron
    vector another way)."""
    from gough_dk_ros.regions import _point_member, _regular, _tighten_numpy, continuation_proof
    from gough_dk_ros.existence import quadratic_krawczyk, perron_bound

    rng = np.random.default_rng(61)
    ext = native._kernel
    boxes, proved, border = 0, 0, 0
    for robot, home in _interval_robots(rng):
        form = DKSolver(robot, compiled=False).form
        consts, point = native.constants(form), native.constants(_point_member(form))
        for _ in range(30):
            x = form.pose_to_x(_draw(rng, robot, home)[0])
            exact = _exact_rhs(form, x)
            rhs = Interval._raw(exact.lo[:9], exact.hi[:9])
            w = 10 ** rng.uniform(-4.5, -2) * rng.uniform(0.3, 1.0, 9)
            mid = x + rng.uniform(-0.5, 0.5, 9) * w
            lo, hi = mid - w, mid + w
            c = np.linalg.inv(form.jacobian(mid))
            want = quadratic_krawczyk(form, rhs, Interval._raw(lo[None], hi[None]), mid[None], c[None])
            klo, khi = np.empty(9), np.empty(9)
            assert ext.quadratic_krawczyk(consts, rhs.lo, rhs.hi, lo, hi, mid, c, klo, khi)
            for a, b in ((klo, khi), (want.lo[0], want.hi[0])):
                assert ((a <= x) & (x <= b)).all(), robot.name
            assert _agree(klo, want.lo[0], 1e-9) and _agree(khi, want.hi[0], 1e-9), robot.name
            tl, th = lo.copy(), hi.copy()
            ext.tighten_steps(consts, rhs.lo, rhs.hi, tl, th, 8, 1e9)
            nl, nh = _tighten_numpy(form, rhs, lo[None], hi[None], np.inf)
            for a, b in ((tl, th), (nl[0], nh[0])):
                assert ((a <= x) & (x <= b)).all(), robot.name
            assert _agree(tl, nl[0], 1e-7) and _agree(th, nh[0], 1e-7), robot.name
            box = Interval._raw(lo, hi)
            got = ext.continuation_proof(consts, point, rhs.mid(), lo, hi)
            with native.reference_only():
                ref = continuation_proof(form, rhs, box)
            if got != ref:  # only at the border of the Perron test
                m = (np.eye(9) - np.linalg.inv(form.jacobian(box.mid())) @ form.jacobian_enclosure(box)).mag()
                assert abs(float(perron_bound(m)) - 1.0) < 1e-6 and _regular(form, box) == ref, robot.name
                border += 1
            proved += bool(got)
            boxes += 1
    assert boxes >= 90 and proved >= 20 and border <= 2, (boxes, proved, border)


# -- the fallback -------------------------------------------------------------------


def test_missing_extension_warns_once_and_runs_numpy() -> None:
    code = """
import sys, warnings
sys.modules["gough_dk_ros.native._kernel"] = None  # as if it had not been built
from gough_dk_ros import default_robot, inverse_kinematics, make_pose, native
from gough_dk_ros.solver import DKSolver

with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    a, b = DKSolver(), DKSolver()
assert not a.compiled and not b.compiled
assert len([x for x in w if "compiled kernel is not built" in str(x.message)]) == 1, [str(x.message) for x in w]
assert native.status().startswith("numpy reference"), native.status()
pose = make_pose([0, 0, 0.52])
res = a.certify(inverse_kinematics(a.robot, pose), center=pose, linear_radius=1e-3, angular_radius=1e-3)
assert res.status.value == "unique"
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_environment_variable_selects_the_numpy_reference(monkeypatch) -> None:
    monkeypatch.setenv(native.ENV_VAR, "0")
    assert not DKSolver().compiled and "GOUGH_DK_KERNEL=0" in native.status()
    monkeypatch.setenv(native.ENV_VAR, "1")
    assert DKSolver().compiled == (native._kernel is not None)


@built
def test_compiled_true_is_honoured() -> None:
    assert DKSolver(compiled=True).compiled and not DKSolver(compiled=False).compiled


_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from([0.0, -0.0, 1e-7, -1e-300, 0.52, 0.45]))


@built
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    reading=_FLOATS, error=_FLOATS, leg=st.integers(0, 5),
    q=st.lists(st.sampled_from([0.0, 1e-7, 1e-300, 1e200, -1.0, 1.0, math.nan, math.inf, 0.3]), min_size=4, max_size=4),
    px=_FLOATS,
)
def test_the_kernel_refuses_what_certify_refuses(reading, error, leg, q, px) -> None:
    """The kernel checks the inputs itself (and normalises the centre): on
    any input the compiled and the numpy certify raise the same error or
    give the same verdict."""
    comp, ref = _SOLVERS
    pose = make_pose([0.0, 0.0, 0.512414])
    lengths = inverse_kinematics(comp.robot, pose)
    lengths[leg] = reading
    errors = np.full(6, 5e-6)
    errors[(leg + 1) % 6] = error
    center = Pose(np.array([px, 0.0, 0.512414]), np.array(q))
    outcomes = []
    for s in (comp, ref):
        try:
            outcomes.append(s.certify(lengths, errors, center=center, linear_radius=1e-3, angular_radius=1e-3, budget_s=0.05).status)
        except InputError as exc:
            outcomes.append(str(exc))
    a, b = outcomes
    assert a == b or (a is Verdict.UNDECIDED or b is Verdict.UNDECIDED), outcomes  # a search may time out either way


_SOLVERS = (DKSolver(default_robot(), compiled=native._kernel is not None), DKSolver(default_robot(), compiled=False))


@pytest.mark.parametrize("solver", _SOLVERS, ids=["default", "numpy"])
def test_a_huge_error_is_refused_without_a_numpy_warning(solver) -> None:
    """An error of 1.8e308 overflowed a bound on the compiled path's way to
    the message (a RuntimeWarning from numpy, under pytest -W error an
    exception)."""
    pose = make_pose([0.0, 0.0, 0.512414])
    errors = np.full(6, 5e-6)
    errors[1] = np.finfo(float).max
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError):
            solver.certify(inverse_kinematics(solver.robot, pose), errors, center=pose, linear_radius=1e-3,
                           angular_radius=1e-3, budget_s=0.05)


class _Untouchable:
    """Stands in for the extension: any use fails the test."""

    def __getattr__(self, name):
        raise AssertionError(f"the compiled kernel was used ({name}) by a numpy-reference solver")


def test_compiled_false_runs_the_numpy_reference_throughout(monkeypatch) -> None:
    """DKSolver(compiled=False): the fast path and the searches (certify's,
    solve_all's, solve_regions') all run numpy, whatever is built."""
    s = DKSolver(planar_66_instance(), compiled=False)
    monkeypatch.setattr(native, "_kernel", _Untouchable())
    truth = make_pose(*PLANAR_66_POSE)
    lengths = inverse_kinematics(s.robot, truth)
    res = s.certify(lengths, center=truth, linear_radius=0.05, angular_radius=0.01, budget_s=10)
    assert res.status is Verdict.UNIQUE and res.boxes >= 1  # the search ran (the fast path counts 0)
    assert len(s.solve_all(lengths, above_base=True, budget_s=60).solutions) == 4
    assert DKSolver(grandon_321(), compiled=False).solve_regions(GRANDON_321_READINGS, budget_s=60).regions
