"""Bounded fuzzing (hypothesis): malformed and random input always gets a
clear error, never a crash, a traceback or an "internal error".

- the CLI: random JSON values in random fields of every command's request;
- the robot loader: random YAML documents and random values in every key;
- the message adapters: random message-like objects.

Each test is bounded to seconds (few examples, small budgets); the
deterministic cases found in the field are pinned in test_cli.py,
test_robot.py and test_adapters.py.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gough_dk_ros import cli

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# JSON-ish scalars, with the edge cases that broke things in the field
_NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0.0, -0.0, 1e-300, 1e200, -1e200, 1e308, 0.52, 0.5, 0.45, 0.6, 1e-6, 5e-6]),
    st.integers(min_value=-(10**30), max_value=10**30),
)
_SCALARS = st.one_of(_NUMBERS, st.booleans(), st.none(), st.text(max_size=8))
_VALUES = st.recursive(_SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=8), st.dictionaries(st.text(max_size=6), inner, max_size=4)), max_leaves=20)


def _vec(n: int):
    return st.one_of(st.lists(_NUMBERS, min_size=n, max_size=n), _VALUES)


def _pose():
    return st.one_of(st.fixed_dictionaries({"position": _vec(3), "orientation": _vec(4)}), _VALUES)


REQUESTS = {
    "ik": st.one_of(st.fixed_dictionaries({"position": _vec(3), "orientation": _vec(4)}), _VALUES),
    "certify": st.fixed_dictionaries(
        {"lengths": _vec(6), "center": _pose(), "linear_radius": _NUMBERS, "angular_radius": _NUMBERS},
        optional={"errors": _vec(6), "budget_s": st.sampled_from([0.01, 0.05, -1.0, 0.0, 1e300])},
    ),
    "solve-all": st.fixed_dictionaries(
        {"lengths": _vec(6), "budget_s": st.sampled_from([0.01, 0.05, -1.0, 0.0])},
        optional={"errors": _vec(6), "above_base": _VALUES},
    ),
    "solve-regions": st.fixed_dictionaries(
        {"lengths": _vec(6), "budget_s": st.sampled_from([0.01, 0.05, 0.2])},
        optional={"errors": _vec(6), "precision": _NUMBERS, "consistency": st.sampled_from(["2B", "3B", "4B", 3])},
    ),
}


def _answer(command: str, line: str) -> dict:
    out = io.StringIO()
    cli.main([command], stdin=io.StringIO(line + "\n"), stdout=out)
    lines = out.getvalue().splitlines()
    assert len(lines) == 1, lines
    answer = json.loads(lines[0])
    assert "internal error" not in json.dumps(answer), (line, answer)
    return answer


@pytest.mark.parametrize("command", sorted(REQUESTS))
def test_cli_answers_every_request_without_an_internal_error(command) -> None:
    @FAST
    @given(req=REQUESTS[command])
    def check(req):
        _answer(command, json.dumps(req, allow_nan=True))

    check()


@FAST
@given(text=st.text(max_size=60))
def test_cli_answers_any_text_line(text) -> None:
    if not text.strip() or "\n" in text:
        return
    _answer("certify", text)


def test_cli_huge_numbers_and_control_characters() -> None:
    assert "error" in _answer("ik", '{"position":[0,0,0.5],"orientation":[' + "1" * 5000 + ",0,0,1]}")
    assert "error" in _answer("ik", '{"position":[1e200,0,0.5],"orientation":[0,0,0,1]}')
    ok = _answer("ik", '{"position":[0,0,0.5],"orientation":[1e200,1e200,0,0]}')
    assert "lengths" in ok and all(math.isfinite(v) for v in ok["lengths"])


# -- the robot loader --------------------------------------------------------------

_ROBOT_KEYS = ("base_points", "platform_points", "leg_length_range", "sensor_error", "leg_offsets", "name",
               "planarity_tolerance", "base_joint_axes", "base_joint_max_angle", "architecture", "base_tolerance",
               "platform_tolerance", "leg_offset_tolerance", "platform_distances", "unknown_key")


def _valid_robot_dict() -> dict:
    from gough_dk_ros.robot import default_robot, to_dict

    return to_dict(default_robot())


@FAST
@given(key=st.sampled_from(_ROBOT_KEYS), value=_VALUES, drop=st.booleans())
def test_robot_loader_never_raises_anything_but_model_error(tmp_path_factory, key, value, drop) -> None:
    import yaml

    from gough_dk_ros import ModelError
    from gough_dk_ros.robot import load_robot

    d = _valid_robot_dict()
    if drop:
        d.pop(key, None)
    else:
        d[key] = value
    f = tmp_path_factory.mktemp("robot") / "r.yaml"
    f.write_text(yaml.safe_dump(d))
    try:
        load_robot(f)
    except ModelError:
        pass


@FAST
@given(text=st.text(max_size=200))
def test_robot_loader_on_any_text(tmp_path_factory, text) -> None:
    from gough_dk_ros import ModelError
    from gough_dk_ros.robot import load_robot

    f = tmp_path_factory.mktemp("robot") / "r.yaml"
    f.write_text(text, encoding="utf-8")
    try:
        load_robot(f)
    except ModelError:
        pass


# -- the message adapters ---------------------------------------------------------------


def _message(sec, nanosec, names, positions):
    from types import SimpleNamespace

    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)), name=names,
                           position=positions, data=positions)


_TRACKER = None


def _tracker():
    global _TRACKER
    if _TRACKER is None:
        from gough_dk_ros import default_robot
        from gough_dk_ros.solver import DKSolver
        from gough_dk_ros.tracker import Tracker

        _TRACKER = Tracker(DKSolver(default_robot()))
    return _TRACKER


@FAST
@given(
    sec=st.one_of(st.integers(-(2**31), 2**31 - 1), st.sampled_from([0, 1_700_000_000])),
    nanosec=st.integers(0, 2**32 - 1),
    names=st.one_of(st.just([f"leg{i}" for i in range(1, 7)]), st.lists(st.text(max_size=5), max_size=8)),
    positions=st.one_of(st.lists(_NUMBERS, min_size=6, max_size=6), st.lists(_SCALARS, max_size=8)),
)
def test_adapters_and_tracker_never_raise_on_messages(sec, nanosec, names, positions) -> None:
    import msg_adapters as ad

    tr = _tracker()
    msg = _message(sec, nanosec, names, positions)
    try:
        m = ad.joint_state_to_measurement(msg, ad.DEFAULT_LEG_NAMES, np.full(6, 5e-6))
    except ad.AdapterError as exc:
        o = tr.reject(exc.stamp_ns, str(exc))
        assert o.stop and not o.accepted
    else:
        o = tr.step(m)
        assert o.pose is None or o.result is not None
    for leg in range(6):
        try:
            ad.per_leg_joint_state(msg, ad.DEFAULT_LEG_NAMES[leg])
        except ad.AdapterError:
            pass
    try:
        ad.errors_from_multiarray(msg)
    except ad.AdapterError:
        pass
    try:
        ad.float64_reading(_message(0, 0, [], positions[0] if positions else None), 1)
    except ad.AdapterError:
        pass
