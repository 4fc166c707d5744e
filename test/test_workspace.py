"""Certified workspace checks (Merlet §5.1): the enclosures against
high-precision references, the determinant tests against exact arithmetic,
proofs, witnesses, budgets, D and V geometry, Dask (a LocalCluster equals the
serial run, also when a worker is lost) and malformed workspace files."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import threading
from decimal import Decimal, getcontext
from fractions import Fraction as Fr
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gough_dk_ros import cli
from gough_dk_ros.errors import InputError
from gough_dk_ros.interval import Interval
from gough_dk_ros.kinematics import inverse_kinematics, make_pose, quaternion_from_rpy, sin_cos_enclosure
from gough_dk_ros.robot import default_robot
from gough_dk_ros.workspace import SINGULAR, SINGULARITY_FREE, UNDECIDED, Workspace, check_workspace, verify_witness
from gough_dk_ros.workspace.files import workspace_from_dict
from gough_dk_ros.workspace.jacobian import PRECONDITIONING, preconditioned
from gough_dk_ros.workspace.regularity import det_sign, interval_det, perron_regular, rex_rohn

getcontext().prec = 50
D = np.radians
ROBOT = default_robot()


def _with_tol(eps):
    return dataclasses.replace(ROBOT, base_tolerance=np.full((6, 3), eps), platform_tolerance=np.full((6, 3), eps))


def _ws(xy, ang, yaw=None, z=(0.45, 0.50)):
    yaw = ang if yaw is None else yaw
    return Workspace([-xy, -xy, z[0], -D(ang), -D(ang), -D(yaw)], [xy, xy, z[1], D(ang), D(ang), D(yaw)])


SINGULAR_WS = Workspace([-0.01, -0.01, 0.50, -D(1), -D(1), D(80)], [0.01, 0.01, 0.52, D(1), D(1), D(100)])
"""The default robot (symmetric) turned about z: its legs line up at yaw = 90°."""


# --------------------------------------------------------------------------- #
# High-precision references
# --------------------------------------------------------------------------- #
def _dsin_cos(x: float) -> tuple[Decimal, Decimal]:
    """sin and cos of the double x to 50 digits (Taylor series in Decimal)."""
    xd = Decimal(x)
    s, c, term_s, term_c = Decimal(0), Decimal(0), xd, Decimal(1)
    for k in range(60):
        s += term_s
        c += term_c
        term_s *= -xd * xd / ((2 * k + 2) * (2 * k + 3))
        term_c *= -xd * xd / ((2 * k + 1) * (2 * k + 2))
    return s, c


def _inside(lo, hi, value) -> bool:
    return Decimal(float(lo)) <= value <= Decimal(float(hi))


def test_sin_cos_enclosures_hold_the_50_digit_values() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(-np.pi, np.pi, 400)
    b = np.clip(a + rng.exponential(0.3, 400) * (rng.uniform(size=400) < 0.7), -np.pi, np.pi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    s, c = sin_cos_enclosure(Interval(lo, hi))
    for k in range(400):
        for x in (lo[k], hi[k], lo[k] + rng.uniform() * (hi[k] - lo[k]), *[v for v in (-np.pi / 2, 0.0, np.pi / 2) if lo[k] <= v <= hi[k]]):
            ds, dc = _dsin_cos(float(x))
            assert _inside(s.lo[k], s.hi[k], ds) and _inside(c.lo[k], c.hi[k], dc), (lo[k], hi[k], x)
    point_s, point_c = sin_cos_enclosure(Interval(lo))
    assert np.all(point_s.hi - point_s.lo < 1e-14)  # tight at points
    with pytest.raises(InputError):
        sin_cos_enclosure(Interval(np.array([3.2])))


def _decimal_km(k: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> list[list[Decimal]]:
    """K M at the point pose q and geometry (a, b), in 50-digit Decimal."""
    (sr, cr), (sp, cp), (sy, cy) = (_dsin_cos(float(v)) for v in q[3:6])
    r = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
         [-sp, cp * sr, cp * cr]]
    p = [Decimal(float(v)) for v in q[:3]]
    rows = []
    for i in range(6):
        ai, bi = [Decimal(float(v)) for v in a[i]], [Decimal(float(v)) for v in b[i]]
        rb = [sum(r[j][m] * bi[m] for m in range(3)) for j in range(3)]
        pa = [p[j] - ai[j] for j in range(3)]
        cross = [rb[1] * pa[2] - rb[2] * pa[1], rb[2] * pa[0] - rb[0] * pa[2], rb[0] * pa[1] - rb[1] * pa[0]]
        rows.append([pa[j] + rb[j] for j in range(3)] + cross)
    return [[sum(Decimal(float(k[i, m])) * rows[m][j] for m in range(6)) for j in range(6)] for i in range(6)]


@pytest.mark.parametrize("how", PRECONDITIONING)
def test_the_preconditioned_inverse_jacobian_holds_every_member(how) -> None:
    """Poses and geometries drawn in the boxes (corners included), K M in
    50 digits: inside the interval K M, for the three pre-conditionings."""
    rng = np.random.default_rng(2)
    eps = 1e-3
    a_box = Interval(ROBOT.base_points - eps, ROBOT.base_points + eps)
    b_box = Interval(ROBOT.platform_points - eps, ROBOT.platform_points + eps)
    for trial in range(6):
        c = np.array([0, 0, 0.5, 0, 0, 0]) + rng.uniform(-1, 1, 6) * [0.1, 0.1, 0.05, 0.5, 0.5, 1.5]
        w = rng.uniform(0, 1, 6) * [0.02, 0.02, 0.02, 0.2, 0.2, 0.2]
        lo, hi = (c - w)[None], (c + w)[None]
        fixed = (Interval(a_box.lo[None], a_box.hi[None]), Interval(b_box.lo[None], b_box.hi[None]))
        km, k, _ = preconditioned(lo, hi, fixed, (ROBOT.base_points[None], ROBOT.platform_points[None]), how)
        for _ in range(4):
            corner = rng.integers(0, 2, 6).astype(bool)
            q = np.where(corner, hi[0], lo[0]) if trial % 2 else lo[0] + rng.uniform(0, 1, 6) * (hi[0] - lo[0])
            a = a_box.lo + rng.uniform(0, 1, (6, 3)) * (a_box.hi - a_box.lo)
            b = b_box.lo + rng.uniform(0, 1, (6, 3)) * (b_box.hi - b_box.lo)
            ref = _decimal_km(k[0], q, a, b)
            assert all(_inside(km.lo[0, i, j], km.hi[0, i, j], ref[i][j]) for i in range(6) for j in range(6)), (how, trial)


# --------------------------------------------------------------------------- #
# Determinant tests against exact arithmetic
# --------------------------------------------------------------------------- #
def _exact_det(m) -> Fr:
    a = [[Fr(float(v)) for v in row] for row in m]
    n, det = len(a), Fr(1)
    for j in range(n):
        p = next((i for i in range(j, n) if a[i][j] != 0), None)
        if p is None:
            return Fr(0)
        if p != j:
            a[j], a[p] = a[p], a[j]
            det = -det
        det *= a[j][j]
        for i in range(j + 1, n):
            f = a[i][j] / a[j][j]
            a[i] = [x - f * y for x, y in zip(a[i], a[j])]
    return det


def test_interval_determinants_and_signs_are_exact_enclosures() -> None:
    rng = np.random.default_rng(3)
    m = rng.normal(size=(60, 6, 6)) * 10 ** rng.uniform(-3, 3, (60, 1, 1))
    m[:5, 5] = m[:5, 4] * 2.0  # exactly singular: no sign may be claimed
    signs = det_sign(m)
    for i in range(60):
        exact = _exact_det(m[i])
        assert signs[i] == 0 or (exact > 0) == (signs[i] > 0) and exact != 0
    assert np.all(signs[:5] == 0) and np.all(signs[5:] != 0)
    c = np.eye(6) + 0.1 * rng.normal(size=(40, 6, 6))
    r = 10 ** rng.uniform(-4, -0.5, (40, 1, 1))
    box = Interval(c - r, c + r)
    d = interval_det(box)
    reg, low = perron_regular(box)
    rr = rex_rohn(box)
    for i in range(40):
        for _ in range(6):
            member = c[i] + rng.uniform(-1, 1, (6, 6)) * r[i]
            exact = _exact_det(member)
            assert (not np.isfinite(d.lo[i]) or Fr(float(d.lo[i])) <= exact) and (not np.isfinite(d.hi[i]) or exact <= Fr(float(d.hi[i])))
            if reg[i]:
                assert exact >= Fr(float(low[i])) > 0
            if rr[i]:
                assert exact != 0 and (exact > 0) == (rr[i] > 0)
    assert reg.any() and (~reg).any() and (rr != 0).sum() >= reg.sum()  # Rex-Rohn proves at least what Perron does


def test_no_test_proves_a_matrix_box_that_holds_a_singular_member() -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        s = rng.normal(size=(6, 6))
        s[3] = s[1] - s[2]  # singular centre
        box = Interval((s - 0.01)[None], (s + 0.01)[None])
        assert not perron_regular(box)[0][0] and rex_rohn(box)[0] == 0
        d = interval_det(box)
        assert d.lo[0] <= 0 <= d.hi[0]


# --------------------------------------------------------------------------- #
# check_workspace
# --------------------------------------------------------------------------- #
def test_a_small_workspace_is_proved_singularity_free_and_reachable() -> None:
    ws = Workspace([-0.01, -0.01, 0.50, -D(2), -D(2), -D(2)], [0.01, 0.01, 0.52, D(2), D(2), D(2)])
    res = check_workspace(ROBOT, ws)
    assert res.status == SINGULARITY_FREE and res.reachable is True and res.witness is None
    assert res.min_abs_det > 0 and res.proved_volume == pytest.approx(1.0)
    # the figure is a lower bound of |det| (un-normalised rows) at sampled poses
    rng = np.random.default_rng(5)
    from gough_dk_ros.workspace.jacobian import inverse_jacobian_float

    q = ws.lo + rng.uniform(0, 1, (200, 6)) * (ws.hi - ws.lo)
    dets = np.abs(np.linalg.det(inverse_jacobian_float(q, ROBOT.base_points[None], ROBOT.platform_points[None])))
    assert np.all(dets >= res.min_abs_det)


def test_a_singular_workspace_has_a_rigorous_witness() -> None:
    """The legs line up at yaw = 90°: SINGULAR, fast, with a witness whose two
    signs are proved again from scratch, and agree with the determinant."""
    from gough_dk_ros.workspace.jacobian import inverse_jacobian_float

    for robot, geometry in ((ROBOT, "intervals"), (_with_tol(5e-4), "intervals"), (_with_tol(5e-4), "variables")):
        res = check_workspace(robot, SINGULAR_WS, geometry=geometry, reach=False)
        assert res.status == SINGULAR, (geometry, res.reason)
        w = res.witness
        assert w.sign_q1 == -w.sign_q2 != 0 and verify_witness(robot, w)
        assert np.all(SINGULAR_WS.lo <= w.q2_lo) and np.all(w.q2_hi <= SINGULAR_WS.hi)
        corners = np.array([np.where([(c >> d) & 1 for d in range(6)], w.q2_hi, w.q2_lo) for c in range(64)])
        d2 = np.linalg.det(inverse_jacobian_float(corners, robot.base_points[None], robot.platform_points[None]))
        d1 = np.linalg.det(inverse_jacobian_float(w.q1[None], robot.base_points[None], robot.platform_points[None]))
        assert np.all(np.sign(d2) == w.sign_q2) and np.sign(d1[0]) == w.sign_q1



def test_a_witness_carries_its_geometry_and_is_re_proved_from_its_json_alone() -> None:
    """The JSON of every witness holds its geometry box and says what it
    proves: in the D mode for the whole tolerance box, in the V mode for a
    sub-box (some geometry is singular there, maybe not the nominal one).
    Read back from the JSON alone, it is proved again; a flipped sign is not."""
    from gough_dk_ros.workspace.check import Witness

    robot = _with_tol(5e-4)
    for geometry, whole in (("intervals", True), ("variables", False)):
        res = check_workspace(robot, SINGULAR_WS, geometry=geometry, reach=False)
        d = json.loads(json.dumps(res.as_dict()))
        wd = d["witness"]
        assert wd["whole_tolerance"] is whole and d["reason"] == wd["meaning"]
        assert ("sub-box" in wd["meaning"]) is (not whole) and ("every path" in wd["meaning"]) is whole
        base = np.asarray(wd["geometry"]["base_points"])  # (6, 3, 2)
        assert base.shape == (6, 3, 2) and np.all(base[..., 0] <= base[..., 1])
        if whole:  # the whole tolerance box
            assert np.allclose(base[..., 0], robot.base_points - 5e-4) and np.allclose(base[..., 1], robot.base_points + 5e-4)
        w = Witness.from_dict(wd)
        assert verify_witness(robot, w)
        assert not verify_witness(robot, dataclasses.replace(w, sign_q1=-w.sign_q1, sign_q2=-w.sign_q2))
    with pytest.raises(InputError, match="witness"):
        Witness.from_dict({"q1": [0] * 6})


def test_boxes_count_the_singularity_check_and_reach_its_own() -> None:
    """``boxes`` is the singularity check's count (the one ``reason`` names),
    ``reach_boxes`` the reachability check's; ``phases`` lists each geometry
    mode that ran. It added the two before."""
    from gough_dk_ros.workspace.files import load_workspace

    ws = load_workspace(Path(cli.__file__).resolve().parents[1] / "config" / "workspace_example.yaml").workspace
    with_reach, without = check_workspace(ROBOT, ws), check_workspace(ROBOT, ws, reach=False)
    assert with_reach.boxes == without.boxes == with_reach.phases[-1]["boxes"]
    assert with_reach.reach_boxes > 0 and without.reach_boxes == 0
    assert f"every one of {with_reach.boxes} boxes" in with_reach.reason
    d = with_reach.as_dict()
    assert d["boxes"] == with_reach.boxes and d["reach_boxes"] == with_reach.reach_boxes
    assert "Perron" in d["min_abs_det_from"] and [p["geometry"] for p in d["phases"]] == ["intervals"]


def test_auto_keeps_a_share_of_the_budget_for_the_variables_mode(monkeypatch) -> None:
    """When D cannot finish, ``auto`` gave V about 1 ms; now D may use half of
    the budget, V gets the rest, and both phases are reported."""
    import gough_dk_ros.workspace.check as check

    given = []
    real = check.run

    def spy(classify, problem, lo, hi, *, budget_s=None, **kw):
        given.append((problem.fixed is not None, budget_s))
        if problem.fixed is not None:  # D: leave it unresolved, as a hard case would
            return real(classify, problem, lo, hi, budget_s=1e-3, **kw)
        return real(classify, problem, lo, hi, budget_s=budget_s, **kw)

    monkeypatch.setattr(check, "run", spy)
    res = check.check_workspace(_with_tol(1e-3), _ws(0.15, 15, yaw=45), geometry="auto", budget_s=2.0, reach=False)
    (d_mode, d_budget), (v_mode, v_budget) = given
    assert d_mode and not v_mode and d_budget <= 1.0 + 1e-6 and v_budget >= 0.9
    assert [p["geometry"] for p in res.phases] == ["intervals", "variables"] and res.phases[0]["status"] == UNDECIDED


def test_workspace_messages_name_the_file_and_the_unit(tmp_path) -> None:
    """No numpy repr in a message; a degree file is told about degrees."""
    with pytest.raises(InputError) as e:
        Workspace([0, 0, 0, 0, 0, 0.01], [1, 1, 1, 0, 0, -0.01])
    assert "lower bound 0.01 above upper bound -0.01" in str(e.value) and "np." not in str(e.value)
    f = tmp_path / "deg.yaml"
    f.write_text("angle_unit: deg\nworkspace: {x: [0, 0], y: [0, 0], z: [0.5, 0.5], roll: [0, 0], pitch: [0, 0], yaw: [10, 190]}\n")
    from gough_dk_ros.workspace.files import load_workspace

    with pytest.raises(InputError, match=r"deg.yaml: workspace.yaw: angles must lie within \[-180, 180\] deg"):
        load_workspace(f)

def test_a_budget_ends_in_undecided_with_the_boxes_listed() -> None:
    res = check_workspace(_with_tol(1e-3), _ws(0.15, 15, yaw=45), budget_s=0.05, reach=False)
    assert res.status == UNDECIDED and res.unresolved and res.time_s < 2.0  # a deadline: 50 ms plus one batch
    assert "budget" in res.reason and res.as_dict()["n_unresolved"] == len(res.unresolved)


@pytest.mark.parametrize("geometry", ["intervals", "variables", "auto"])
def test_tolerances_in_both_geometry_modes(geometry) -> None:
    """Table 2's workspaces at ε = ±0.05 and ±0.1 cm: proved in D and V."""
    for eps in (5e-4, 1e-3):
        for ws in (_ws(0.05, 5), _ws(0.05, 15), _ws(0.15, 15)):
            res = check_workspace(_with_tol(eps), ws, geometry=geometry, reach=False)
            assert res.status == SINGULARITY_FREE, (eps, geometry)
            assert res.geometry == ("intervals" if geometry == "auto" else geometry)


