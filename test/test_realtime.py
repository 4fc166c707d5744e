"""Real-time settings, the collector policy and the loop's stall monitor
(:mod:`gough_dk_ros.realtime`), without ROS."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import time

import pytest

from gough_dk_ros import realtime as rt
from gough_dk_ros.realtime import CollectorPolicy, LoopMonitor, RealtimeRequest, apply_realtime


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"priority": 100}, "rt_priority"),
        ({"priority": -1}, "rt_priority"),
        ({"priority": True}, "rt_priority"),
        ({"priority": 1.5}, "rt_priority"),
        ({"cpus": (0, 0)}, "cpu_affinity"),
        ({"cpus": (-1,)}, "cpu_affinity"),
        ({"lock_memory": 1}, "lock_memory"),
    ],
)
def test_bad_requests_name_the_parameter(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        RealtimeRequest(**kwargs)


def test_requests_from_parameter_values() -> None:
    assert RealtimeRequest.of(10, None, False) == RealtimeRequest(10, (), False)
    assert RealtimeRequest.of(0, [0, 1], True).cpus == (0, 1)
    for bad in ("0", 1, [True], [0.5]):
        with pytest.raises(ValueError, match="cpu_affinity"):
            RealtimeRequest.of(0, bad, False)


def test_nothing_requested_changes_nothing() -> None:
    logs, warns = [], []
    before = os.sched_getscheduler(0)
    st = apply_realtime(RealtimeRequest(), logs.append, warns.append)
    assert not logs and not warns and st.warnings == ()
    assert os.sched_getscheduler(0) == before and st.scheduler.startswith("SCHED_")
    assert not st.memory_locked and st.cpus == tuple(sorted(os.sched_getaffinity(0)))


def test_refusals_are_warnings_never_errors(monkeypatch) -> None:
    """Without rtprio/memlock (EPERM, ENOMEM), and a CPU that does not exist:
    one warning each, saying what to raise, and a status without them."""

    def refuse(*a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(rt.ctypes, "CDLL", lambda *a, **k: type("C", (), {"mlockall": staticmethod(lambda f: -1)})())
    monkeypatch.setattr(rt.ctypes, "get_errno", lambda: 1)
    logs, warns = [], []
    st = apply_realtime(RealtimeRequest(50, (4095,), True), logs.append, warns.append)
    assert not logs and len(warns) == 3 and st.warnings == tuple(warns)
    assert "cpu_affinity [4095] not applied" in warns[0]
    assert "lock_memory not applied" in warns[1] and "memlock" in warns[1]
    assert "rt_priority 50 not applied" in warns[2] and "rtprio" in warns[2] and "CAP_SYS_NICE" in warns[2]
    assert not st.memory_locked and "FIFO" not in st.scheduler


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root or the limits raised")
def test_settings_apply_to_every_thread_of_a_process() -> None:
    """In a child process (the test process keeps its scheduler): a thread
    made before the call runs SCHED_FIFO too, and so does one made after."""
    code = (
        "import os, threading, time\n"
        "from gough_dk_ros.realtime import RealtimeRequest, apply_realtime\n"
        "ev = threading.Event(); seen = {}\n"
        "def before():\n"
        "    ev.wait(); seen['before'] = os.sched_getscheduler(0)\n"
        "t = threading.Thread(target=before); t.start()\n"
        "st = apply_realtime(RealtimeRequest(5, (0,), True), print, print)\n"
        "ev.set(); t.join()\n"
        "t2 = threading.Thread(target=lambda: seen.__setitem__('after', os.sched_getscheduler(0))); t2.start(); t2.join()\n"
        "print(st.scheduler, st.cpus, st.memory_locked, seen['before'] == os.SCHED_FIFO, seen['after'] == os.SCHED_FIFO)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "SCHED_FIFO 5 (0,) True True True", out.stdout


def test_the_collector_is_off_in_the_loop_and_every_collection_timed() -> None:
    was = gc.isenabled()
    c = CollectorPolicy()
    try:
        c.start()
        assert not gc.isenabled() and c.frozen == gc.get_freeze_count() > 0
        x = []
        x.append(x)  # a cycle: only a collection frees it
        del x
        assert c.collect_young() >= 0 and c.collect_idle() >= 0
        assert c.collections == 2 and c.longest_s >= 0 and c.total_s >= c.longest_s
        d = c.as_dict()
        assert d["gc_collections"] == 2 and d["gc"].startswith("frozen after start-up")
    finally:
        c.stop()
        gc.unfreeze()
    assert gc.isenabled() == was


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_the_monitor_measures_gaps_and_stalls() -> None:
    clock = FakeClock()
    m = LoopMonitor(0.01, slack_s=0.002, clock=clock)
    assert m.enter() == 0.0  # the first callback
    m.leave(sample=True)
    clock.t += 0.009  # an idle gap shorter than the timer period: no stall
    assert m.enter() == 0.0
    m.leave(sample=True)
    clock.t += 0.030  # 30 ms without a callback, though the 10 ms timer should have run
    assert m.enter() == pytest.approx(0.018)
    m.leave(sample=True)
    assert m.stalls == 1 and m.stall_total_s == pytest.approx(0.018)
    assert m.longest_gap_s == pytest.approx(0.030) and m.longest_sample_interval_s == pytest.approx(0.030)


def test_a_callback_frozen_in_the_middle_is_a_stall() -> None:
    """Wall time without CPU time inside a callback (here a sleep, as a
    SIGSTOP would be) is reported by the next enter()."""
    m = LoopMonitor(0.01, slack_s=0.002)
    m.enter()
    time.sleep(0.03)
    m.leave(sample=True)
    stall = m.enter()
    assert 0.02 < stall < 0.1 and m.stalls == 1
    assert m.longest_callback_s >= 0.03
    p50, p99 = m.sample_cpu_s()
    assert 0 <= p50 <= p99 < 0.01  # the sleep cost no CPU
