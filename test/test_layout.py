"""The package's layout: no import circles, and the compiled path in one room.

These read the sources, not the running interpreter: an import deferred
into a function still counts, since a deferred import that closes a circle
is a circle all the same.
"""

from __future__ import annotations

import ast
from pathlib import Path

import gough_dk_ros

PACKAGE = Path(gough_dk_ros.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its source."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = here[: len(here) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                for alias in node.names:
                    sub = f"{target}.{alias.name}" if target else alias.name
                    deps.add(sub if sub in mods else target)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle, as the path around it, or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        path.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return path[path.index(w):] + [w]
            if w not in state and (found := visit(w)):
                return found
        state[v] = 2
        path.pop()
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_the_graph_sees_imports() -> None:
    """The graph is real: it finds the imports every reader can see."""
    g = import_graph()
    assert "gough_dk_ros.interval" in g["gough_dk_ros.search"]
    assert "gough_dk_ros.native" in g["gough_dk_ros.contractors"]
    assert "gough_dk_ros.fastpath" in g["gough_dk_ros.native.fastpath"]
    assert "gough_dk_ros.ros.simulator" in g["gough_dk_ros.ros.bags"]  # a deferred import counts
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_import_circles() -> None:
    cycle = _cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)


def test_the_compiled_path_has_one_room() -> None:
    """Every C source is in native/csrc, and each compiled twin X.c (but the
    binding) sits beside the name of its numpy reference, gough_dk_ros/X.py."""
    sources = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.[ch]")}
    assert sources and all(s.startswith("native/csrc/") for s in sources), sorted(sources)
    twins = {Path(s).stem for s in sources if s.endswith(".c")} - {"module"}
    assert twins == {"fastpath", "contractors", "search", "regions", "hulls", "calibrated"}
    missing = [t for t in twins if not (PACKAGE / f"{t}.py").is_file()]
    assert not missing, missing
