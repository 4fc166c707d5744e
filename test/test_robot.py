"""Tests of gough_dk_ros.robot: the default robot, round trips, validation."""

from __future__ import annotations

import copy
import math
import pickle
import re
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from gough_dk_ros.errors import ModelError
from gough_dk_ros.robot import (
    ARCHITECTURES,
    ATTACHMENT_321,
    GRANDON_321_READINGS,
    PLANAR_66_POSE,
    Robot,
    canonical_triangle,
    default_robot,
    grandon_321,
    load_robot,
    planar_66_instance,
    random_planar_robot,
    to_dict,
    robot_from_dict,
)

HOME_HEIGHT = 0.512414  # documented in data/default_robot.yaml
BASE_ANGLES = np.deg2rad([-10, 10, 110, 130, 230, 250])
PLATFORM_ANGLES = np.deg2rad([-50, 50, 70, 170, 190, 290])
ARRAY_FIELDS = ("base_points", "platform_points", "leg_range", "sensor_error", "leg_offsets")


def raises_on(field: str) -> Any:
    """``pytest.raises`` for a ModelError whose message starts with ``field``."""
    return pytest.raises(ModelError, match=rf"^{re.escape(field)}: ")


def valid_dict() -> dict[str, Any]:
    """A fresh, valid robot mapping with the required keys only."""
    d = to_dict(default_robot())
    required = ("base_points", "platform_points", "leg_length_range", "sensor_error")
    return {k: copy.deepcopy(d[k]) for k in required}


def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), built from elementary rotations."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quat_to_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# --------------------------------------------------------------------------- #
# Default robot: sizes from the spec, checked from the geometry
# --------------------------------------------------------------------------- #
def test_default_robot_sizes() -> None:
    r = default_robot()
    np.testing.assert_allclose(np.linalg.norm(r.base_points, axis=1), 0.133, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(r.platform_points, axis=1), 0.079, atol=1e-6)
    np.testing.assert_array_equal(r.base_points[:, 2], 0.0)
    np.testing.assert_array_equal(r.platform_points[:, 2], 0.0)
    np.testing.assert_allclose(np.arctan2(r.base_points[:, 1], r.base_points[:, 0]),
                               np.angle(np.exp(1j * BASE_ANGLES)), atol=1e-5)
    np.testing.assert_allclose(np.arctan2(r.platform_points[:, 1], r.platform_points[:, 0]),
                               np.angle(np.exp(1j * PLATFORM_ANGLES)), atol=1e-5)
    np.testing.assert_array_equal(r.sensor_error, 5e-6)
    np.testing.assert_array_equal(r.leg_offsets, 0.0)
    np.testing.assert_array_equal(r.leg_range, [[0.45, 0.60]] * 6)
    assert r.base_joint_axes is not None and r.base_joint_max_angle == 0.27


def test_default_robot_home_pose() -> None:
    """At the documented home pose the legs are ~0.52 m, in range, joint-feasible, non-singular."""
    r = default_robot()
    platform = r.platform_points + np.array([0.0, 0.0, HOME_HEIGHT])  # identity orientation
    legs = platform - r.base_points
    lengths = np.linalg.norm(legs, axis=1)
    np.testing.assert_allclose(lengths, 0.52, atol=0.02)
    np.testing.assert_allclose(lengths, 0.52, atol=1e-6)  # the documented precision
    assert np.all((r.leg_range[:, 0] < lengths) & (lengths < r.leg_range[:, 1]))
    u = legs / lengths[:, None]
    assert r.base_joint_axes is not None and r.base_joint_max_angle is not None
    angles = np.arccos(np.clip(np.sum(u * r.base_joint_axes, axis=1), -1, 1))
    assert np.all(angles < r.base_joint_max_angle)
    # Inverse Jacobian rows [u_i, b_i x u_i]; moments scaled by the platform radius.
    jac = np.column_stack([u, np.cross(r.platform_points, u) / 0.079])
    assert np.linalg.cond(jac) < 1e3


# --------------------------------------------------------------------------- #
# Round trips and loading
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize(
    "robot",
    [default_robot(), planar_66_instance(), random_planar_robot(np.random.default_rng(3))],
    ids=["default", "planar_66", "random"],
)
def test_dict_round_trip(robot: Robot) -> None:
    again = robot_from_dict(to_dict(robot))
    assert again == robot
    assert hash(again) == hash(robot)
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(again, name), getattr(robot, name))


def test_yaml_file_round_trip(tmp_path: Path) -> None:
    robot = default_robot()
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(to_dict(robot)), encoding="utf-8")
    assert load_robot(path) == robot
    assert load_robot(str(path)) == robot


def test_load_robot_minimal_file(tmp_path: Path) -> None:
    path = tmp_path / "minimal.yaml"
    path.write_text(yaml.safe_dump(valid_dict()), encoding="utf-8")
    robot = load_robot(path)
    assert robot.name == "robot"
    assert robot.planarity_tolerance == 1e-9
    assert robot.base_joint_axes is None and robot.base_joint_max_angle is None
    np.testing.assert_array_equal(robot.leg_offsets, np.zeros(6))


def test_per_leg_forms_equal_broadcast_forms() -> None:
    short = valid_dict()
    long = valid_dict()
    long["leg_length_range"] = [[0.45, 0.60]] * 6
    long["sensor_error"] = [5.0e-6] * 6
    assert robot_from_dict(short) == robot_from_dict(long)


def test_arrays_are_read_only_copies() -> None:
    base = np.array(valid_dict()["base_points"])
    d = valid_dict()
    d["base_points"] = base
    robot = robot_from_dict(d)
    base[0, 0] = 99.0  # the caller's array is not shared
    assert robot.base_points[0, 0] != 99.0
    for r in (robot, default_robot()):
        for name in (*ARRAY_FIELDS, "base_joint_axes"):
            arr = getattr(r, name)
            if arr is None:
                continue
            assert arr.dtype == np.float64
            assert not arr.flags.writeable
            with pytest.raises(ValueError):
                arr[0] = 0.0
    with pytest.raises(AttributeError):
        robot.name = "other"  # type: ignore[misc]


def test_copies_stay_read_only_and_equal() -> None:
    r = default_robot()
    for other in (pickle.loads(pickle.dumps(r)), copy.deepcopy(r), copy.copy(r)):
        assert other == r
        assert not other.base_points.flags.writeable


def test_robot_built_in_code_is_validated() -> None:
    r = default_robot()
    with raises_on("leg_range"):
        Robot(r.base_points, r.platform_points, np.array([[0.6, 0.45]] * 6), r.sensor_error)
    with raises_on("sensor_error"):
        Robot(r.base_points, r.platform_points, r.leg_range, ["5e-6"] * 6)


