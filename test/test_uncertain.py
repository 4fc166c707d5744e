"""Uncertain geometry: solution regions (Merlet §4.2.4; Grandon, Daney,
Papegay §4).

Soundness is checked against point problems: draw a geometry and lengths in
the boxes, solve that exact problem (closed form for 3-2-1, IK for a Gough
platform), and the solution must lie in the reported enclosure.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gough_dk_ros import InputError, RegionStatus, Verdict, default_robot, inverse_kinematics, make_pose, native
from gough_dk_ros.contractors import contract, shave
from gough_dk_ros.kinematics import quat_to_matrix
from gough_dk_ros.robot import GRANDON_321_READINGS, grandon_321, planar_66_instance, PLANAR_66_POSE
from gough_dk_ros.search import SearchSettings
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.trilateration import solve_321

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too

MM = 1e-3


def _draw_321(robot, n, rng):
    """Random geometries, lengths and distances in the boxes of ``robot``."""
    bp, bt = np.asarray(robot.base_points), np.asarray(robot.base_tolerance)
    base = bp + bt * rng.uniform(-1, 1, (n, 6, 3))
    reads = np.asarray(GRANDON_321_READINGS) + robot.sensor_error * rng.uniform(-1, 1, (n, 6))
    pd = np.asarray(robot.platform_distances)
    dists = pd[:, 0] + (pd[:, 1] - pd[:, 0]) * rng.uniform(0, 1, (n, 3))
    return solve_321(base, reads, dists)


def _inside(regions, x, slack=0.0):
    return np.array([[bool(((g.bpoints.lo.ravel() - slack <= p) & (p <= g.bpoints.hi.ravel() + slack)).all()) for g in regions] for p in x])


@pytest.fixture(scope="module")
def variant_regions():
    robot = grandon_321()  # delta_13 and delta_23 swapped: the reading that reproduces Table 2
    return robot, DKSolver(robot).solve_regions(GRANDON_321_READINGS, consistency="3B")


def test_table1_as_printed_has_no_solution() -> None:
    """Certified: no geometry in Table 1's boxes, as printed, admits a
    solution (a complete search, no region); sampling agrees (B3's spheres
    never meet)."""
    robot = grandon_321(as_printed=True)
    res = DKSolver(robot).solve_regions(GRANDON_321_READINGS, consistency="2B")
    assert res.complete and res.regions == ()
    sols = _draw_321(robot, 5000, np.random.default_rng(3))
    assert not np.isfinite(sols).all(axis=-1).any()


def test_variant_regions_enclose_every_sampled_solution(variant_regions) -> None:
    robot, res = variant_regions
    assert res.complete
    sols = _draw_321(robot, 20000, np.random.default_rng(11))
    pts = sols[np.isfinite(sols).all(axis=-1)]
    assert len(pts) > 20000  # several branches exist for every draw
    hits = _inside(res.regions, pts)
    assert hits.any(axis=1).all(), "a sampled solution lies outside every region"
    # 8 branches; branches 6 and 7 meet (B3's last sphere intersection is
    # singular for some geometries), so they share one region: 7 regions,
    # each branch's samples in exactly one of them
    branches = [b for b in range(8) if np.isfinite(sols[:, b]).all(axis=-1).any()]
    assert branches == list(range(8)) and len(res.regions) == 7
    owner = []
    for b in branches:
        x = sols[:, b][np.isfinite(sols[:, b]).all(axis=-1)]
        owners = np.flatnonzero(_inside(res.regions, x).all(axis=0))
        assert len(owners) == 1
        owner.append(int(owners[0]))
    assert len(set(owner)) == 7 and owner[6] == owner[7]


PAPER_3B = np.array([10.3, 9.57, 6.74, 23.5, 32.8, 7.22, 56.6, 24.3, 25.4])  # Table 2, mm


def test_variant_selected_solution_matches_paper(variant_regions) -> None:
    """The selected solution (B1 z > 0, B2 near (2100, 800, 899) mm, B3 near
    (1500, 1900, 1000) mm): our 3B precision vector is at most 5 % wider
    than Grandon et al.'s 3B row in every entry (narrower where the region's
    existence box was tightened, y3 by about 5 %), and it encloses the
    sampled hull."""
    robot, res = variant_regions
    sel = [g for g in res.regions if g.bpoints.mid()[0, 2] > 0 and g.bpoints.mid()[1, 0] > 2.0 and g.bpoints.mid()[2, 2] > 0.5]
    assert len(sel) == 1
    assert (sel[0].precision / MM <= 1.05 * PAPER_3B).all(), sel[0].precision / MM
    sols = _draw_321(robot, 5000, np.random.default_rng(2))[:, 0]
    half = (np.nanmax(sols, axis=0) - np.nanmin(sols, axis=0)) / 2
    assert (sel[0].precision >= half).all()


def test_proved_regions_hold_exactly_one_solution_of_every_sampled_geometry(variant_regions) -> None:
    """The continuation certificate says: each PROVED region holds exactly
    one solution for every geometry in the boxes. Check it on samples: per
    drawn geometry, exactly one of its (up to 8) solutions in each proved
    region. The region where branches 6 and 7 meet stays ENCLOSED."""
    robot, res = variant_regions
    proved = [g for g in res.regions if g.status is RegionStatus.PROVED]
    assert len(proved) == 6 and all(g.proof is not None for g in proved)
    sols = _draw_321(robot, 3000, np.random.default_rng(8))  # (n, 8, 9)
    for g in proved:
        lo, hi = g.bpoints.lo.ravel(), g.bpoints.hi.ravel()
        inside = ((lo <= sols) & (sols <= hi)).all(axis=-1)  # NaN rows are False
        np.testing.assert_array_equal(inside.sum(axis=1), 1)
    merged = [g for g in res.regions if g.status is RegionStatus.ENCLOSED]
    assert len(merged) == 1


def test_3b_is_inside_2b_and_regions_never_unique_without_proof(variant_regions) -> None:
    robot, res3 = variant_regions
    res2 = DKSolver(robot).solve_regions(GRANDON_321_READINGS, consistency="2B")
    for g in res3.regions:
        outer = [h for h in res2.regions if bool(g.bpoints.subset(h.bpoints).all())]
        assert outer, "a 3B region is not inside a 2B region"
    for g in res3.regions + res2.regions:
        assert (g.status is RegionStatus.PROVED) == (g.uniqueness is not None)


def test_shave_keeps_known_solutions() -> None:
    """3B never removes a solution: random boxes around the exact solutions
    of the planar 6-6 instance keep them, and 3B is inside 2B."""
    robot = planar_66_instance()
    s = DKSolver(robot)
    from gough_dk_ros.kinematics import inverse_kinematics

    pose = make_pose(*PLANAR_66_POSE)
    lengths = inverse_kinematics(robot, pose)
    rhs = s.form.rhs(lengths, np.zeros(6))
    x = s.form.pose_to_x(pose)
    rng = np.random.default_rng(5)
    n = 30 if native.extension() is not None else 3  # numpy: each of 3B's HC4 calls costs milliseconds
    lo = x - rng.uniform(1e-4, 5e-2, (n, 9))
    hi = x + rng.uniform(1e-4, 5e-2, (n, 9))
    l3, h3 = shave(s.form, rhs, lo, hi)
    l2, h2 = contract(s.form, rhs, lo, hi)
    assert ((l3 <= x) & (x <= h3)).all()
    assert ((l3 >= l2) & (h3 <= h2)).all()
    assert (h3 - l3).sum() < (h2 - l2).sum()


def _gough_with_tolerance(tol):
    r = default_robot()
    return dataclasses.replace(r, base_tolerance=np.full((6, 3), tol), platform_tolerance=np.full((6, 3), tol))


def _true_lengths(base, plat, pose):
    rot = quat_to_matrix(np.asarray(pose.orientation))
    return np.linalg.norm(pose.position + plat @ rot.T - base, axis=1)


def _certify_drawn(tol, n, seed, tilt, lin=5e-3, ang=0.02):
    """Draw ``n`` true geometries in ±``tol`` boxes and true poses, read the
    true lengths with ±5 µm noise and certify with the nominal-plus-tolerance
    robot in a ball of ``lin``, ``ang`` around the truth; assert the truth is
    in every unique enclosure. Returns the unique results."""
    robot = _gough_with_tolerance(tol)
    s = DKSolver(robot)
    rng = np.random.default_rng(seed)
    unique = []
    for _ in range(n):
        base = robot.base_points + tol * rng.uniform(-1, 1, (6, 3))
        plat = robot.platform_points + tol * rng.uniform(-1, 1, (6, 3))
        q = np.r_[rng.normal(0, tilt, 3), 1.0]
        pose = make_pose(np.r_[rng.uniform(-0.01, 0.01, 2), 0.515], q / np.linalg.norm(q))
        reads = _true_lengths(base, plat, pose) + robot.sensor_error * rng.uniform(-1, 1, 6)
        res = s.certify(reads, center=pose, linear_radius=lin, angular_radius=ang)
        if res.status is not Verdict.UNIQUE:
            continue
        unique.append(res)
        sol = res.solutions[0]
        x = s.form.pose_to_x(pose)  # the nominal reference points moved by the true pose
        assert sol.bpoints.contains(x.reshape(3, 3)).all()
        b = sol.position_bounds
        assert ((b[:, 0] <= pose.position) & (pose.position <= b[:, 1])).all()
    return unique


def test_gough_interval_geometry_certify_is_sound() -> None:
    """±30 µm on every point: when certify says unique, the true pose lies
    in its enclosure (and it does say unique)."""
    assert len(_certify_drawn(3e-5, 40, 21, 0.02)) >= 30


def test_gough_enclosure_grows_with_tolerance() -> None:
    pose = make_pose([0.005, 0.0, 0.515], [0, 0, 0, 1])
    from gough_dk_ros.kinematics import inverse_kinematics

    reads = inverse_kinematics(default_robot(), pose)
    widths = []
    for tol in (0.0, 1e-5, 3e-5):
        res = DKSolver(_gough_with_tolerance(tol)).certify(reads, center=pose, linear_radius=5e-3, angular_radius=0.02)
        assert res.status is Verdict.UNIQUE
        widths.append(float(np.max(np.diff(res.solutions[0].position_bounds, axis=1))))
    assert widths[0] < widths[1] < widths[2]


def test_bad_region_options() -> None:
    s = DKSolver(grandon_321())
    with pytest.raises(InputError, match="consistency"):
        s.solve_regions(GRANDON_321_READINGS, consistency="4B")
    with pytest.raises(InputError, match="precision"):
        s.solve_regions(GRANDON_321_READINGS, precision=0.0)
    with pytest.raises(InputError, match="precision"):
        s.solve_regions(GRANDON_321_READINGS, precision=float("nan"))
    with pytest.raises(ValueError, match="consistency"):
        SearchSettings(consistency="3b")
    for value, shown in ((None, "null"), (True, "true"), ("3b", '"3b"')):  # as the JSON and YAML inputs write them
        with pytest.raises(InputError) as exc:
            s.solve_regions(GRANDON_321_READINGS, consistency=value)
        assert str(exc.value) == f'consistency must be "2B" or "3B", got {shown}'


def test_settings_pin_defaults() -> None:
    from gough_dk_ros.contractors import shave as sh
    import inspect

    assert SearchSettings().consistency == "2B"
    p = inspect.signature(sh).parameters
    assert p["min_slice_ratio"].default == 1.0 / 256 and p["restarts"].default == 6 and p["max_rounds"].default == 40
    assert p["passes"].default == 20 and p["tol"].default == 1e-3
    from gough_dk_ros.solver import DEFAULT_REGION_PRECISION

    assert DEFAULT_REGION_PRECISION == 0.05


def test_3b_in_branch_and_prune_finds_the_same_solutions() -> None:
    """solve_all with 3B filtering (its default): the same 4 certified
    solutions of the planar 6-6 instance as with 2B, complete, with fewer
    boxes."""
    from gough_dk_ros.kinematics import inverse_kinematics

    robot = planar_66_instance()
    lengths = inverse_kinematics(robot, make_pose(*PLANAR_66_POSE))
    out2 = DKSolver(robot, SearchSettings(solve_all_consistency="2B", solve_all_hc4_passes=2)).solve_all(
        lengths, above_base=True)
    out3 = DKSolver(robot).solve_all(lengths, above_base=True)
    assert out2.complete and out3.complete and len(out2.solutions) == len(out3.solutions) == 4
    assert out3.boxes < out2.boxes
    for a, b in zip(out2.solutions, out3.solutions):
        assert not a.bpoints.intersect(b.bpoints).is_empty().any()


def test_cli_solve_regions(tmp_path) -> None:
    import io
    import json

    import yaml

    from gough_dk_ros.cli import main
    from gough_dk_ros.robot import to_dict

    path = tmp_path / "g321.yaml"
    path.write_text(yaml.safe_dump(to_dict(grandon_321())))
    lines = [
        json.dumps({"lengths": list(GRANDON_321_READINGS), "consistency": "2B"}),
        json.dumps({"lengths": list(GRANDON_321_READINGS), "consistency": "4B"}),
        json.dumps({"lengths": list(GRANDON_321_READINGS), "precision": -1.0}),
    ]
    out = io.StringIO()
    code = main(["--robot", str(path), "solve-regions"], stdin=io.StringIO("\n".join(lines) + "\n"), stdout=out)
    ok, bad_c, bad_p = (json.loads(s) for s in out.getvalue().splitlines())
    assert code == 1
    assert ok["complete"] and ok["consistency"] == "2B" and len(ok["regions"]) >= 7  # 2B leaves extra fragments
    assert {g["status"] for g in ok["regions"]} <= {"enclosed", "proved"}
    sols = _draw_321(grandon_321(), 500, np.random.default_rng(4))
    for p in sols[np.isfinite(sols).all(axis=-1)]:
        assert any(
            all(lo <= v <= hi for v, (lo, hi) in zip(p, [iv for row in g["bpoints"] for iv in row]))
            for g in ok["regions"]
        )
    assert "consistency" in bad_c["error"] and "precision" in bad_p["error"]


def test_gough_continuation_certify_is_sound() -> None:
    """±0.1 mm on every point: Krawczyk cannot prove existence over a region
    this wide, the continuation proof does (a regular Jacobian on the
    region's cube, the rest of the ball excluded, one member certified).
    The true pose of drawn geometries lies in the enclosure. The ball holds
    the region (about ±3.4 mm and 0.03 rad on this robot): unique is about
    the ball, for every geometry."""
    from gough_dk_ros import Proof

    unique = _certify_drawn(1e-4, 12, 33, 0.01, lin=0.01, ang=0.06)
    assert len(unique) >= 8 and all(Proof.CONTINUATION in r.proofs for r in unique)


@pytest.mark.parametrize("tol", [1e-4, 5e-5])
def test_a_tracking_ball_of_an_interval_robot_is_decided_without_a_search(tol) -> None:
    """The tracker's next ball at ±0.1 mm and ±50 µm: around the last
    estimate, with the last enclosure's spread added (√3 h, o) as the
    Tracker does. The ball's box alone proves exactly one solution for every
    geometry (regular Jacobian on it, every member's solutions enclosed
    strictly inside it, one member certified), so certify needs no search.
    The true pose of drawn geometries lies in every enclosure. Before, the
    search took 3 to 5 boxes a sample here."""
    from gough_dk_ros import Proof

    robot = _gough_with_tolerance(tol)
    s = DKSolver(robot)
    rng = np.random.default_rng(5)
    for _ in range(12):
        base = robot.base_points + tol * rng.uniform(-1, 1, (6, 3))
        plat = robot.platform_points + tol * rng.uniform(-1, 1, (6, 3))
        q = np.r_[rng.normal(0, 0.005, 3), 1.0]
        pose = make_pose(np.r_[rng.uniform(-0.01, 0.01, 2), 0.515], q / np.linalg.norm(q))
        reads = _true_lengths(base, plat, pose) + robot.sensor_error * rng.uniform(-1, 1, 6)
        first = s.certify(reads, center=pose, linear_radius=0.01, angular_radius=0.06)
        assert first.status is Verdict.UNIQUE, first.reason
        h = float(np.max(np.diff(first.position_bounds, axis=1))) / 2
        lin, ang = 1.1e-3 + np.sqrt(3.0) * h, 2.3e-3 + float(first.orientation_bound)
        res = s.certify(reads, center=first.pose, linear_radius=lin, angular_radius=ang)
        assert res.status is Verdict.UNIQUE, res.reason
        assert res.boxes == 0 and Proof.BRANCH_AND_PRUNE not in res.proofs, res
        assert Proof.CONTINUATION in res.proofs or tol < 1e-4, res  # ±50 µm: often the fast path's Krawczyk
        b = res.position_bounds
        assert ((b[:, 0] <= pose.position) & (pose.position <= b[:, 1])).all()
        assert res.solutions[0].bpoints.contains(s.form.pose_to_x(pose).reshape(3, 3)).all()


# -- field report: solve_regions must answer on every valid input --------------------


@pytest.mark.parametrize("budget", [0.05, 0.2, 0.5])
def test_solve_regions_at_the_symmetric_home_answers_within_any_budget(budget) -> None:
    """The default robot at its home lengths with zero errors raised
    DomainError for budgets of 0.2-2 s (a timed-out hull box with no rigid
    triangle in it reached a product); now every budget gives a result, and
    a region whose box holds no triangle has no pose estimate."""
    s = DKSolver(default_robot())
    L = inverse_kinematics(s.robot, make_pose([0, 0, 0.512414]))
    res = s.solve_regions(L, np.zeros(6), budget_s=budget)
    assert res.regions and (res.complete or "exhausted" in res.reason), res.reason
    for g in res.regions:
        assert g.status is RegionStatus.ENCLOSED or g.proof is not None
        assert (g.rotation.lo >= -1).all() and (g.rotation.hi <= 1).all()
        assert not np.isnan(g.position_bounds).any()  # perhaps unbounded for a coarse region, never NaN


@pytest.mark.parametrize("budget", [0.004, 0.02, 0.06, 0.3])
def test_solve_regions_keeps_every_solution_whatever_phase_the_budget_ends_in(budget) -> None:
    """Grandon's example under budgets that end in the search, in the hulls'
    3B, in the proofs or in turning the regions into results (where the
    regions left merge into one, their hull): every nominal solution (closed
    form, all eight branches) lies in a region, and an incomplete or
    unfinished result says so."""
    g = grandon_321()
    pd = np.asarray(g.platform_distances).mean(axis=1)
    sols = solve_321(np.asarray(g.base_points)[None], np.asarray(GRANDON_321_READINGS)[None], pd[None])[0]
    sols = sols[np.isfinite(sols).all(axis=1)]
    res = DKSolver(g).solve_regions(GRANDON_321_READINGS, budget_s=budget)
    for x in sols:
        assert any(((g_.bpoints.lo.ravel() <= x) & (x <= g_.bpoints.hi.ravel())).all() for g_ in res.regions), budget
    assert len(sols) == 8 and (res.complete or "exhausted" in res.reason), res.reason


def test_solve_regions_of_a_321_robot_whose_triangle_can_degenerate() -> None:
    """A 3-2-1 robot by distances where a coarse region's B-point boxes
    admit collinear triangles: the frame's enclosure widens to [-1, 1]
    instead of dividing by an interval holding 0."""
    from gough_dk_ros.robot import Robot

    A = [[0.0, 0.0, 0.0], [0.9841, 0.0, 0.0], [0.4036, 1.1498, 0.0], [1.7279, 1.2767, 0.0284], [1.5687, 1.2051, 0.1097],
         [0.8738, 0.4086, 0.1524]]
    d = [1.1017852420638357, 1.2608187346756694, 1.174983375089277]
    bt = np.full((6, 3), 1e-4)
    bt[0] = 0
    bt[1, 1:] = 0
    bt[2, 2] = 0
    robot = Robot(architecture="3-2-1", base_points=A, platform_points=None, leg_range=[[0.05, 4.0]] * 6,
                  sensor_error=[1e-3] * 6, platform_distances=[[x - 5e-4, x + 5e-4] for x in d], base_tolerance=bt)
    L = [1.0227419437715208, 1.1285651103280367, 1.2574925381907893, 1.2958096992515993, 1.1667745638971454, 1.3002558591224793]
    for budget in (0.5, 3.0):
        res = DKSolver(robot).solve_regions(L, budget_s=budget)
        assert res.regions
        for g in res.regions:
            assert (g.rotation.lo >= -1).all() and (g.rotation.hi <= 1).all()


def test_solve_all_proves_an_isolated_region_by_continuation_and_encloses_every_member() -> None:
    """±0.1 mm on every coordinate: solve_all with the tracker's filters
    proves the one pose by continuation (regions.prove_isolated), and the
    solution of each of 40 geometries drawn in the tolerance boxes (their
    own readings within the sensor error) lies in its enclosure."""
    robot = _gough_with_tolerance(1e-4)
    solver = DKSolver(robot)
    pose = make_pose([0.004, -0.003, 0.515], [0.01, -0.02, 0.03, 1.0])
    readings = inverse_kinematics(robot, pose)
    res = solver.solve_all(readings, above_base=True, joint_limits=True)
    assert res.complete and len(res.solutions) == 1, res.reason
    (sol,) = res.solutions
    assert sol.certificate.existence_proof.value == "continuation"
    rng = np.random.default_rng(12)
    lo, hi = sol.position_bounds[:, 0], sol.position_bounds[:, 1]
    for _ in range(40):
        true = dataclasses.replace(robot, base_points=np.asarray(robot.base_points) + rng.uniform(-1e-4, 1e-4, (6, 3)),
                                   platform_points=np.asarray(robot.platform_points) + rng.uniform(-1e-4, 1e-4, (6, 3)) * [1, 1, 0],
                                   base_tolerance=np.zeros((6, 3)), platform_tolerance=np.zeros((6, 3)))
        # the member's pose with these readings: the pose whose true lengths equal them, to the sensor error
        member = DKSolver(true).certify(readings, center=pose, linear_radius=0.005, angular_radius=0.02, budget_s=5)
        assert member.status is Verdict.UNIQUE, member.reason
        mlo, mhi = member.position_bounds[:, 0], member.position_bounds[:, 1]
        assert np.all((lo <= mlo) & (mhi <= hi)), (mlo, mhi, lo, hi)


def test_a_budget_that_ends_before_the_continuation_proof_is_a_time_out(monkeypatch) -> None:
    """The search left one region for the continuation proof, but the
    budget ran out first: undecided by time alone (a soft cause for the
    tracker), not "existence not provable" (a hard one)."""
    import math
    import time

    import gough_dk_ros.solver as solver_module

    real = solver_module.branch_and_prune

    def late(*args, deadline=math.inf, **kwargs):
        out = real(*args, **kwargs)  # the whole search, then past the deadline
        while time.perf_counter() <= deadline:
            time.sleep(1e-3)
        return out

    robot = _gough_with_tolerance(1e-4)
    solver = DKSolver(robot)
    home = make_pose([0.0, 0.0, 0.512414])
    lengths = inverse_kinematics(robot, home)
    ball = dict(linear_radius=0.01, angular_radius=0.06)  # it holds the region, for every geometry
    assert solver.certify(lengths, center=home, **ball).status is Verdict.UNIQUE
    monkeypatch.setattr(solver_module, "branch_and_prune", late)
    res = solver.certify(lengths, center=home, budget_s=0.02, **ball)
    assert res.status is Verdict.UNDECIDED and res.timed_out and "time budget" in res.reason, res.reason


def test_a_time_out_keeps_the_regions_it_found_and_the_budget() -> None:
    """Grandon's example at precision 0.002 (2B) needs more than 1 s: the
    time-out keeps the regions the search made (it used to merge them all
    into one hull while grouping tens of thousands of leaves past the
    budget), every nominal solution inside one of them, within the budget."""
    g = grandon_321()
    pd = np.asarray(g.platform_distances).mean(axis=1)
    sols = solve_321(np.asarray(g.base_points)[None], np.asarray(GRANDON_321_READINGS)[None], pd[None])[0]
    sols = sols[np.isfinite(sols).all(axis=1)]
    res = DKSolver(g).solve_regions(GRANDON_321_READINGS, precision=0.002, consistency="2B", budget_s=1.0)
    assert not res.complete and "exhausted" in res.reason and len(res.regions) > 8, (len(res.regions), res.reason)
    for x in sols:
        assert any(((r.bpoints.lo.ravel() <= x) & (x <= r.bpoints.hi.ravel())).all() for r in res.regions)
    assert res.time_s <= 1.1, res.time_s  # the budget's 10 % (bench_budget.py measures the distribution)


@pytest.mark.numerics
def test_a_unique_verdict_with_platform_tolerances_needs_one_true_pose(monkeypatch) -> None:
    """The model moves the platform tolerances (and its own residual) into
    the leg lengths, which proves one solution for each widened length
    vector but not one true pose: certify's unique verdict also needs the
    true robot's Jacobian in pose coordinates regular over the enclosure
    (Proof.TRUE_POSE). With that test failing, the same call is undecided,
    and with the budget already spent it is a timed-out undecided."""
    import gough_dk_ros.solver as solver_mod
    from gough_dk_ros.results import Proof

    tol = np.full((6, 3), 5e-5)
    robot = dataclasses.replace(default_robot(), base_tolerance=tol, platform_tolerance=tol)
    home = make_pose([0.0, 0.0, 0.512414])
    lengths = inverse_kinematics(default_robot(), home)
    for r in (robot, default_robot()):  # tolerances, and the exact robot's round-off residual
        res = DKSolver(r).certify(lengths, center=home, linear_radius=4.7e-3, angular_radius=0.03)
        assert res.status is Verdict.UNIQUE and res.proofs[-1] is Proof.TRUE_POSE, res.reason
    monkeypatch.setattr(solver_mod, "true_pose_unique", lambda *a, **k: False)
    res = DKSolver(robot).certify(lengths, center=home, linear_radius=4.7e-3, angular_radius=0.03)
    assert res.status is Verdict.UNDECIDED and not res.timed_out and "one true pose" in res.reason
    res = DKSolver(robot).certify(lengths, center=home, linear_radius=4.7e-3, angular_radius=0.03, budget_s=1e-9)
    assert res.status is Verdict.UNDECIDED and res.timed_out


def test_the_one_true_pose_test_refuses_a_box_that_holds_a_singularity() -> None:
    """true_pose_unique on an enclosure too wide to be one-to-one (half a
    metre of positions around home, where the Jacobian's range holds
    singular matrices) says no; on the certified enclosure it says yes."""
    import types

    from gough_dk_ros.calibrated import tolerance_sets, true_pose_unique

    tol = np.full((6, 3), 5e-5)
    box = dataclasses.replace(default_robot(), base_tolerance=tol, platform_tolerance=tol)
    robot = tolerance_sets(box)
    home = make_pose([0.0, 0.0, 0.512414])
    lengths = inverse_kinematics(default_robot(), home)
    res = DKSolver(box).certify(lengths, center=home, linear_radius=4.7e-3, angular_radius=0.03)
    assert true_pose_unique(robot, lengths, box.sensor_error, res.solutions[0])
    wide = types.SimpleNamespace(position_bounds=np.column_stack([home.position - 0.5, home.position + 0.5]),
                                 orientation_bound=0.2, pose=home)
    assert not true_pose_unique(robot, lengths, box.sensor_error, wide)