def test_tolerances_count_every_geometry() -> None:
    """A workspace that stops just short of the singular yaw is proved without
    tolerances, but not for ±1 mm, whose members reach it: never a false proof."""
    near = Workspace([-0.01, -0.01, 0.50, -D(1), -D(1), D(80)], [0.01, 0.01, 0.52, D(1), D(1), D(89.9)])
    assert check_workspace(ROBOT, near, reach=False, budget_s=30).status == SINGULARITY_FREE
    assert check_workspace(_with_tol(1e-3), near, reach=False, budget_s=3).status != SINGULARITY_FREE


def test_reachability_gives_a_certified_unreachable_pose() -> None:
    low = Workspace([-0.01, -0.01, 0.40, -D(1), -D(1), -D(1)], [0.01, 0.01, 0.50, D(1), D(1), D(1)])  # legs below 0.45 m
    res = check_workspace(ROBOT, low, reach=True)
    assert res.reachable is False
    q = res.unreachable_pose
    legs = inverse_kinematics(ROBOT, make_pose(q[:3], quaternion_from_rpy(*q[3:]))) + ROBOT.leg_offsets  # |A_i B_i|
    assert np.any((legs < ROBOT.leg_range[:, 0]) | (legs > ROBOT.leg_range[:, 1]))


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(InputError, match="geometry"):
        check_workspace(ROBOT, _ws(0.01, 1), geometry="both")
    with pytest.raises(InputError, match="budget_s"):
        check_workspace(ROBOT, _ws(0.01, 1), budget_s=-1)
    with pytest.raises(InputError, match="yaw"):
        Workspace([0, 0, 0.5, 0, 0, -4], [0, 0, 0.5, 0, 0, 4])
    with pytest.raises(InputError, match="x: lower bound"):
        Workspace([1, 0, 0.5, 0, 0, 0], [0, 0, 0.5, 0, 0, 0])