def test_base_joint_axes_are_normalised() -> None:
    d = valid_dict()
    d["base_joint_axes"] = [[0.0, 0.0, 2.0]] * 5 + [[3.0, 0.0, 4.0]]
    d["base_joint_max_angle"] = 1.0
    r = robot_from_dict(d)
    assert r.base_joint_axes is not None
    np.testing.assert_allclose(np.linalg.norm(r.base_joint_axes, axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(r.base_joint_axes[5], [0.6, 0.0, 0.8])


# --------------------------------------------------------------------------- #
# Malformed inputs: one ModelError naming the field each
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("key", ["base_points", "platform_points", "leg_length_range", "sensor_error"])
def test_missing_required_key(key: str) -> None:
    d = valid_dict()
    del d[key]
    with raises_on(key) as exc:
        robot_from_dict(d)
    assert exc.value.field == key
    assert "missing" in str(exc.value)


def test_unknown_key() -> None:
    d = valid_dict()
    d["sensor_eror"] = 1.0e-6
    with raises_on("sensor_eror") as exc:
        robot_from_dict(d)
    assert "unknown key" in str(exc.value)


def _set(d: dict[str, Any], key: str, index: tuple[int, ...], value: Any) -> None:
    if not index:
        d[key] = value
        return
    target = d[key]
    for i in index[:-1]:
        target = target[i]
    target[index[-1]] = value


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("base_points", [[0.1, 0.0, 0.0]] * 5),
        ("platform_points", [[0.1, 0.0]] * 6),
        ("base_points", [[0.1, 0.0, 0.0, 0.0]] * 6),
        ("leg_length_range", [[0.45, 0.60]] * 5),
        ("leg_length_range", [[0.45, 0.55, 0.60]] * 6),
        ("leg_length_range", [0.45]),
        ("sensor_error", [5.0e-6] * 5),
        ("leg_offsets", [0.0] * 7),
        ("base_points", [[0.1, 0.0, 0.0]] * 5 + [[0.1, 0.0]]),
        ("base_points", 0.1),
        ("platform_points", None),
        ("base_joint_axes", [[0.0, 0.0, 1.0]] * 5),
    ],
)
def test_wrong_counts_and_shapes(key: str, value: Any) -> None:
    d = valid_dict()
    d[key] = value
    if key == "base_joint_axes":
        d["base_joint_max_angle"] = 0.9
    with raises_on(key):
        robot_from_dict(d)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize(
    ("key", "index"),
    [
        ("base_points", (2, 1)),
        ("platform_points", (0, 2)),
        ("leg_length_range", (1,)),
        ("sensor_error", ()),
        ("leg_offsets", (4,)),
        ("planarity_tolerance", ()),
        ("base_joint_axes", (3, 0)),
        ("base_joint_max_angle", ()),
    ],
)
def test_non_finite_values(key: str, index: tuple[int, ...], bad: float) -> None:
    d = valid_dict()
    d["leg_offsets"] = [0.0] * 6
    d["base_joint_axes"] = [[0.0, 0.0, 1.0] for _ in range(6)]
    d["base_joint_max_angle"] = 0.9
    _set(d, key, index, bad)
    with raises_on(key):
        robot_from_dict(d)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ([0.60, 0.45], "must be <"),
        ([0.50, 0.50], "must be <"),
        ([-0.10, 0.60], "must be > 0"),
        ([0.0, 0.60], "must be > 0"),
        ([[0.45, 0.60]] * 3 + [[0.7, 0.6]] + [[0.45, 0.60]] * 2, "leg 4"),  # the fourth, counted from 1
    ],
)
def test_bad_leg_length_range(value: Any, text: str) -> None:
    d = valid_dict()
    d["leg_length_range"] = value
    with raises_on("leg_length_range") as exc:
        robot_from_dict(d)
    assert text in str(exc.value)


@pytest.mark.parametrize("value", [-1.0e-6, [5.0e-6] * 5 + [-1.0e-9]])
def test_negative_sensor_error(value: Any) -> None:
    d = valid_dict()
    d["sensor_error"] = value
    with raises_on("sensor_error") as exc:
        robot_from_dict(d)
    assert ">= 0" in str(exc.value)


def test_zero_sensor_error_is_allowed() -> None:
    d = valid_dict()
    d["sensor_error"] = 0.0
    np.testing.assert_array_equal(robot_from_dict(d).sensor_error, 0.0)


@pytest.mark.parametrize("bad", ["0.1", True, False, None, [0.1]])
@pytest.mark.parametrize(
    ("key", "index"),
    [
        ("base_points", (0, 0)),
        ("platform_points", (5, 2)),
        ("leg_length_range", (0,)),
        ("sensor_error", ()),
        ("sensor_error", None),
        ("leg_offsets", (2,)),
        ("planarity_tolerance", ()),
        ("base_joint_max_angle", ()),
    ],
)
def test_non_numeric_entries(key: str, index: tuple[int, ...] | None, bad: Any) -> None:
    """Strings, bools, nulls and lists where a number is expected."""
    d = valid_dict()
    d["leg_offsets"] = [0.0] * 6
    d["base_joint_axes"] = [[0.0, 0.0, 1.0]] * 6
    d["base_joint_max_angle"] = 0.9
    if index is None:  # per-leg form
        d[key] = [5.0e-6] * 6
        index = (3,)
    _set(d, key, index, bad)
    with raises_on(key):
        robot_from_dict(d)


def test_a_number_given_as_text_gets_a_hint() -> None:
    d = valid_dict()
    d["sensor_error"] = "5e-6"
    with raises_on("sensor_error") as exc:
        robot_from_dict(d)
    assert "quoted number" in str(exc.value)


@pytest.mark.parametrize("text, value", [("5e-6", 5e-6), ("1.0e-5", 1e-5), ("+2E-6", 2e-6), ("5.0e-6", 5e-6)])
def test_yaml_12_floats_are_numbers(tmp_path, text, value) -> None:
    """YAML 1.2 (and Python's repr) write 5e-6; PyYAML's YAML 1.1 resolver
    read it as a string."""
    d = valid_dict()
    d.pop("sensor_error")
    f = tmp_path / "r.yaml"
    f.write_text(yaml.safe_dump(d) + f"sensor_error: {text}\n")
    assert (load_robot(f).sensor_error == value).all()


