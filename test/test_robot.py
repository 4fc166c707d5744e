"""Tests of gough_dk_ros.robot: the default robot, round trips, validation."""

from __future__ import annotations

import copy
import math
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gough_dk_ros.errors import ModelError
from gough_dk_ros.robot import (
    PLANAR_66_POSE,
    Robot,
    default_robot,
    load_robot,
    planar_66_instance,
    random_planar_robot,
    to_dict,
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
    again = Robot.from_dict(to_dict(robot))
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
    assert Robot.from_dict(short) == Robot.from_dict(long)


def test_arrays_are_read_only_copies() -> None:
    base = np.array(valid_dict()["base_points"])
    d = valid_dict()
    d["base_points"] = base
    robot = Robot.from_dict(d)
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
    r = Robot.from_dict(d)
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
        Robot.from_dict(d)
    assert exc.value.field == key
    assert "missing" in str(exc.value)


def test_unknown_key() -> None:
    d = valid_dict()
    d["sensor_eror"] = 1.0e-6
    with raises_on("sensor_eror") as exc:
        Robot.from_dict(d)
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
        Robot.from_dict(d)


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
        Robot.from_dict(d)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ([0.60, 0.45], "must be <"),
        ([0.50, 0.50], "must be <"),
        ([-0.10, 0.60], "must be > 0"),
        ([0.0, 0.60], "must be > 0"),
        ([[0.45, 0.60]] * 3 + [[0.7, 0.6]] + [[0.45, 0.60]] * 2, "leg 3"),
    ],
)
def test_bad_leg_length_range(value: Any, text: str) -> None:
    d = valid_dict()
    d["leg_length_range"] = value
    with raises_on("leg_length_range") as exc:
        Robot.from_dict(d)
    assert text in str(exc.value)


@pytest.mark.parametrize("value", [-1.0e-6, [5.0e-6] * 5 + [-1.0e-9]])
def test_negative_sensor_error(value: Any) -> None:
    d = valid_dict()
    d["sensor_error"] = value
    with raises_on("sensor_error") as exc:
        Robot.from_dict(d)
    assert ">= 0" in str(exc.value)


def test_zero_sensor_error_is_allowed() -> None:
    d = valid_dict()
    d["sensor_error"] = 0.0
    np.testing.assert_array_equal(Robot.from_dict(d).sensor_error, 0.0)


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
        Robot.from_dict(d)


def test_string_number_hints_at_yaml_exponent() -> None:
    d = valid_dict()
    d["sensor_error"] = "5e-6"
    with raises_on("sensor_error") as exc:
        Robot.from_dict(d)
    assert "5.0e-6" in str(exc.value)


@pytest.mark.parametrize("name", [3, "", None, ["robot"]])
def test_bad_name(name: Any) -> None:
    d = valid_dict()
    d["name"] = name
    with raises_on("name"):
        Robot.from_dict(d)


@pytest.mark.parametrize("tol", [0.0, -1.0e-9])
def test_bad_planarity_tolerance(tol: float) -> None:
    d = valid_dict()
    d["planarity_tolerance"] = tol
    with raises_on("planarity_tolerance"):
        Robot.from_dict(d)


def test_collinear_platform() -> None:
    d = valid_dict()
    d["platform_points"] = [[0.02 * i - 0.05, 0.01 * i, 0.0] for i in range(6)]
    with raises_on("platform_points") as exc:
        Robot.from_dict(d)
    assert "collinear" in str(exc.value) and "relative tolerance" in str(exc.value)


def test_nearly_collinear_platform() -> None:
    d = valid_dict()
    pts = [[0.02 * i - 0.05, 0.0, 0.0] for i in range(6)]
    pts[3][1] = 1e-9  # a 1 nm bump over a 10 cm line
    d["platform_points"] = pts
    with raises_on("platform_points") as exc:
        Robot.from_dict(d)
    assert "collinear" in str(exc.value)


@pytest.mark.parametrize(("i", "j"), [(1, 4), (0, 5), (2, 3)])
def test_duplicate_legs(i: int, j: int) -> None:
    d = valid_dict()
    d["base_points"][j] = list(d["base_points"][i])
    d["platform_points"][j] = list(d["platform_points"][i])
    with raises_on("base_points") as exc:
        Robot.from_dict(d)
    assert f"legs {min(i, j)} and {max(i, j)}" in str(exc.value)


def test_shared_joints_are_legal() -> None:
    """3-2-1 and 3-3 robots share joints between legs."""
    d = valid_dict()
    d["base_points"][1] = list(d["base_points"][0])
    d["platform_points"][3] = list(d["platform_points"][2])
    Robot.from_dict(d)


def test_non_planar_platform_reports_distance_and_tolerance() -> None:
    d = valid_dict()
    d["platform_points"][2][2] = 1.0e-4
    d["planarity_tolerance"] = 2.5e-7
    with raises_on("platform_points") as exc:
        Robot.from_dict(d)
    message = str(exc.value)
    assert "not planar" in message
    assert "2.5e-07 m" in message  # the tolerance used
    assert "point 2" in message
    # The same platform passes with a tolerance above its measured distance.
    d["planarity_tolerance"] = 1.0e-4
    Robot.from_dict(d)


def test_tilted_planar_platform_is_accepted() -> None:
    d = valid_dict()
    tilt = rot_zyx(0.3, -0.2, 0.1)
    d["platform_points"] = (np.array(d["platform_points"]) @ tilt.T + [0.0, 0.0, 0.05]).tolist()
    Robot.from_dict(d)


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
        Robot.from_dict(d)
    assert text in str(exc.value)


def test_max_angle_pi_is_allowed() -> None:
    d = valid_dict()
    d["base_joint_axes"] = [[0.0, 0.0, 1.0]] * 6
    d["base_joint_max_angle"] = math.pi
    assert Robot.from_dict(d).base_joint_max_angle == math.pi


def test_from_dict_rejects_non_mapping() -> None:
    with raises_on("robot"):
        Robot.from_dict([1, 2, 3])  # type: ignore[arg-type]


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
