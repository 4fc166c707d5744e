"""The benchmark scripts run (STYLE lesson 11: scripts run in CI). They
print tables, they are not timed here; reproduce_papers.py also checks its
own containment and soundness counts and exits 1 on a violation."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_core_runs(tmp_path) -> None:
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts/bench_core.py"), "--samples", "20", "--reps", "1", "--json", str(out)],
        capture_output=True, text=True, timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "solve_all" in r.stdout and out.exists()


def test_reproduce_papers_quick_runs(tmp_path) -> None:
    md = tmp_path / "BENCHMARKS.md"
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts/reproduce_papers.py"), "--quick", "--skip-bench-core",
         "--out", str(md), "--img-dir", str(tmp_path / "img")],
        capture_output=True, text=True, timeout=900,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    text = md.read_text()
    assert "Table 2" in text and "no solution" in text
    assert any((tmp_path / "img").glob("*.png"))