@pytest.mark.parametrize("entry, needle", [
    ("1" * 400, "400 digits"),
    ("1e400", "beyond the range of doubles"),
    ("-1.0e+999", "beyond the range of doubles"),
])
def test_out_of_range_numbers_get_their_own_message(tmp_path, entry, needle) -> None:
    d = valid_dict()
    d.pop("planarity_tolerance", None)
    f = tmp_path / "r.yaml"
    f.write_text(yaml.safe_dump(d) + f"planarity_tolerance: {entry}\n")
    with pytest.raises(ModelError) as exc:
        load_robot(f)
    assert needle in str(exc.value) and exc.value.field in ("planarity_tolerance", "robot_file"), str(exc.value)


def test_deeply_nested_yaml_is_a_clear_error(tmp_path) -> None:
    f = tmp_path / "r.yaml"
    f.write_text("name: " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ModelError, match="nested too deeply|invalid YAML"):
        load_robot(f)
    f.write_text("name:\n" + "".join("  " * k + "a:\n" for k in range(1, 3000)))
    with pytest.raises(ModelError):
        load_robot(f)


def test_a_huge_joint_axis_component_is_not_normalised_to_zero() -> None:
    d = valid_dict()
    d["base_joint_axes"] = [[0.0, 0.0, 1.0]] * 5 + [[0.0, 1.0e308, 1.0]]
    d["base_joint_max_angle"] = 0.3
    axes = robot_from_dict(d).base_joint_axes
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0) and axes[5, 1] == pytest.approx(1.0)


@pytest.mark.parametrize("name", [3, "", None, ["robot"]])
def test_bad_name(name: Any) -> None:
    d = valid_dict()
    d["name"] = name
    with raises_on("name"):
        robot_from_dict(d)


@pytest.mark.parametrize("tol", [0.0, -1.0e-9])
def test_bad_planarity_tolerance(tol: float) -> None:
    d = valid_dict()
    d["planarity_tolerance"] = tol
    with raises_on("planarity_tolerance"):
        robot_from_dict(d)


def test_collinear_platform() -> None:
    d = valid_dict()
    d["platform_points"] = [[0.02 * i - 0.05, 0.01 * i, 0.0] for i in range(6)]
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    assert "collinear" in str(exc.value) and "relative tolerance" in str(exc.value)


def test_nearly_collinear_platform() -> None:
    d = valid_dict()
    pts = [[0.02 * i - 0.05, 0.0, 0.0] for i in range(6)]
    pts[3][1] = 1e-9  # a 1 nm bump over a 10 cm line
    d["platform_points"] = pts
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    assert "collinear" in str(exc.value)


@pytest.mark.parametrize(("i", "j"), [(1, 4), (0, 5), (2, 3)])
def test_duplicate_legs(i: int, j: int) -> None:
    d = valid_dict()
    d["base_points"][j] = list(d["base_points"][i])
    d["platform_points"][j] = list(d["platform_points"][i])
    with raises_on("base_points") as exc:
        robot_from_dict(d)
    assert f"legs {min(i, j)} and {max(i, j)}" in str(exc.value)


def test_shared_joints_are_legal() -> None:
    """3-2-1 and 3-3 robots share joints between legs."""
    d = valid_dict()
    d["base_points"][1] = list(d["base_points"][0])
    d["platform_points"][3] = list(d["platform_points"][2])
    robot_from_dict(d)


def test_non_planar_platform_reports_distance_and_tolerance() -> None:
    d = valid_dict()
    d["platform_points"][2][2] = 1.0e-4
    d["planarity_tolerance"] = 2.5e-7
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    message = str(exc.value)
    assert "not planar" in message
    assert "2.5e-07 m" in message  # the tolerance used
    assert "point 2" in message
    # The same platform passes with a tolerance above its measured distance.
    d["planarity_tolerance"] = 1.0e-4
    robot_from_dict(d)


def test_tilted_planar_platform_is_accepted() -> None:
    d = valid_dict()
    tilt = rot_zyx(0.3, -0.2, 0.1)
    d["platform_points"] = (np.array(d["platform_points"]) @ tilt.T + [0.0, 0.0, 0.05]).tolist()
    robot_from_dict(d)


@pytest.mark.parametrize(
    ("changes", "field", "text"),
    [
        ({"base_joint_axes": [[0.0, 0.0, 1.0]] * 5 + [[0.0, 0.0, 0.0]]}, "base_joint_axes", "zero length"),
        ({"base_joint_max_angle": 0.0}, "base_joint_max_angle", "(0, pi]"),
        ({"base_joint_max_angle": -0.5}, "base_joint_max_angle", "(0, pi]"),
        ({"base_joint_max_angle": 3.2}, "base_joint_max_angle", "(0, pi]"),
        ({"base_joint_max_angle": None}, "base_joint_max_angle", "together"),
        ({"base_joint_axes": None}, "base_joint_axes", "together"),
        ({"base_joint_axes": [[0.0, 0.0, 1.0]] * 6 + [[0.0, 1.0, 0.0]]}, "base_joint_axes", "shape"),
        ({"base_joint_axes": "up"}, "base_joint_axes", "got str"),
    ],
)
def test_bad_base_joints(changes: dict[str, Any], field: str, text: str) -> None:
    d = valid_dict()
    d["base_joint_axes"] = [[0.0, 0.0, 1.0]] * 6
    d["base_joint_max_angle"] = 0.9
    d.update(changes)
    d = {k: v for k, v in d.items() if v is not None}
    with raises_on(field) as exc:
        robot_from_dict(d)
    assert text in str(exc.value)


def test_max_angle_pi_is_allowed() -> None:
    d = valid_dict()
    d["base_joint_axes"] = [[0.0, 0.0, 1.0]] * 6
    d["base_joint_max_angle"] = math.pi
    assert robot_from_dict(d).base_joint_max_angle == math.pi


def test_from_dict_rejects_non_mapping() -> None:
    with raises_on("robot"):
        robot_from_dict([1, 2, 3])  # type: ignore[arg-type]


# --------------------------------------------------------------------------- #
# File-level problems: field robot_file, message names the path
# --------------------------------------------------------------------------- #
def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with raises_on("robot_file") as exc:
        load_robot(path)
    assert str(path) in str(exc.value)


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with raises_on("robot_file") as exc:
        load_robot(tmp_path)
    assert str(tmp_path) in str(exc.value)


