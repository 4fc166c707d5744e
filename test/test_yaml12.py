"""The project's one YAML reader (gough_dk_ros.yaml12): the YAML 1.2 core
schema's scalars, and a clear error, never a traceback, for what it cannot
read, through every path that reads a file."""

from __future__ import annotations

import io
import json
import math
import pathlib

import pytest

from gough_dk_ros import yaml12
from gough_dk_ros.cli import main
from gough_dk_ros.errors import InputError, ModelError
from gough_dk_ros.robot import load_robot
from gough_dk_ros.ros.bags import load_params

DEFAULT_ROBOT = pathlib.Path(__file__).resolve().parents[1] / "gough_dk_ros" / "data" / "default_robot.yaml"


@pytest.mark.parametrize("text, value", [
    ("12", 12), ("-3", -3), ("+12", 12), ("017", 17), ("0o17", 15), ("0x1f", 31),
    ("1e-3", 0.001), ("5e-6", 5e-6), ("1.0e300", 1.0e300), (".5", 0.5), ("1.", 1.0), ("-.inf", -math.inf),
    ("true", True), ("False", False), ("null", None), ("~", None),
    # YAML 1.1 only: strings in 1.2
    ("1_000", "1_000"), ("0b101", "0b101"), ("1:30", "1:30"), ("yes", "yes"), ("off", "off"), ("2026-12-20", "2026-12-20"),
])
def test_plain_scalars_are_read_as_yaml_1_2(text, value) -> None:
    assert yaml12.parse(f"a: {text}\n", "x.yaml", ValueError) == {"a": value}


def test_nan_is_a_float() -> None:
    assert math.isnan(yaml12.parse("a: .nan\n", "x.yaml", ValueError)["a"])


@pytest.mark.parametrize("text, message", [
    ("a: !!float abc\n", "line 1, column 4: 'abc' is not a number"),
    ("a: " + "9" * 5000 + "\n", "an integer of 5000 characters"),
    ("a: 1e400\n", "beyond the range of doubles"),
    ("a: !!int 12.5\n", "'12.5' is not an integer"),
    ("a: 1\na: 2\n", "line 2, column 1: duplicate key 'a'"),
    ("a: [1, 2\n", "invalid YAML in x.yaml at line 2"),
    ("a: !!binary zz\n", "base64"),
    ("[" * 5000, "invalid YAML in x.yaml"),
])
def test_what_cannot_be_read_is_the_callers_error(text, message) -> None:
    with pytest.raises(InputError, match="invalid YAML in x.yaml") as exc:
        yaml12.parse(text, "x.yaml", InputError)
    assert message in str(exc.value)


def _robot_file(tmp_path, old: str, new: str) -> pathlib.Path:
    text = DEFAULT_ROBOT.read_text()
    assert old in text
    path = tmp_path / "robot.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


BAD_ROBOTS = {
    "a 5000-digit integer": ("sensor_error: 5.0e-6", "sensor_error: " + "9" * 5000),
    "!!float abc": ("[ 0.130979, -0.023095, 0.0]", "[ !!float abc, -0.023095, 0.0]"),
}


@pytest.mark.parametrize("case", BAD_ROBOTS)
def test_a_robot_file_with_an_unreadable_number_is_refused_by_every_reader(tmp_path, capsys, case) -> None:
    path = _robot_file(tmp_path, *BAD_ROBOTS[case])
    with pytest.raises(ModelError, match="robot_file: invalid YAML in .*robot.yaml at line"):
        load_robot(path)
    home = json.dumps({"position": [0, 0, 0.512414], "orientation": [0, 0, 0, 1]}) + "\n"
    example = pathlib.Path(__file__).resolve().parents[1] / "config" / "calibration_example.yaml"
    calibrate = ["calibrate", str(example), "--initial", str(path), "-o", str(tmp_path / "out.yaml")]
    for argv in (["--robot", str(path), "ik"], calibrate):
        out = io.StringIO()
        assert main(argv, stdin=io.StringIO(home), stdout=out) == 2, argv
        said = capsys.readouterr().err + out.getvalue()  # ik says it on stderr, calibrate as its JSON answer
        assert "robot_file: invalid YAML" in said and "line" in said and "Traceback" not in said, said
        assert not (tmp_path / "out.yaml").exists()


def test_replay_parameter_files_read_yaml_1_2(tmp_path) -> None:
    """``replay --params`` reads numbers as the node's parameter files do
    (``1e-3`` is 0.001, not the string ``'1e-3'``)."""
    path = tmp_path / "params.yaml"
    path.write_text("gough_dk:\n  ros__parameters:\n    linear_margin: 1e-3\n    time_budget_s: 4e-3\n    auto_recover: true\n")
    assert load_params(path) == {"linear_margin": 0.001, "time_budget_s": 0.004, "auto_recover": True}
    path.write_text("gough_dk:\n  ros__parameters:\n    linear_margin: !!float x\n")
    with pytest.raises(InputError, match="line 3, column 20: 'x' is not a number"):
        load_params(path)


def test_the_package_reads_yaml_only_through_its_reader() -> None:
    """No other module calls PyYAML's readers (they read YAML 1.1)."""
    package = pathlib.Path(yaml12.__file__).parent
    readers = ("yaml.load(", "yaml.safe_load(", "yaml.full_load(", "yaml.unsafe_load(", "yaml.load_all(", "yaml.safe_load_all(")
    users = sorted(str(f.relative_to(package)) for f in package.rglob("*.py")
                   if f.name != "yaml12.py" and any(r in f.read_text(encoding="utf-8") for r in readers))
    assert users == [], users
