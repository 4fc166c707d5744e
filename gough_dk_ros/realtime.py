"""Running a 1 kHz loop on a shared computer: real-time scheduling, memory
locking, the garbage collector, and the gaps in the loop itself.

Plain Python (no rclpy): ``dk_node`` and ``sim_legs`` apply the same
settings through :func:`apply_realtime`, and the tracker hears about the
node's own stalls from :class:`LoopMonitor`.

- **Scheduling** (:func:`apply_realtime`): SCHED_FIFO at a priority, a CPU
  affinity, and ``mlockall(MCL_CURRENT | MCL_FUTURE)``, as
  ``ros2_control_node`` does for its control loop. Each is applied to every
  thread of the process that exists at the call (the middleware's receive
  threads too: a receive thread left at normal priority waits behind the
  busy processes the loop was meant to overtake); threads created later
  inherit it. Each setting that is refused (no ``rtprio`` or ``memlock``
  limit, no CAP_SYS_NICE or CAP_IPC_LOCK) gives a warning and the process
  carries on without it. :class:`RealtimeStatus` says what is in effect.
- **Garbage collection** (:class:`CollectorPolicy`): after start-up,
  ``gc.freeze()`` moves every object that exists then (modules, robot,
  solver, messages) out of the collector's reach, and the automatic
  collector is switched off, so that no collection can start inside a
  sample's work. The loop's own garbage is freed by reference counting;
  what reference counting cannot free (cycles) is collected by
  :meth:`CollectorPolicy.collect_young` between samples, a generation-0/1
  pass over the objects made since the last one (tens of microseconds), and
  by a full pass only while the loop is idle. Every collection is timed.
- **Stalls** (:class:`LoopMonitor`): the longest interval between two
  callbacks, between two handled samples, and the longest callback. A gap
  between callbacks longer than the loop's own timer period means the
  process did not run at all (frozen by the kernel or the hypervisor,
  starved of CPU): the time beyond the period is a *stall*. The node tells
  the tracker, which does not count a stall against its grace time: a
  timing hiccup of the computer is not a fault of the robot.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import resource
import time
from dataclasses import dataclass, field
from typing import Callable

__all__ = [
    "RealtimeRequest",
    "RealtimeStatus",
    "apply_realtime",
    "CollectorPolicy",
    "LoopMonitor",
    "MAX_RT_PRIORITY",
]

MAX_RT_PRIORITY = 99
"""Highest SCHED_FIFO priority on Linux (``sched_get_priority_max``)."""

_MCL_CURRENT, _MCL_FUTURE = 1, 2  # <sys/mman.h> on Linux


@dataclass(frozen=True)
class RealtimeRequest:
    """What to apply at start.

    Attributes
    ----------
    priority: SCHED_FIFO priority 1..99; 0 (default) leaves the normal
        scheduler (SCHED_OTHER).
    cpus: CPU numbers the process may run on; empty (default) = all.
    lock_memory: ``mlockall(MCL_CURRENT | MCL_FUTURE)``, so that no page
        of the process is ever paged out (a page fault in the loop costs
        milliseconds). Off by default.
    """

    priority: int = 0
    cpus: tuple[int, ...] = ()
    lock_memory: bool = False

    @classmethod
    def of(cls, priority, cpus, lock_memory) -> "RealtimeRequest":
        """From parameter values as ROS gives them: ``cpus`` a list of CPU
        numbers, or None (an empty list in a parameter file arrives unset).
        ValueError naming the parameter otherwise."""
        cpus = [] if cpus is None else cpus
        if isinstance(cpus, (str, bytes, bool, int, float)) or not all(
            isinstance(c, int) and not isinstance(c, bool) for c in list(cpus)
        ):
            raise ValueError(f"cpu_affinity: expected a list of CPU numbers, got {cpus!r}")
        return cls(priority, tuple(cpus), lock_memory)

    def __post_init__(self) -> None:
        if isinstance(self.priority, bool) or not isinstance(self.priority, int) or not 0 <= self.priority <= MAX_RT_PRIORITY:
            raise ValueError(f"rt_priority: expected an integer in [0, {MAX_RT_PRIORITY}], got {self.priority!r}")
        cpus = tuple(self.cpus)
        if any(isinstance(c, bool) or not isinstance(c, int) or c < 0 for c in cpus) or len(set(cpus)) != len(cpus):
            raise ValueError(f"cpu_affinity: expected distinct CPU numbers >= 0, got {list(cpus)!r}")
        object.__setattr__(self, "cpus", cpus)
        if not isinstance(self.lock_memory, bool):
            raise ValueError(f"lock_memory: expected a boolean, got {self.lock_memory!r}")


@dataclass(frozen=True)
class RealtimeStatus:
    """What is in effect after :func:`apply_realtime`.

    Attributes
    ----------
    scheduler: ``"SCHED_FIFO 50"`` or ``"SCHED_OTHER"`` (of the calling thread).
    cpus: the CPUs the process may run on.
    memory_locked: True when ``mlockall`` succeeded.
    warnings: one sentence per setting that could not be applied.
    """

    scheduler: str
    cpus: tuple[int, ...]
    memory_locked: bool
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {"rt_scheduler": self.scheduler, "cpu_affinity": list(self.cpus), "memory_locked": self.memory_locked}


def _threads() -> list[int]:
    """Thread ids of this process (Linux: ``/proc/self/task``); [0] (the
    calling thread) elsewhere."""
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def _scheduler_now() -> str:
    try:
        policy = os.sched_getscheduler(0)
        if policy == os.SCHED_FIFO:
            return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
        if policy == getattr(os, "SCHED_RR", -1):
            return f"SCHED_RR {os.sched_getparam(0).sched_priority}"
    except (AttributeError, OSError):
        pass
    return "SCHED_OTHER"


def _cpus_now() -> tuple[int, ...]:
    try:
        return tuple(sorted(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return ()


def _why(exc: OSError) -> str:
    return os.strerror(exc.errno) if exc.errno else str(exc)


def apply_realtime(req: RealtimeRequest, log: Callable[[str], None] = print, warn: Callable[[str], None] = print) -> RealtimeStatus:
    """Apply ``req`` to every thread of this process; one ``log`` line per
    setting applied and one ``warn`` line per setting refused (never an
    exception for a refusal). Returns what is in effect.

    The memory lock raises ``RLIMIT_MEMLOCK`` to unlimited first where the
    process may (root, or a hard limit already unlimited): ``mlockall`` of a
    Python process with the middleware loaded needs far more than the usual
    8 MiB default.
    """
    warnings: list[str] = []

    def refused(text: str) -> None:
        warnings.append(text)
        warn(text)

    if req.cpus:
        try:
            for tid in _threads():
                os.sched_setaffinity(tid, req.cpus)
            log(f"CPU affinity {list(req.cpus)}")
        except (AttributeError, OSError, ValueError) as exc:
            why = _why(exc) if isinstance(exc, OSError) else str(exc)
            refused(f"cpu_affinity {list(req.cpus)} not applied ({why}); running on CPUs {list(_cpus_now())}")
    if req.lock_memory:
        try:
            soft, hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
            if soft != resource.RLIM_INFINITY:
                try:
                    resource.setrlimit(resource.RLIMIT_MEMLOCK, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
                except (OSError, ValueError):
                    pass  # mlockall then fails with ENOMEM/EPERM and says so below
            libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
            if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
                err = ctypes.get_errno()
                raise OSError(err, os.strerror(err))
            log("memory locked (mlockall MCL_CURRENT | MCL_FUTURE)")
        except (AttributeError, OSError) as exc:
            limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
            shown = "unlimited" if limit == resource.RLIM_INFINITY else f"{limit} bytes"
            refused(f"lock_memory not applied ({_why(exc) if isinstance(exc, OSError) else exc}; RLIMIT_MEMLOCK {shown}): "
                    "raise memlock in /etc/security/limits.conf or grant CAP_IPC_LOCK")
    locked = req.lock_memory and not any(w.startswith("lock_memory") for w in warnings)
    if req.priority:
        try:
            param = os.sched_param(req.priority)
            for tid in _threads():
                try:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, param)
                except ProcessLookupError:
                    pass  # a thread that ended meanwhile
            log(f"SCHED_FIFO priority {req.priority}, every thread of the process")
        except (AttributeError, OSError) as exc:
            refused(f"rt_priority {req.priority} not applied ({_why(exc) if isinstance(exc, OSError) else exc}): "
                    "raise rtprio in /etc/security/limits.conf or grant CAP_SYS_NICE; running with SCHED_OTHER")
    return RealtimeStatus(_scheduler_now(), _cpus_now(), locked, tuple(warnings))


@dataclass
class CollectorPolicy:
    """The garbage collector kept out of the samples' way (module docstring).

    :meth:`start` once start-up is done; :meth:`collect_young` between
    samples (the node calls it from its diagnostics timer, every 0.5 s);
    :meth:`collect_idle` when the loop has been idle. Counters:
    ``collections``, ``longest_s`` and ``total_s`` of the collections this
    policy ran, and ``frozen`` (objects moved out of reach at start).
    """

    collections: int = 0
    longest_s: float = 0.0
    total_s: float = 0.0
    frozen: int = 0
    started: bool = False
    _was_enabled: bool = field(default=True, repr=False)

    def start(self) -> None:
        gc.collect()  # start-up's garbage, before freezing what is left
        gc.freeze()
        self.frozen = gc.get_freeze_count()
        self._was_enabled = gc.isenabled()
        gc.disable()
        self.started = True

    def stop(self) -> None:
        if self.started and self._was_enabled:
            gc.enable()
        self.started = False

    def _timed(self, generation: int) -> float:
        t0 = time.perf_counter()
        gc.collect(generation)
        dt = time.perf_counter() - t0
        self.collections += 1
        self.total_s += dt
        self.longest_s = max(self.longest_s, dt)
        return dt

    def collect_young(self) -> float:
        """Generations 0 and 1: what the loop made since the last call."""
        return self._timed(1)

    def collect_idle(self) -> float:
        """A full collection (generation 2): only while no sample is due."""
        return self._timed(2)

    def as_dict(self) -> dict[str, object]:
        return {
            "gc": "frozen after start-up, automatic collection off, young generations between samples"
            if self.started else "automatic (Python's default)",
            "gc_frozen_objects": self.frozen,
            "gc_collections": self.collections,
            "gc_longest_ms": 1e3 * self.longest_s,
        }


class LoopMonitor:
    """Gaps in a callback loop whose timer runs every ``timer_period_s``.

    Call :meth:`enter` at the start of every callback and :meth:`leave` at
    its end (``sample=True`` for a callback that handled a sample).
    :meth:`enter` returns the *stall* since the last callback began: the
    idle time beyond ``timer_period_s + slack_s`` (the timer itself should
    have run in it, so the process was not running), plus the time the last
    callback spent off the CPU beyond ``slack_s`` (its wall time less its
    thread's CPU time: frozen or starved in the middle of its work; the
    callbacks do no blocking I/O). Module docstring. Counters: ``stalls``, ``stall_total_s``,
    ``longest_gap_s`` (idle time between two callbacks),
    ``longest_sample_interval_s`` (between the starts of two sample
    callbacks), ``longest_callback_s``, and the CPU time of the last
    :data:`CPU_WINDOW` sample callbacks (:meth:`sample_cpu_s`).
    """

    CPU_WINDOW = 1000

    def __init__(self, timer_period_s: float, slack_s: float = 0.002, clock: Callable[[], float] = time.perf_counter):
        self.expected_s = float(timer_period_s) + float(slack_s)
        self._clock = clock
        self._last_end: float | None = None
        self._start = 0.0
        self.slack_s = float(slack_s)
        self._cpu0 = 0
        self._cpu = [0] * self.CPU_WINDOW  # ns, a ring: no allocation per sample
        self._cpu_n = 0
        self._off_cpu_s = 0.0  # the last callback's stall, reported by the next enter()
        self._last_sample: float | None = None
        self.stalls = 0
        self.stall_total_s = 0.0
        self.longest_gap_s = 0.0
        self.longest_sample_interval_s = 0.0
        self.longest_callback_s = 0.0
        self.last_callback_s = 0.0  # the wall time of the callback that ended last

    def enter(self) -> float:
        now = self._clock()
        self._start = now
        self._cpu0 = time.thread_time_ns()
        inside, self._off_cpu_s = self._off_cpu_s, 0.0
        if self._last_end is None:
            return inside
        gap = now - self._last_end
        if gap > self.longest_gap_s:
            self.longest_gap_s = gap
        stall = gap - self.expected_s
        if stall <= 0.0:
            return inside
        self.stalls += 1
        self.stall_total_s += stall
        return stall + inside

    def leave(self, sample: bool = False) -> None:
        now = self._clock()
        cpu = time.thread_time_ns() - self._cpu0
        d = now - self._start
        self.last_callback_s = d
        if d > self.longest_callback_s:
            self.longest_callback_s = d
        off = d - cpu * 1e-9 - self.slack_s
        if off > 0.0:
            self.stalls += 1
            self.stall_total_s += off
            self._off_cpu_s = off
        if sample:
            self._cpu[self._cpu_n % self.CPU_WINDOW] = cpu
            self._cpu_n += 1
            if self._last_sample is not None and self._start - self._last_sample > self.longest_sample_interval_s:
                self.longest_sample_interval_s = self._start - self._last_sample
            self._last_sample = self._start
        self._last_end = now

    def sample_cpu_s(self) -> tuple[float, float] | None:
        """CPU time (s) of the sample callbacks, p50 and p99 over the last
        :data:`CPU_WINDOW`: the node's own work per sample (reading,
        tracker, publishing), not the middleware's receive threads."""
        n = min(self._cpu_n, self.CPU_WINDOW)
        if not n:
            return None
        v = sorted(self._cpu[:n])
        return v[n // 2] * 1e-9, v[min(n - 1, (99 * n) // 100)] * 1e-9

    def as_dict(self) -> dict[str, object]:
        cpu = self.sample_cpu_s()
        return {
            "sample_cpu_p50_us": None if cpu is None else 1e6 * cpu[0],
            "sample_cpu_p99_us": None if cpu is None else 1e6 * cpu[1],
            "loop_longest_gap_ms": 1e3 * self.longest_gap_s,
            "loop_longest_callback_ms": 1e3 * self.longest_callback_s,
            "sample_interval_max_ms": 1e3 * self.longest_sample_interval_s,
            "stalls": self.stalls,
            "stall_total_ms": 1e3 * self.stall_total_s,
        }