def test_yaml_syntax_error_reports_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nbase_points: [[0.1, 0.2, 0.0]\nsensor_error: 1.0e-6\n", encoding="utf-8")
    with raises_on("robot_file") as exc:
        load_robot(path)
    message = str(exc.value)
    assert str(path) in message
    assert re.search(r"line \d+, column \d+", message)


@pytest.mark.parametrize(("text", "what"), [("- 1\n- 2\n", "list"), ("just a string\n", "str"), ("", "empty")])
def test_yaml_top_level_not_a_mapping(tmp_path: Path, text: str, what: str) -> None:
    path = tmp_path / "top.yaml"
    path.write_text(text, encoding="utf-8")
    with raises_on("robot_file") as exc:
        load_robot(path)
    assert str(path) in str(exc.value) and what in str(exc.value)


def test_yaml_duplicate_key(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    body = yaml.safe_dump(valid_dict()) + "sensor_error: 1.0e-3\n"
    path.write_text(body, encoding="utf-8")
    with raises_on("robot_file") as exc:
        load_robot(path)
    assert "duplicate key 'sensor_error'" in str(exc.value)
    assert re.search(r"line \d+", str(exc.value))


def test_errors_from_a_file_name_the_yaml_key_and_the_path(tmp_path: Path) -> None:
    d = valid_dict()
    d["leg_length_range"] = [0.6, 0.45]
    path = tmp_path / "legs.yaml"
    path.write_text(yaml.safe_dump(d), encoding="utf-8")
    with raises_on("leg_length_range") as exc:
        load_robot(path)
    assert exc.value.field == "leg_length_range"
    assert str(path) in str(exc.value)


# --------------------------------------------------------------------------- #
# Generated instances
# --------------------------------------------------------------------------- #
def test_planar_66_pose_quaternion() -> None:
    position, quat = PLANAR_66_POSE
    assert position == (0.02, -0.01, 0.6)
    assert len(quat) == 4 and all(isinstance(c, float) for c in quat)
    assert math.isclose(sum(c * c for c in quat), 1.0, rel_tol=1e-15)
    assert quat[3] > 0
    expected = rot_zyx(math.radians(5), math.radians(-3), math.radians(8))
    np.testing.assert_allclose(quat_to_matrix(quat), expected, atol=1e-15)


def test_planar_66_instance() -> None:
    robot = planar_66_instance()
    assert robot == planar_66_instance()  # deterministic
    np.testing.assert_array_equal(robot.platform_points[:, 2], 0.0)
    np.testing.assert_array_equal(robot.leg_range, [[0.3, 1.2]] * 6)
    np.testing.assert_array_equal(robot.sensor_error, 5e-6)
    np.testing.assert_allclose(np.linalg.norm(robot.base_points, axis=1), 0.5, atol=0.015)
    np.testing.assert_allclose(np.linalg.norm(robot.platform_points, axis=1), 0.3, atol=0.015)
    position, quat = PLANAR_66_POSE
    points = robot.platform_points @ quat_to_matrix(quat).T + np.array(position)
    lengths = np.linalg.norm(points - robot.base_points, axis=1)
    assert np.all((0.3 < lengths) & (lengths < 1.2))


@pytest.mark.parametrize("seed", [0, 1, 1788])
def test_random_planar_robot_layout(seed: int) -> None:
    jitter = 0.02
    robot = random_planar_robot(np.random.default_rng(seed), jitter=jitter, name="r")
    assert robot == random_planar_robot(np.random.default_rng(seed), jitter=jitter, name="r")
    assert robot.name == "r"
    ideal_base = 0.5 * np.column_stack([np.cos(BASE_ANGLES), np.sin(BASE_ANGLES)])
    ideal_plat = 0.3 * np.column_stack([np.cos(PLATFORM_ANGLES), np.sin(PLATFORM_ANGLES)])
    assert np.all(np.abs(robot.base_points[:, :2] - ideal_base) <= jitter + 1e-15)
    assert np.all(np.abs(robot.platform_points[:, :2] - ideal_plat) <= jitter + 1e-15)
    np.testing.assert_array_equal(robot.base_points[:, 2], 0.0)
    np.testing.assert_array_equal(robot.platform_points[:, 2], 0.0)


def test_random_planar_robot_without_jitter_is_the_ideal_layout() -> None:
    robot = random_planar_robot(np.random.default_rng(0), jitter=0.0)
    np.testing.assert_allclose(np.linalg.norm(robot.base_points, axis=1), 0.5, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(robot.platform_points, axis=1), 0.3, rtol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"base_radius": 0.0}, "base_radius"), ({"platform_radius": -0.1}, "platform_radius"),
     ({"jitter": -0.01}, "jitter"), ({"leg_range": (1.2, 0.3)}, "leg_range")],
)
def test_random_planar_robot_bad_arguments(kwargs: dict[str, Any], field: str) -> None:
    with raises_on(field):
        random_planar_robot(np.random.default_rng(0), **kwargs)


# --------------------------------------------------------------------------- #
# Uncertain geometry (Merlet §4.2.4) and the 3-2-1 robot (Grandon-Daney-Papegay)
# --------------------------------------------------------------------------- #
# Table 1 of Grandon-Daney-Papegay, mm, as decimal text: a string is exact, a
# pair is an interval.
TABLE_1_BASE_MM: list[list[Any]] = [
    ["0", "0", "0"],
    [("1000", "1001"), "0", "0"],
    [("799", "800"), ("1199", "1200"), "0"],
    [("1800", "1801"), ("400", "401"), ("199", "200")],
    [("2099", "2100"), ("900", "901"), ("99", "100")],
    [("1300", "1301"), ("2199", "2200"), ("200", "201")],
]
TABLE_1_DISTANCES_MM = [("1489", "1490"), ("1256", "1257"), ("1799", "1800")]
TABLE_1_LEGS_MM = [("1100", "1110"), ("900", "910"), ("1203", "1213"),
                   ("855", "865"), ("801", "811"), ("872", "882")]
TOLERANCE_OF = {"base_points": "base_tolerance", "platform_points": "platform_tolerance",
                "leg_offsets": "leg_offset_tolerance"}


def mm(text: str) -> Fraction:
    return Fraction(text) / 1000


def encloses(nominal: float, tol: float, lo: Fraction, hi: Fraction) -> bool:
    """``[nominal - tol, nominal + tol]`` (exact rationals) contains ``[lo, hi]``."""
    return Fraction(nominal) - Fraction(tol) <= lo and hi <= Fraction(nominal) + Fraction(tol)


def valid_321_dict() -> dict[str, Any]:
    """A valid 3-2-1 robot mapping, platform given as its 3 points."""
    return {
        "architecture": "3-2-1",
        "base_points": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.8, 1.2, 0.0],
                        [1.8, 0.4, 0.2], [2.1, 0.9, 0.1], [1.3, 2.2, 0.2]],
        "platform_points": [[0.0, 0.0, 0.0], [1.49, 0.0, 0.0], [0.19, 1.24, 0.0]],
        "leg_length_range": [0.5, 1.5],
        "sensor_error": 0.005,
    }