# --------------------------------------------------------------------------- #
# Dask
# --------------------------------------------------------------------------- #
def _same(a, b) -> None:
    assert (a.status, a.boxes, a.proved_volume, len(a.unresolved)) == (b.status, b.boxes, b.proved_volume, len(b.unresolved))
    if a.witness is not None:
        assert np.array_equal(a.witness.q2_lo, b.witness.q2_lo) and np.array_equal(a.witness.q1, b.witness.q1)


HARD = (_with_tol(1e-3), _ws(0.15, 15, yaw=30))


def test_a_local_cluster_gives_the_serial_verdict_also_when_a_worker_is_lost() -> None:
    from gough_dk_ros.workspace.distributed import cluster, dask_mapper

    serial_free = check_workspace(*HARD, reach=False, budget_s=None)
    serial_sing = check_workspace(ROBOT, SINGULAR_WS, reach=False, budget_s=None)
    with cluster(workers=2) as client:
        _same(check_workspace(*HARD, reach=False, budget_s=None, mapper=dask_mapper(client)), serial_free)
        _same(check_workspace(ROBOT, SINGULAR_WS, reach=False, budget_s=None, mapper=dask_mapper(client)), serial_sing)
        killed = []

        def kill_one(done, left, volume):
            if not killed and done > 500:  # during the next round: one worker process dies
                addr = sorted(client.scheduler_info()["workers"])[0]
                killed.append(addr)
                threading.Timer(0.02, lambda: _kill(client, addr)).start()

        lost = check_workspace(*HARD, reach=False, budget_s=None, mapper=dask_mapper(client), progress=kill_one)
        assert killed
        _same(lost, serial_free)


