"""Tests of the ``gough-dk`` JSON-lines tool (:mod:`gough_dk_ros.cli`).

In-process through ``main(argv, stdin=StringIO, stdout=StringIO)``, plus one
subprocess run of ``python -m gough_dk_ros`` for the module entry point.
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
from importlib import metadata

import numpy as np
import pytest
import yaml

from gough_dk_ros import cli, jsonlines
from gough_dk_ros.cli import main
from gough_dk_ros.kinematics import inverse_kinematics, make_pose
from gough_dk_ros.robot import default_robot, to_dict

HOME = {"position": [0.0, 0.0, 0.512414], "orientation": [0.0, 0.0, 0.0, 1.0]}
"""Home pose of the default robot (comments of data/default_robot.yaml)."""


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """(x, y, z, w) of Rz(yaw) Ry(pitch) Rx(roll), degrees."""
    r, p, y = (math.radians(a) / 2 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]


def run(argv: list[str], lines: list) -> tuple[int, list[dict]]:
    """Run ``main``; ``lines`` are dicts (dumped) or raw strings."""
    text = "".join((line if isinstance(line, str) else json.dumps(line)) + "\n" for line in lines)
    out = io.StringIO()
    code = main(argv, stdin=io.StringIO(text), stdout=out)
    return code, [json.loads(s) for s in out.getvalue().splitlines()]


def home_lengths() -> list[float]:
    code, out = run(["ik"], [HOME])
    assert code == 0
    return out[0]["lengths"]


def certify_request(lengths, **overrides) -> dict:
    req = {
        "lengths": lengths,
        "center": {"position": [0.001, 0.0, 0.512414], "orientation": [math.sin(0.005), 0.0, 0.0, math.cos(0.005)]},
        "linear_radius": 0.005,
        "angular_radius": 0.05,
    }
    req.update(overrides)
    return req


def inside(position, bounds) -> bool:
    return all(lo <= p <= hi for p, (lo, hi) in zip(position, bounds))


# --------------------------------------------------------------------------- #
# Known geometric truths: IK -> DK round trips
# --------------------------------------------------------------------------- #
def test_ik_matches_the_library_and_the_documented_home_lengths():
    lengths = home_lengths()
    robot = default_robot()
    expected = inverse_kinematics(robot, make_pose(HOME["position"], HOME["orientation"]))
    assert lengths == [float(v) for v in expected]
    # data/default_robot.yaml: each leg within 0.5 um of 0.52 m at home
    assert np.allclose(lengths, 0.52, atol=5e-7)


def test_certify_round_trip_is_unique_and_bounds_hold_the_pose():
    code, (out,) = run(["certify"], [certify_request(home_lengths())])
    assert code == 0
    assert set(out) == {
        "status", "pose", "position_bounds", "orientation_bound", "solutions", "reason", "time_s", "boxes", "complete"
    }
    assert out["status"] == "unique"
    assert out["complete"] is True
    assert len(out["solutions"]) == 1
    sol = out["solutions"][0]
    assert set(sol) == {"pose", "position_bounds", "orientation_bound"}
    assert sol["pose"] == out["pose"] and sol["position_bounds"] == out["position_bounds"]
    assert inside(HOME["position"], out["position_bounds"])
    assert 0.0 <= out["orientation_bound"] < 0.05
    assert np.allclose(out["pose"]["position"], HOME["position"], atol=1e-6)


def test_certify_far_from_the_pose_is_none():
    req = certify_request(home_lengths(), center={"position": [0.1, 0.0, 0.512414], "orientation": [0, 0, 0, 1]})
    code, (out,) = run(["certify"], [req])
    assert code == 0
    assert out["status"] == "none"
    assert out["pose"] is None and out["position_bounds"] is None and out["orientation_bound"] is None
    assert out["solutions"] == []


def test_solve_all_finds_the_true_pose():
    # A generic pose: at the symmetric home pose the default robot's search
    # does not complete within a minute (see the report on solve_all).
    pose = {"position": [0.01, 0.01, 0.56], "orientation": rpy_quaternion(10, -5, 15)}
    _, (ik,) = run(["ik"], [pose])
    code, (out,) = run(["solve-all"], [{"lengths": ik["lengths"], "above_base": True, "budget_s": 15}])
    assert code == 0
    assert {"solutions", "complete", "time_s"} <= set(out)
    assert out["complete"] is True
    near = [s for s in out["solutions"] if np.allclose(s["pose"]["position"], pose["position"], atol=1e-6, rtol=0)]
    assert near, out["solutions"]
    assert inside(pose["position"], near[0]["position_bounds"])


# --------------------------------------------------------------------------- #
# Malformed lines: one error line each, the stream goes on, exit status 1
# --------------------------------------------------------------------------- #
L6 = [0.52] * 6
CENTER = {"position": [0.0, 0.0, 0.512414], "orientation": [0, 0, 0, 1]}


def cert(**kw) -> str:
    req = {"lengths": L6, "center": CENTER, "linear_radius": 0.005, "angular_radius": 0.05}
    req.update(kw)
    return json.dumps({k: v for k, v in req.items() if v is not DROP})


DROP = object()

BAD_LINES = {
    # invalid JSON
    "invalid JSON": ("ik", "{position: [0, 0, 1]}", "invalid JSON"),
    "truncated JSON": ("ik", '{"position": [0, 0, 1], ', "invalid JSON"),
    # top level not an object
    "array": ("ik", "[0, 0, 1]", "expected a JSON object, got array"),
    "number": ("certify", "3", "expected a JSON object, got 3"),
    # missing required key
    "missing lengths": ("certify", cert(lengths=DROP), 'missing required key "lengths"'),
    "missing radius": ("certify", cert(angular_radius=DROP), 'missing required key "angular_radius"'),
    "missing nested": ("certify", cert(center={"position": [0, 0, 0.5]}), 'missing required key "center.orientation"'),
    "missing ik": ("ik", '{"position": [0, 0, 0.5]}', 'missing required key "orientation"'),
    # unknown keys, typos, duplicates
    "typo": ("certify", cert(lengths=DROP, lenghts=L6), 'unknown key "lenghts" (did you mean "lengths"?'),
    "extra": ("solve-all", '{"lengths": [0.52, 0.52, 0.52, 0.52, 0.52, 0.52], "joint_limits": true}', 'unknown key "joint_limits"'),
    "nested typo": ("certify", cert(center={"position": [0, 0, 0.5], "orientaton": [0, 0, 0, 1]}), 'unknown key "center.orientaton"'),
    "duplicate": ("ik", '{"position": [0, 0, 1], "position": [0, 0, 1], "orientation": [0, 0, 0, 1]}', 'duplicate key "position"'),
    # wrong types
    "string number": ("certify", cert(lengths=[0.52] * 5 + ["0.52"]), 'lengths[5]: expected a number, got string "0.52"'),
    "bool number": ("certify", cert(linear_radius=True), "linear_radius: expected a number, got true"),
    "bool in array": ("ik", '{"position": [0, false, 1], "orientation": [0, 0, 0, 1]}', "position[1]: expected a number, got false"),
    "null number": ("certify", cert(budget_s=None), "budget_s: expected a number, got null"),
    "null array": ("certify", cert(errors=None), "errors: expected an array of 6 numbers, got null"),
    "scalar for array": ("certify", cert(lengths=0.52), "lengths: expected an array of 6 numbers, got 0.52"),
    "array for object": ("certify", cert(center=[0, 0, 0.5]), "center: expected a JSON object, got array"),
    "number for bool": ("solve-all", json.dumps({"lengths": L6, "above_base": 1}), "above_base: expected true or false, got 1"),
    # wrong array lengths
    "5 lengths": ("certify", cert(lengths=[0.52] * 5), "lengths: expected an array of 6 numbers, got 5 element(s)"),
    "7 errors": ("solve-all", json.dumps({"lengths": L6, "errors": [1e-6] * 7}), "errors: expected an array of 6 numbers, got 7"),
    "2 position": ("ik", '{"position": [0, 1], "orientation": [0, 0, 0, 1]}', "position: expected an array of 3 numbers, got 2"),
    "3 orientation": ("certify", cert(center={"position": [0, 0, 0.5], "orientation": [0, 0, 1]}), "center.orientation: expected an array of 4"),
    # NaN / Infinity (Python's json accepts the literals) and overflow
    "NaN": ("certify", cert(lengths=DROP)[:-1] + ', "lengths": [0.52, NaN, 0.52, 0.52, 0.52, 0.52]}', "lengths[1]: expected a finite number, got NaN"),
    "Infinity": ("certify", cert(linear_radius=DROP)[:-1] + ', "linear_radius": Infinity}', "linear_radius: expected a finite number, got Infinity"),
    "-Infinity": ("ik", '{"position": [0, 0, -Infinity], "orientation": [0, 0, 0, 1]}', "position[2]: expected a finite number, got -Infinity"),
    "overflow": ("ik", '{"position": [0, 0, 1e999], "orientation": [0, 0, 0, 1]}', "position[2]: expected a finite number"),
    # negative radii, budget, errors
    "negative linear": ("certify", cert(linear_radius=-0.001), "linear_radius: must be >= 0"),
    "negative angular": ("certify", cert(angular_radius=-0.1), "angular_radius: must be >= 0"),
    "negative budget": ("certify", cert(budget_s=-1), "budget_s: must be > 0"),
    "zero budget": ("solve-all", json.dumps({"lengths": L6, "budget_s": 0}), "budget_s: must be > 0"),
    "negative error": ("certify", cert(errors=[1e-6] * 5 + [-1e-6]), "errors[5]: must be >= 0"),
    # errors raised by the library (GoughDKError): its message
    "zero quaternion": ("ik", '{"position": [0, 0, 1], "orientation": [0, 0, 0, 0]}', "orientation quaternion has (near) zero norm"),
    "centre zero quaternion": ("certify", cert(center={"position": [0, 0, 0.5], "orientation": [0, 0, 0, 0]}), "center: orientation"),
    "angular radius > pi": ("certify", cert(angular_radius=4.0), "angular_radius must be at most pi"),
    "negative reading": ("solve-all", json.dumps({"lengths": [-1.0] + [0.52] * 5}), "non-positive length"),
}

VALID = {
    "ik": json.dumps(HOME),
    "certify": cert(),
    "solve-all": json.dumps({"lengths": [0.3] * 6}),  # outside the leg range: answered at once
}


@pytest.mark.parametrize("command, line, message", BAD_LINES.values(), ids=BAD_LINES.keys())
def test_malformed_line_gets_an_error_and_the_stream_goes_on(command, line, message):
    code, out = run([command], [VALID[command], line, VALID[command]])
    assert code == 1
    assert len(out) == 3
    assert "error" not in out[0] and "error" not in out[2]
    untimed = [{k: v for k, v in o.items() if k != "time_s"} for o in (out[0], out[2])]
    assert untimed[0] == untimed[1]
    assert list(out[1]) == ["error"]
    assert message in out[1]["error"]


def test_valid_answers_of_the_fallback_lines():
    code, out = run(["ik"], [VALID["ik"]])
    assert code == 0 and "lengths" in out[0]
    code, (out,) = run(["solve-all"], [VALID["solve-all"]])
    assert code == 0
    assert out["solutions"] == [] and out["complete"] is True and "outside its range" in out["reason"]


def test_internal_error_is_reported_on_its_line(monkeypatch):
    calls = []
    real = jsonlines.inverse_kinematics

    def flaky(robot, pose):
        calls.append(pose)
        if len(calls) == 1:
            raise ZeroDivisionError("boom")
        return real(robot, pose)

    monkeypatch.setattr(jsonlines, "inverse_kinematics", flaky)
    code, out = run(["ik"], [HOME, HOME])
    assert code == 1
    assert out[0] == {"error": "internal error: ZeroDivisionError: boom"}
    assert "lengths" in out[1]


def test_blank_lines_are_skipped_and_each_answer_is_flushed():
    events: list[str] = []

    class Recorder(io.StringIO):
        def write(self, s):
            events.append("write")
            return super().write(s)

        def flush(self):
            events.append("flush")
            super().flush()

    line = json.dumps(HOME)
    out = Recorder()
    code = main(["ik"], stdin=io.StringIO(f"\n{line}\n   \n\t\n{line}\n\n"), stdout=out)
    assert code == 0
    assert len(out.getvalue().splitlines()) == 2
    assert events == ["write", "flush"] * 2


# --------------------------------------------------------------------------- #
# Command line, --help, --robot
# --------------------------------------------------------------------------- #
def test_help_documents_every_subcommand(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in ("ik", "certify", "solve-all", "--robot", "linear_radius", "above_base", "orientation_bound"):
        assert name in text
    assert main(["certify", "--help"]) == 0
    text = capsys.readouterr().out
    for key in ("lengths", "errors", "center", "linear_radius", "angular_radius", "budget_s", "status"):
        assert key in text


def test_missing_subcommand_is_a_usage_error(capsys):
    assert main([], stdin=io.StringIO(""), stdout=io.StringIO()) == 2
    assert "COMMAND" in capsys.readouterr().err


def test_robot_file_is_used(tmp_path):
    data = to_dict(default_robot())
    data["leg_offsets"] = [0.01] * 6
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    code, (out,) = run(["--robot", str(path), "ik"], [HOME])
    assert code == 0
    assert np.allclose(out["lengths"], np.array(home_lengths()) - 0.01, atol=1e-15)
    code, (out,) = run(["--robot", str(path), "certify"], [certify_request(out["lengths"])])
    assert code == 0 and out["status"] == "unique"
    assert inside(HOME["position"], out["position_bounds"])


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "robot_file: no such file"),
        ("base_points: [1, 2\n", "robot_file: invalid YAML"),
        ("sensor_eror: 1.0e-6\n", "sensor_eror: unknown key"),
    ],
    ids=["missing", "invalid YAML", "unknown key"],
)
def test_bad_robot_file_exits_2(tmp_path, capsys, content, message):
    path = tmp_path / "robot.yaml"
    if content is not None:
        path.write_text(content)
    out = io.StringIO()
    assert main(["--robot", str(path), "ik"], stdin=io.StringIO(json.dumps(HOME) + "\n"), stdout=out) == 2
    err = capsys.readouterr().err
    assert err.startswith("gough-dk: ") and message in err
    assert "Traceback" not in err
    assert out.getvalue() == ""


# --------------------------------------------------------------------------- #
# Entry points
# --------------------------------------------------------------------------- #
def test_console_script_points_at_main():
    (ep,) = [e for e in metadata.entry_points(group="console_scripts") if e.name == "gough-dk"]
    assert ep.value == "gough_dk_ros.cli:main"
    assert ep.load() is main


def test_python_dash_m_runs_the_cli():
    proc = subprocess.run(
        [sys.executable, "-m", "gough_dk_ros", "ik"],
        input=json.dumps(HOME) + "\nnot json\n",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    first, second = (json.loads(s) for s in proc.stdout.splitlines())
    assert np.allclose(first["lengths"], 0.52, atol=5e-7)
    assert "invalid JSON" in second["error"]
    assert "Traceback" not in proc.stderr


def test_solve_regions_line_from_the_field_gets_an_answer() -> None:
    line = {"lengths": [0.52007278453896, 0.5192270420322951, 0.519988256181776, 0.5197047986524912,
                        0.5204366697244691, 0.5203575824189064], "budget_s": 1}
    code, out = run(["solve-regions"], [line])
    assert code == 0 and "regions" in out[0], out
    assert all(r["pose"] is None or len(r["pose"]["position"]) == 3 for r in out[0]["regions"])


@pytest.mark.parametrize("line, field", [
    ('{"position":[1e200,0,0.5],"orientation":[0,0,0,1]}', "position"),
    ('{"position":[0,0,0.5],"orientation":[' + "1" * 5000 + ',0,0,1]}', "digits"),
])
def test_ik_overflow_and_huge_numbers_are_errors_not_internal_errors(line, field) -> None:
    code, out = run(["ik"], [line])
    assert code == 1 and field in out[0]["error"] and "internal" not in out[0]["error"]


def test_a_huge_quaternion_is_normalised_not_zero() -> None:
    code, out = run(["ik"], [{"position": [0, 0, 0.5], "orientation": [1e200, 1e200, 0, 0]}])
    assert code == 0 and all(math.isfinite(v) for v in out[0]["lengths"])
    L = home_lengths()
    req = certify_request(L, center={"position": [0.0, 0.0, 0.512414], "orientation": [0, 0, 1e200, 1e200]})
    code, out = run(["certify"], [req])
    assert "zero norm" not in json.dumps(out)


def test_a_carriage_return_inside_a_line_does_not_split_it() -> None:
    p = subprocess.run([sys.executable, "-m", "gough_dk_ros", "ik"], input=b'{"position":[0,0,0.5],\r"orientation":[0,0,0,1]}\n',
                       capture_output=True, timeout=60)
    lines = p.stdout.decode().splitlines()
    assert p.returncode == 0 and len(lines) == 1 and "lengths" in lines[0], (lines, p.stderr.decode())


def test_common_options_before_or_after_the_subcommand(tmp_path) -> None:
    f = tmp_path / "r.yaml"
    f.write_text(yaml.safe_dump(to_dict(default_robot())))
    for argv in (["--robot", str(f), "ik"], ["ik", "--robot", str(f)], ["ik", "--robot", str(f), "--traceback"]):
        code, out = run(argv, [HOME])
        assert code == 0 and len(out[0]["lengths"]) == 6, argv
    code, _ = run(["ik", "--robot", str(tmp_path / "missing.yaml")], [HOME])
    assert code == 2


def test_replay_checks_its_output_paths_before_the_run(tmp_path, capsys) -> None:
    code = main(["replay", str(tmp_path / "no_such_bag"), "--plot", "/nonexistent/dir/x.png"])
    assert code == 2 and "/nonexistent/dir" in capsys.readouterr().err


def test_bag_commands_without_the_ros_extra_say_which_to_install(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "rosbags", None)  # as if it were not installed
    for argv in (["replay", "x.bag"], ["play", "x.bag"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "pip install 'gough_dk_ros[ros]'" in err and "rosbags" in err and "Traceback" not in err
