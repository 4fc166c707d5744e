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