def valid_321_distances_dict() -> dict[str, Any]:
    """A valid 3-2-1 robot mapping, platform given by its distances."""
    d = valid_321_dict()
    del d["platform_points"]
    d["platform_distances"] = [[1.489, 1.49], [1.256, 1.257], [1.799, 1.8]]
    return d


def test_new_fields_default_to_no_uncertainty() -> None:
    r = default_robot()
    assert ARCHITECTURES == ("gough", "3-2-1")
    assert r.architecture == "gough" and r.platform_distances is None
    for name, shape in (("base_tolerance", (6, 3)), ("platform_tolerance", (6, 3)),
                        ("leg_offset_tolerance", (6,))):
        arr = getattr(r, name)
        assert arr.shape == shape and not arr.flags.writeable
        np.testing.assert_array_equal(arr, 0.0)
    assert not {"architecture", "base_tolerance", "platform_tolerance", "leg_offset_tolerance",
                "platform_distances"} & set(to_dict(r))


DECIMAL_INTERVALS = [("0.1", "0.3"), ("-0.0931", "-0.0929"), ("1.000", "1.001"), ("0.7", "0.7"),
                     ("-0.1", "0.2"), ("123.456789", "123.456790"), ("1e-300", "3e-300")]


@pytest.mark.parametrize(("lo", "hi"), DECIMAL_INTERVALS)
@pytest.mark.parametrize(("key", "index"), [("base_points", (3, 1)), ("platform_points", (2, 0)),
                                            ("leg_offsets", (4,))])
def test_interval_entry_contains_the_decimal_interval(
    key: str, index: tuple[int, ...], lo: str, hi: str
) -> None:
    d = valid_dict()
    d["leg_offsets"] = [0.0] * 6
    _set(d, key, index, [float(lo), float(hi)])
    r = robot_from_dict(d)
    nominal, tol = getattr(r, key)[index], getattr(r, TOLERANCE_OF[key])[index]
    assert encloses(nominal, tol, Fraction(lo), Fraction(hi))
    ulp = Fraction(float(np.spacing(max(abs(float(lo)), abs(float(hi))))))
    assert Fraction(tol) - (Fraction(hi) - Fraction(lo)) / 2 <= 4 * ulp  # and tight


@pytest.mark.parametrize("form", ["{v} ± {h}", "{v} +- {h}", "{v}+/-{h}", " {v}±{h} "])
@pytest.mark.parametrize(("v", "h"), [("0.1", "0.001"), ("-0.0931", "0.0000005"), ("1.0005", "0.0005"),
                                      ("0.3", "0"), ("7e-310", "0"), ("-2", "1e-3")])
def test_plus_minus_entry_contains_the_decimal_interval(form: str, v: str, h: str) -> None:
    d = valid_dict()
    text = form.format(v=v, h=h)
    d["base_points"][4][0] = text
    d["leg_offsets"] = [0.0, text, 0.0, 0.0, 0.0, 0.0]
    r = robot_from_dict(d)
    lo, hi = Fraction(v) - Fraction(h), Fraction(v) + Fraction(h)
    assert r.base_points[4, 0] == float(v) and r.leg_offsets[1] == float(v)
    assert encloses(r.base_points[4, 0], r.base_tolerance[4, 0], lo, hi)
    assert encloses(r.leg_offsets[1], r.leg_offset_tolerance[1], lo, hi)
    assert r.base_tolerance[4, 0] > 0.0  # even "v ± 0": the decimal v need not be a double


_DECIMAL = st.decimals(min_value=-5, max_value=5, places=9, allow_nan=False, allow_infinity=False)
_WIDTH = st.decimals(min_value=0, max_value=1, places=9, allow_nan=False, allow_infinity=False)


@settings(max_examples=150, deadline=None)
@given(lo=_DECIMAL, width=_WIDTH, v=_DECIMAL, h=_WIDTH, extra=st.sampled_from([0.0, 1e-3, 3.3e-7]))
def test_yaml_decimal_text_is_enclosed(lo: Any, width: Any, v: Any, h: Any, extra: float) -> None:
    """Decimal text through the YAML parser, plus a tolerance key: still enclosed."""
    hi = lo + width
    d = valid_dict()
    d["base_points"][3][1] = yaml.safe_load(f"[{lo:f}, {hi:f}]")
    d["leg_offsets"] = [yaml.safe_load(f"'{v:f} +- {h:f}'")] + [0.0] * 5
    d["base_tolerance"] = extra
    d["leg_offset_tolerance"] = extra
    r = robot_from_dict(d)
    e = Fraction(extra)
    assert encloses(r.base_points[3, 1], r.base_tolerance[3, 1], Fraction(lo) - e, Fraction(hi) + e)
    assert encloses(r.leg_offsets[0], r.leg_offset_tolerance[0], Fraction(v) - Fraction(h) - e,
                    Fraction(v) + Fraction(h) + e)
    assert r.base_tolerance[0, 0] == extra  # a plain coordinate takes the key's half-width as is


def test_tolerance_keys_broadcast_and_add() -> None:
    d = valid_dict()
    d["base_points"][3][1] = [0.1, 0.3]
    d["base_tolerance"] = 0.001
    d["platform_tolerance"] = [[1e-4, 2e-4, 3e-4]] * 6
    d["leg_offset_tolerance"] = [1e-5] * 6
    r = robot_from_dict(d)
    assert encloses(r.base_points[3, 1], r.base_tolerance[3, 1],
                    Fraction("0.1") - Fraction(0.001), Fraction("0.3") + Fraction(0.001))
    mask = np.ones((6, 3), bool)
    mask[3, 1] = False
    np.testing.assert_array_equal(r.base_tolerance[mask], 0.001)
    np.testing.assert_array_equal(r.platform_tolerance, [[1e-4, 2e-4, 3e-4]] * 6)
    np.testing.assert_array_equal(r.leg_offset_tolerance, 1e-5)