def _kill(client, addr) -> None:
    try:
        client.run(os._exit, 1, workers=[addr], wait=False)
    except Exception:  # the worker went away while answering: that is the point
        pass


# --------------------------------------------------------------------------- #
# Files and the command
# --------------------------------------------------------------------------- #
GOOD = {"workspace": {"x": [-0.01, 0.01], "y": [-0.01, 0.01], "z": [0.5, 0.52], "roll": [-1, 1], "pitch": [-1, 1], "yaw": [-1, 1]},
        "angle_unit": "deg"}


def run_cli(*argv):
    out = io.StringIO()
    code = cli.main(list(argv), stdout=out)
    return code, json.loads(out.getvalue())


def test_the_command_proves_plots_and_finds_witnesses(tmp_path) -> None:
    import yaml

    f = tmp_path / "ws.yaml"
    f.write_text(yaml.safe_dump({**GOOD, "tolerance": 5e-4}))
    code, out = run_cli("check-workspace", str(f), "--no-progress", "--plot", str(tmp_path / "a.png"))
    assert code == 0 and out["status"] == SINGULARITY_FREE and out["reachable"] is True and (tmp_path / "a.png").exists()
    g = tmp_path / "sing.yaml"
    g.write_text(yaml.safe_dump({**GOOD, "workspace": {**GOOD["workspace"], "yaw": [80, 100]}}))
    code, out = run_cli("check-workspace", str(g), "--no-progress", "--no-reach", "--section", "y,yaw", "--plot", str(tmp_path / "b.png"))
    assert code == 1 and out["status"] == SINGULAR and out["witness"]["sign_q1"] == -out["witness"]["sign_q2"]



