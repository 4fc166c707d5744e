"""The project's one YAML reader: every file it reads (robot files, the
calibration and workspace inputs, the simulator's pose lists, replay's
parameter files) goes through :func:`parse`.

It is PyYAML's safe loader (libyaml's parser when PyYAML has it) with the
YAML 1.2 core schema's plain scalars, as users, Python's ``repr`` and the
ROS 2 parameter files write them:

- integers ``12``, ``-3``, ``0o17``, ``0x1f`` (no ``1_000``, no ``017`` as
  octal, no ``0b101``, no ``1:30`` base-60 numbers);
- floats ``5e-6``, ``1.0e300``, ``.5``, ``-.inf``, ``.nan``;
- booleans ``true`` and ``false`` only (``yes``, ``no``, ``on``, ``off`` are
  strings), ``null`` and ``~``; no implicit dates.

It also refuses a duplicated mapping key (a pasted-twice ``sensor_error``
would otherwise win silently), a float beyond the range of doubles
(``1e400``), and a number it cannot convert (``!!float abc``, an integer of
more than 4,300 digits), each with its line and column. Nothing here raises
anything but the caller's error class.
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable

import yaml

__all__ = ["parse"]

_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_DROPPED = {_INT, _FLOAT, _BOOL, "tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:value"}

_INT_12 = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_12 = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_BOOL_12 = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")


def _problem(node: yaml.Node, text: str) -> yaml.constructor.ConstructorError:
    return yaml.constructor.ConstructorError(None, None, text, node.start_mark)


class Loader(_BASE):
    """The safe loader with the YAML 1.2 core schema's scalars, duplicated
    keys refused and numbers that cannot be converted reported."""

    yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in _DROPPED]
        for first, resolvers in _BASE.yaml_implicit_resolvers.items()
    }

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # '<<' merges may override
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # unhashable key; let the base class report it
                break
            if duplicate:
                raise _problem(key_node, f"duplicate key {key!r}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_int12(self, node: yaml.ScalarNode) -> int:
        text = str(self.construct_scalar(node)).strip()
        try:
            if text.startswith("0o"):
                return int(text[2:], 8)
            if text.startswith("0x"):
                return int(text[2:], 16)
            return int(text, 10)
        except ValueError:
            if len(text) > 100:
                raise _problem(node, f"an integer of {len(text)} characters is more than this reader converts") from None
            raise _problem(node, f"{text!r} is not an integer") from None

    def construct_float12(self, node: yaml.ScalarNode) -> float:
        text = str(self.construct_scalar(node)).strip()
        low = text.lower().lstrip("+-")
        if low == ".inf":
            return -math.inf if text.startswith("-") else math.inf
        if low == ".nan":
            return math.nan
        try:
            value = float(text)
        except ValueError:
            raise _problem(node, f"{text[:40]!r} is not a number") from None
        if math.isinf(value):
            raise _problem(node, f"{text[:40]} is beyond the range of doubles (about ±1.8e308)")
        return value


Loader.add_implicit_resolver(_INT, _INT_12, list("-+0123456789"))
Loader.add_implicit_resolver(_FLOAT, _FLOAT_12, list("-+0123456789."))
Loader.add_implicit_resolver(_BOOL, _BOOL_12, list("tTfF"))
Loader.add_constructor(_INT, Loader.construct_int12)
Loader.add_constructor(_FLOAT, Loader.construct_float12)


def parse(text: str, source: str, error: Callable[[str], Exception]) -> Any:
    """The data of YAML ``text`` read from ``source``; any problem is raised
    as ``error(message)``, the message naming ``source`` and, where known,
    the line and column."""
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError:
        raise error(f"invalid YAML in {source}: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise error(f"invalid YAML in {source}{at}: {problem}") from None
    except (ValueError, OverflowError, TypeError) as exc:  # a constructor of PyYAML's own (a timestamp, a binary)
        raise error(f"invalid YAML in {source}: {exc}") from None
