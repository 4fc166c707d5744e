"""The benchmark scripts run (the scripts run in CI). They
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


def test_bench_rt_runs() -> None:
    r = subprocess.run([sys.executable, str(ROOT / "scripts/bench_rt.py"), "--samples", "600"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Tracker.step - certify (per sample)" in r.stdout and "| policy | " in r.stdout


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


def test_the_package_stands_alone() -> None:
    """Nothing in the repository refers to notes outside it."""
    notes = "|".join(["ROS_" + "NOTES", r"\.\./" + "shared", "STYLE" + " lesson", r"\(" + "STYLE[,)]"])  # not spelled out here either
    out = subprocess.run(["git", "grep", "-lE", notes, "--", "."], cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.strip() == "", out.stdout


def test_bench_ros_summary_explains_its_figures() -> None:
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import bench_ros
    finally:
        sys.path.pop(0)
    r = dict(rate_hz=1000.0, seconds=6.0, published=5991, sim_skipped=9, sim_late_p50_ms=0.02, sim_late_p99_ms=0.3,
             sim_late_max_ms=4.0, node_samples=5882, processed_pct=98.2, dropped=109, certified_pct=100.0,
             poses_received=5869, stops=0, stops_by_reason=None, stop_at_end=False, latency_p50_s=1e-3,
             latency_p99_s=2e-3, latency_max_s=2e-2, warm_up_latency_max_s=0.27, solve_p50_ms=0.05, solve_p99_ms=0.13,
             node_cpu_pct=40.0, truth_compared=0, truth_inside=None, max_position_error_m=None, last_message="")
    text = bench_ros.table(r)
    for needle in ("newest-sample", "skipped", "publish time", "header.stamp", "late", "100 % = one core"):
        assert needle in text, needle
    r.update(stress=2, rt=True, freezes={"20 ms": 10}, freeze_stops=0, soft_stops=1, hard_stops=0, rides=3,
             recoveries_by="certify=1", stalls=12, sample_cpu_p50_us=150.0, gc_collections=4, gc_longest_ms=0.2)
    text = bench_ros.table(r)
    for needle in ("--stress 2, --rt", "during the freezes", "Soft ones come from time alone", "ridden out",
                   "stalls", "Garbage collections run between samples"):
        assert needle in text, needle