def test_the_section_plot_marks_q1_the_unreachable_pose_and_its_fixed_coordinates() -> None:
    """The plot says where the section is (the four other coordinates, in
    the axes' units) and marks, on the section, the pose that proves a
    workspace unreachable and the witness's q1; its legend sits below the
    axes, covering no box."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    from gough_dk_ros.workspace.command import section_figure
    from gough_dk_ros.workspace.files import load_workspace

    config = Path(cli.__file__).resolve().parents[1] / "config"
    wf = load_workspace(config / "workspace_example.yaml")
    res = check_workspace(default_robot(), wf.workspace, keep_leaves=True)
    assert res.reachable is False and res.unreachable_pose is not None
    fig = section_figure(res, wf.workspace, ("x", "y"))
    ax = fig.axes[0]
    title, labels = ax.get_title(), [t.get_text() for t in ax.get_legend().get_texts()]
    z = wf.workspace.centre[2] * 1e3
    assert "not reachable" in title and f"z = {z:.4g} mm" in title and "yaw = 0 deg" in title and "x =" not in title
    assert "unreachable pose (projected)" in labels and not any(t.startswith("q1") for t in labels)
    (line,) = [l for l in ax.get_lines() if l.get_label().startswith("unreachable")]
    assert np.allclose(line.get_xydata()[0], res.unreachable_pose[:2] * 1e3)
    assert ax.get_legend().get_bbox_to_anchor().y1 < ax.get_window_extent().y0 + 1  # below the axes
    plt.close(fig)
    sing = load_workspace(config / "workspace_singular.yaml")
    res = check_workspace(default_robot(), sing.workspace, reach=False, keep_leaves=True)
    assert res.status == SINGULAR
    fig = section_figure(res, sing.workspace, ("y", "yaw"))
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "q1 (the other sign; projected)" in labels and "singular witness q2" in labels
    (q1,) = [l for l in ax.get_lines() if l.get_label().startswith("q1")]
    assert np.allclose(q1.get_xydata()[0], [res.witness.q1[1] * 1e3, np.degrees(res.witness.q1[5])])
    assert "reachable" not in ax.get_title() and "witness box q2" in ax.get_title()  # --no-reach: nothing said of it
    plt.close(fig)


BAD = {
    "not yaml": ("workspace: [\n", "invalid YAML"),
    "a list": ("- 1\n", "expected a mapping"),
    "unknown key": ("workspace: {}\nspeed: 1\n", "unknown key(s) ['speed']"),
    "missing coordinate": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0]}\n", "missing ['yaw']"),
    "unknown coordinate": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0], w: [0, 0]}\n", "unknown ['w']"),
    "not a pair": ("workspace: {x: [0], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\n", "workspace.x: expected [lo, hi]"),
    "string": ("workspace: {x: [0, '1'], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\n", "workspace.x: expected a number"),
    "nan": ("workspace: {x: [0, .nan], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\n", "finite"),
    "huge": ("workspace: {x: [0, 1.0e999], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\n", "beyond the range"),
    "reversed": ("workspace: {x: [1, 0], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\n", "x: lower bound"),
    "angle too big": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 200]}\nangle_unit: deg\n", "workspace.yaw: angles must lie within [-180, 180] deg"),
    "angle too big, in rad": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 4]}\n", "within [-pi, pi] rad"),
    "bad unit": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\nangle_unit: grad\n", "angle_unit"),
    "negative tolerance": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\ntolerance: -1\n", "tolerance"),
    "bad geometry": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\ngeometry: D\n", "geometry"),
    "zero budget": ("workspace: {x: [0, 1], y: [0, 1], z: [0, 1], roll: [0, 0], pitch: [0, 0], yaw: [0, 0]}\nbudget_s: 0\n", "budget_s"),
    "duplicate key": ("workspace: {}\nworkspace: {}\n", "workspace"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_every_malformed_workspace_file_gets_a_clear_error(case, tmp_path, capsys) -> None:
    text, needle = BAD[case]
    f = tmp_path / "ws.yaml"
    f.write_text(text)
    code, out = run_cli("check-workspace", str(f), "--no-progress")
    assert code == 2 and needle in out["error"], out
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [(["--tolerance", "-1"], "--tolerance"), (["--budget", "0"], "--budget"),
                                          (["--workers", "0"], "--workers"), (["--section", "x,x"], "--section"),
                                          (["--plot", "/no/such/dir/p.png"], "does not exist")])
def test_bad_command_lines_get_a_clear_error(argv, needle, tmp_path) -> None:
    import yaml

    f = tmp_path / "ws.yaml"
    f.write_text(yaml.safe_dump(GOOD))
    code, out = run_cli("check-workspace", str(f), "--no-progress", *argv)
    assert code == 2 and needle in out["error"]


_ANY = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
                    lambda ch: st.lists(ch, max_size=4) | st.dictionaries(st.sampled_from(
                        ["workspace", "x", "y", "z", "roll", "pitch", "yaw", "angle_unit", "tolerance", "geometry", "budget_s"]), ch, max_size=7),
                    max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(_ANY)
def test_any_workspace_structure_gives_a_workspace_or_a_clear_error(data) -> None:
    try:
        workspace_from_dict(data, "fuzz.yaml")
    except InputError as exc:
        assert str(exc)


def test_a_joint_cone_violation_is_a_certified_unreachable_pose() -> None:
    """The paper's first workspace on the default robot: every leg within its
    stroke, but some pose tilts a leg beyond the 15.5° cone."""
    from gough_dk_ros.kinematics import platform_points_in_base

    res = check_workspace(ROBOT, _ws(0.05, 5), reach=True)
    assert res.status == SINGULARITY_FREE and res.reachable is False
    q = res.unreachable_pose
    v = platform_points_in_base(ROBOT.platform_points, make_pose(q[:3], quaternion_from_rpy(*q[3:]))) - ROBOT.base_points
    length = np.linalg.norm(v, axis=1)
    tilt = np.arccos(np.sum(v * ROBOT.base_joint_axes, axis=1) / length)
    assert np.all((length > ROBOT.leg_range[:, 0]) & (length < ROBOT.leg_range[:, 1]))
    assert np.max(tilt) > ROBOT.base_joint_max_angle