@pytest.mark.parametrize(
    ("entry", "lo", "hi"),
    [([1.489, 1.49], "1.489", "1.490"), ("1.2565 ± 0.0005", "1.256", "1.257"),
     ("1.7995 +- 0.0005", "1.799", "1.800"), (1.5, "1.5", "1.5")],
)
@pytest.mark.parametrize("as_mapping", [False, True])
def test_distance_entry_contains_the_decimal_interval(entry: Any, lo: str, hi: str, as_mapping: bool) -> None:
    d = valid_321_distances_dict()
    rows: list[Any] = [[1.489, 1.49], [1.256, 1.257], [1.799, 1.8]]
    rows[0] = entry
    d["platform_distances"] = dict(zip(("b1b2", "b1b3", "b2b3"), rows)) if as_mapping else rows
    r = robot_from_dict(d)
    assert r.platform_distances is not None
    got_lo, got_hi = r.platform_distances[0]
    assert Fraction(got_lo) <= Fraction(lo) and Fraction(hi) <= Fraction(got_hi)
    assert Fraction(got_hi) - Fraction(got_lo) - (Fraction(hi) - Fraction(lo)) <= Fraction(1, 10**14)
    if isinstance(entry, float):
        assert got_lo == got_hi == entry  # a plain number is exact


def test_canonical_triangle() -> None:
    for sides in ((1.4895, 1.2565, 1.7995), (3.0, 4.0, 5.0), (1.0, 1.0, 1.0), (0.2, 0.9, 0.8)):
        p = canonical_triangle(*sides)
        assert p.shape == (3, 3)
        np.testing.assert_array_equal(p[0], 0.0)
        assert p[1, 1] == p[1, 2] == p[2, 2] == 0.0 and p[2, 1] > 0.0
        got = [np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[2] - p[0]), np.linalg.norm(p[2] - p[1])]
        np.testing.assert_allclose(got, sides, rtol=1e-14)
    np.testing.assert_array_equal(canonical_triangle(3.0, 4.0, 5.0)[2], [0.0, 4.0, 0.0])


@pytest.mark.parametrize("sides", [(1.0, 1.0, 2.0), (1.0, 1.0, 3.0), (0.0, 1.0, 1.0), (math.nan, 1.0, 1.0)])
def test_canonical_triangle_rejects_non_triangles(sides: tuple[float, float, float]) -> None:
    with raises_on("platform_distances"):
        canonical_triangle(*sides)


def test_321_three_point_form_expands_to_the_attachment_pattern() -> None:
    d = valid_321_dict()
    d["platform_points"][2] = [[0.189, 0.191], "1.24 ± 0.001", 0.0]
    r = robot_from_dict(d)
    three = np.array([[0.0, 0.0, 0.0], [1.49, 0.0, 0.0], [0.19, 1.24, 0.0]])
    np.testing.assert_allclose(r.platform_points, three[list(ATTACHMENT_321)], atol=1e-15)
    assert r.platform_tolerance[5, 0] > 0.0 and r.platform_tolerance[5, 1] > 0.0
    np.testing.assert_array_equal(r.platform_tolerance[:5], 0.0)
    out = to_dict(r)
    assert out["architecture"] == "3-2-1" and len(out["platform_points"]) == 3
    assert len(out["platform_tolerance"]) == 3


def test_321_distance_form_builds_the_canonical_triangle() -> None:
    r = robot_from_dict(valid_321_distances_dict())
    assert r.platform_distances is not None
    mid = r.platform_distances.mean(axis=1)
    np.testing.assert_array_equal(r.platform_points, canonical_triangle(*mid)[list(ATTACHMENT_321)])
    np.testing.assert_array_equal(r.platform_tolerance, 0.0)
    in_code = Robot(r.base_points, None, r.leg_range, r.sensor_error,  # type: ignore[arg-type]
                    architecture="3-2-1", platform_distances=r.platform_distances)
    assert in_code == r
    assert "platform_points" not in to_dict(r)


def _uncertain_robots() -> list[Robot]:
    r = default_robot()
    rng = np.random.default_rng(7)
    gough = Robot(r.base_points, r.platform_points, r.leg_range, r.sensor_error,
                  leg_offsets=rng.uniform(-1e-3, 1e-3, 6), base_tolerance=rng.uniform(0, 1e-4, (6, 3)),
                  platform_tolerance=rng.uniform(0, 1e-4, (6, 3)),
                  leg_offset_tolerance=rng.uniform(0, 1e-5, 6), name="toleranced")
    d = valid_321_dict()
    d["base_points"][4] = [[2.099, 2.1], "0.9005 ± 0.0005", 0.1]
    d["platform_points"][1] = [[1.489, 1.490], 0.0, 0.0]
    d["leg_offsets"] = ["0.001 ± 0.0001"] + [0.0] * 5
    three_points = robot_from_dict(d)
    dist = np.array([[1.0, 1.0], [1.2, 1.2], [1.5, 1.5]])  # zero-width distances
    exact = Robot(three_points.base_points, None, three_points.leg_range,  # type: ignore[arg-type]
                  three_points.sensor_error, architecture="3-2-1", platform_distances=dist)
    return [gough, three_points, grandon_321(), exact]


@pytest.mark.parametrize("robot", _uncertain_robots(), ids=["gough", "321_points", "321_distances", "321_exact"])
def test_uncertain_round_trip(robot: Robot, tmp_path: Path) -> None:
    again = robot_from_dict(to_dict(robot))
    assert again == robot and hash(again) == hash(robot)
    for name in (*ARRAY_FIELDS, "base_tolerance", "platform_tolerance", "leg_offset_tolerance"):
        np.testing.assert_array_equal(getattr(again, name), getattr(robot, name))
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(to_dict(robot)), encoding="utf-8")
    assert load_robot(path) == robot
    for other in (pickle.loads(pickle.dumps(robot)), copy.deepcopy(robot)):
        assert other == robot and not other.base_tolerance.flags.writeable


def test_one_ulp_distance_comes_back_as_an_enclosure() -> None:
    lo = 1.2
    dist = np.array([[1.0, 1.0], [lo, float(np.nextafter(lo, np.inf))], [1.5, 1.5]])
    base = robot_from_dict(valid_321_dict()).base_points
    r = Robot(base, None, [[0.5, 1.5]] * 6, [0.005] * 6,  # type: ignore[arg-type]
              architecture="3-2-1", platform_distances=dist)
    again = robot_from_dict(to_dict(r))
    assert again.platform_distances is not None
    assert again.platform_distances[1, 0] <= dist[1, 0] and dist[1, 1] <= again.platform_distances[1, 1]


def test_tolerances_are_part_of_equality() -> None:
    r = default_robot()
    tol = np.zeros((6, 3))
    tol[2, 1] = 1e-6
    other = Robot(r.base_points, r.platform_points, r.leg_range, r.sensor_error,
                  r.leg_offsets, r.name, r.planarity_tolerance, r.base_joint_axes,
                  r.base_joint_max_angle, base_tolerance=tol)
    assert other != r and hash(other) != hash(r)


# --------------------------------------------------------------------------- #
# The published example: Grandon-Daney-Papegay, Table 1
# --------------------------------------------------------------------------- #
def test_grandon_321_is_table_1() -> None:
    r = grandon_321(as_printed=True)
    assert r.name == "grandon_321" and r.architecture == "3-2-1"
    assert ATTACHMENT_321 == (0, 0, 0, 1, 1, 2)
    p = r.platform_points
    np.testing.assert_array_equal(p[[0, 1, 2, 3, 4, 5]], p[[0, 0, 0, 3, 3, 5]])
    assert len({tuple(p[i]) for i in (0, 3, 5)}) == 3
    for i, row in enumerate(TABLE_1_BASE_MM):
        for j, entry in enumerate(row):
            lo, hi = (mm(entry), mm(entry)) if isinstance(entry, str) else (mm(entry[0]), mm(entry[1]))
            assert encloses(r.base_points[i, j], r.base_tolerance[i, j], lo, hi), (i, j)
            assert Fraction(r.base_tolerance[i, j]) - (hi - lo) / 2 <= Fraction(1, 10**15)
            if lo == hi == 0:
                assert r.base_points[i, j] == 0.0 and r.base_tolerance[i, j] == 0.0
    assert r.platform_distances is not None
    for (lo_f, hi_f), (lo, hi) in zip(r.platform_distances.tolist(), TABLE_1_DISTANCES_MM):
        assert Fraction(lo_f) <= mm(lo) and mm(hi) <= Fraction(hi_f)
        assert Fraction(hi_f) - Fraction(lo_f) - (mm(hi) - mm(lo)) <= Fraction(1, 10**15)
    sides = [np.linalg.norm(p[3] - p[0]), np.linalg.norm(p[5] - p[0]), np.linalg.norm(p[5] - p[3])]
    np.testing.assert_allclose(sides, [1.4895, 1.2565, 1.7995], rtol=1e-14)
    np.testing.assert_array_equal(r.platform_tolerance, 0.0)
    np.testing.assert_array_equal(r.leg_offsets, 0.0)
    np.testing.assert_array_equal(r.leg_offset_tolerance, 0.0)
    np.testing.assert_array_equal(r.sensor_error, 0.005)
    np.testing.assert_array_equal(r.leg_range, [[0.5, 1.5]] * 6)
    assert r.base_joint_axes is None


def test_grandon_321_default_reading_swaps_delta_13_and_23() -> None:
    """The default reading differs from the printed table only there."""
    printed, used = grandon_321(as_printed=True), grandon_321()
    np.testing.assert_array_equal(used.platform_distances, printed.platform_distances[[0, 2, 1]])
    np.testing.assert_array_equal(used.base_points, printed.base_points)
    np.testing.assert_array_equal(used.base_tolerance, printed.base_tolerance)
    p = used.platform_points
    sides = [np.linalg.norm(p[3] - p[0]), np.linalg.norm(p[5] - p[0]), np.linalg.norm(p[5] - p[3])]
    np.testing.assert_allclose(sides, [1.4895, 1.7995, 1.2565], rtol=1e-14)


def test_grandon_321_readings_are_table_1_midpoints() -> None:
    r = grandon_321()
    assert len(GRANDON_321_READINGS) == 6
    for reading, err, (lo, hi) in zip(GRANDON_321_READINGS, r.sensor_error, TABLE_1_LEGS_MM):
        assert abs(Fraction(reading) - (mm(lo) + mm(hi)) / 2) <= Fraction(1, 10**15)
        assert abs(Fraction(float(err)) - (mm(hi) - mm(lo)) / 2) <= Fraction(1, 10**15)
        assert r.leg_range[0, 0] < reading - err and reading + err < r.leg_range[0, 1]


# --------------------------------------------------------------------------- #
# Uncertain geometry and 3-2-1: malformed inputs
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize(
    ("key", "value", "text"),
    [
        ("base_tolerance", -1e-3, ">= 0"),
        ("base_tolerance", [[0.0] * 3] * 5 + [[0.0, -1e-9, 0.0]], ">= 0"),
        ("base_tolerance", math.nan, "finite"),
        ("platform_tolerance", [[0.0] * 3] * 5 + [[math.nan, 0.0, 0.0]], "finite"),
        ("base_tolerance", [[1e-3] * 3] * 5, "shape"),
        ("platform_tolerance", [1e-3] * 6, "shape"),
        ("leg_offset_tolerance", [1e-3] * 5, "shape"),
        ("leg_offset_tolerance", -1e-3, ">= 0"),
        ("leg_offset_tolerance", [1e-3] * 5 + [math.inf], "finite"),
        ("base_tolerance", "1e-3", "got str"),
    ],
)
def test_bad_tolerance(key: str, value: Any, text: str) -> None:
    d = valid_dict()
    d[key] = value
    with raises_on(key) as exc:
        robot_from_dict(d)
    assert text in str(exc.value)


@pytest.mark.parametrize(
    ("field", "value"),
    [("base_tolerance", np.full((6, 3), -1e-6)), ("platform_tolerance", np.full((6, 3), math.nan)),
     ("leg_offset_tolerance", np.zeros(5)), ("base_tolerance", np.zeros((3, 3)))],
)
def test_bad_tolerance_in_code(field: str, value: np.ndarray) -> None:
    r = default_robot()
    with raises_on(field):
        Robot(r.base_points, r.platform_points, r.leg_range, r.sensor_error, **{field: value})


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ([0.3, 0.1], "lo > hi"),
        ([math.nan, 0.1], "finite"),
        ([0.1, math.inf], "finite"),
        ("0.1 ± abc", "cannot read"),
        ("0.1 ± -0.01", "cannot read"),
        ("± 0.01", "cannot read"),
        ("0.1 ± 0.01 ± 0.01", "cannot read"),
        ("nan ± 0.1", "cannot read"),
        ("0.1 +- inf", "cannot read"),
        ("0.1", "quoted number"),
        ([0.1, 0.2, 0.3], "expected a number, an interval [lo, hi] or a string 'v ± h'"),
        ({"lo": 0.1}, "expected a number"),
        (True, "expected a number"),
    ],
)
def test_bad_entry_names_the_index(value: Any, text: str) -> None:
    d = valid_dict()
    d["base_points"][4][1] = value
    with raises_on("base_points") as exc:
        robot_from_dict(d)
    assert text in str(exc.value) and "entry [4][1]" in str(exc.value)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ([[1.49, 1.489], [1.256, 1.257], [1.799, 1.8]], "lo > hi"),
        ([[1.0, 1.0], [1.0, 1.0], [2.0, 2.0]], "degenerate triangle"),
        ([[1.0, 1.0], [1.0, 1.0], [1.5, 2.0]], "degenerate triangle"),  # the midpoints span one
        ([0.0, 1.0, 1.0], "0 < lo"),
        ([-1.0, 1.0, 1.0], "0 < lo"),
        ([1.0, 1.0], "3 distances"),
        ({"b1b2": 1.0, "b1b3": 1.0, "b23": 1.0}, "exactly the keys"),
        ([1.0, "1.0 ± x", 1.0], "cannot read"),
        ([1.0, math.nan, 1.0], "finite"),
        ([1.0, [1.0], 1.0], "expected a number"),
    ],
)
def test_bad_platform_distances(value: Any, text: str) -> None:
    d = valid_321_distances_dict()
    d["platform_distances"] = value
    with raises_on("platform_distances") as exc:
        robot_from_dict(d)
    assert text in str(exc.value)


@pytest.mark.parametrize("arch", ["stewart", "321", 321, None, ["3-2-1"]])
def test_unknown_architecture(arch: Any) -> None:
    d = valid_dict()
    d["architecture"] = arch
    with raises_on("architecture") as exc:
        robot_from_dict(d)
    assert "'gough', '3-2-1'" in str(exc.value)


@pytest.mark.parametrize(
    ("index", "value", "field", "label"),
    [
        ((1, 1), 0.001, "base_points", "y_A2"),
        ((0, 0), -0.01, "base_points", "x_A1"),
        ((2, 2), 1e-9, "base_points", "z_A3"),
        ((2, 2), [0.0, 0.0], "base_tolerance", "z_A3"),  # an interval, however thin
        ((1, 2), "0 ± 0.001", "base_tolerance", "z_A2"),
    ],
)
def test_321_base_frame_is_enforced(index: tuple[int, int], value: Any, field: str, label: str) -> None:
    d = valid_321_dict()
    _set(d, "base_points", index, value)
    with raises_on(field) as exc:
        robot_from_dict(d)
    message = str(exc.value)
    assert "the 3-2-1 base frame is A1, A2, A3" in message and label in message


def test_321_base_tolerance_key_on_the_frame_is_rejected() -> None:
    d = valid_321_dict()
    tol = [[0.0] * 3 for _ in range(6)]
    tol[2][2] = 1e-4
    d["base_tolerance"] = tol
    with raises_on("base_tolerance") as exc:
        robot_from_dict(d)
    assert "z_A3" in str(exc.value)
    tol[2][2], tol[2][1] = 0.0, 1e-4  # y_A3 is free
    d["base_tolerance"] = tol
    assert robot_from_dict(d).base_tolerance[2, 1] == 1e-4


def test_platform_distances_need_a_321_robot() -> None:
    d = valid_dict()
    d["platform_distances"] = [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
    with raises_on("platform_distances") as exc:
        robot_from_dict(d)
    assert "only a 3-2-1 robot" in str(exc.value)


@pytest.mark.parametrize("tol", [1e-4, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1e-4, 0.0]]])
def test_platform_tolerance_with_platform_distances(tol: Any) -> None:
    d = valid_321_distances_dict()
    d["platform_tolerance"] = tol
    with raises_on("platform_tolerance") as exc:
        robot_from_dict(d)
    assert "must be zero with platform_distances" in str(exc.value)


def test_321_yaml_platform_points_are_three_points() -> None:
    d = valid_321_dict()
    d["platform_points"] = to_dict(default_robot())["platform_points"]
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    assert "3 points b1, b2, b3" in str(exc.value)


@pytest.mark.parametrize(
    ("rows", "field"),
    [((0, 0, 1, 1, 1, 2), "platform_points"), ((0, 0, 0, 1, 2, 2), "platform_points"),
     ((0, 1, 2, 3, 4, 5), "platform_points")],
)
def test_321_wrong_attachment_pattern(rows: tuple[int, ...], field: str) -> None:
    r = robot_from_dict(valid_321_dict())
    points = np.vstack([r.platform_points[[0, 3, 5]], [[0.5, 0.5, 0.0]] * 3])
    with raises_on(field) as exc:
        Robot(r.base_points, points[list(rows)], r.leg_range, r.sensor_error, architecture="3-2-1")
    assert "[b1, b1, b1, b2, b2, b3]" in str(exc.value)
    tol = np.zeros((6, 3))
    tol[4, 0] = 1e-4  # leg 4 is at b2, like leg 3: their tolerances must agree
    with raises_on("platform_tolerance"):
        Robot(r.base_points, r.platform_points, r.leg_range, r.sensor_error,
              platform_tolerance=tol, architecture="3-2-1")


def test_321_collinear_platform() -> None:
    d = valid_321_dict()
    d["platform_points"] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    assert "collinear" in str(exc.value)


def test_platform_points_must_match_the_distances() -> None:
    r = grandon_321()
    moved = r.platform_points.copy()
    moved[5, 0] += 1e-6
    with raises_on("platform_points") as exc:
        Robot(r.base_points, moved, r.leg_range, r.sensor_error, base_tolerance=r.base_tolerance,
              architecture="3-2-1", platform_distances=r.platform_distances)
    assert "canonical triangle" in str(exc.value)


def test_platform_points_required_without_distances() -> None:
    r = default_robot()
    with raises_on("platform_points"):
        Robot(r.base_points, None, r.leg_range, r.sensor_error)  # type: ignore[arg-type]
    d = valid_321_dict()
    del d["platform_points"]
    with raises_on("platform_points") as exc:
        robot_from_dict(d)
    assert "missing" in str(exc.value) and "platform_distances" in str(exc.value)


def test_readme_yaml_example_is_grandon_321() -> None:
    """The README's robot-file snippet reads as the packaged example."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```yaml\n(.*?)```", readme, flags=re.S)
    d = yaml.safe_load(block)
    d.update(leg_length_range=[0.5, 1.5], sensor_error=0.005, name="grandon_321",
             leg_offsets=[0.0] * 6)
    assert robot_from_dict(d) == grandon_321()


@pytest.mark.parametrize("key, value", [
    ("base_points", [[1e308, 0.0, 0.0]] + [[0.1, 0.0, 0.0]] * 5),
    ("base_tolerance", 1e308),
    ("leg_length_range", [0.45, 1e308]),
    ("sensor_error", 2e3),
])
def test_numbers_beyond_any_robot_are_refused_by_name(key, value) -> None:
    """A 1e308 coordinate or range used to load with numpy overflow warnings,
    and the errors came later and blamed the pose ("undecided near a
    singularity"): the file's key is named instead."""
    d = valid_dict()
    d[key] = value
    with raises_on(key) as exc:
        robot_from_dict(d)
    assert "within ±1000" in str(exc.value)
