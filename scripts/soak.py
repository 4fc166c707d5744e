#!/usr/bin/env python3
"""Soak benchmark: dk_node and sim_legs for N messages (a table, not a test).

Runs ``sim_legs`` at ``--rate`` (default 1 kHz) into ``dk_node`` (default
parameters, started at the simulator's home pose) until ``--messages``
samples (default 1,000,000: about 17 minutes at 1 kHz) have been published,
and samples the resident memory (RSS) of both processes every ``--every``
seconds. It prints the series and, for each process, the growth from the
end of the warm-up (the first 10 % of the run: imports, DDS discovery,
caches) to the end, scaled to a million messages, against the target of
under 1 MB per 10^6 messages.

    .venv/bin/python scripts/soak.py [--messages 1000000] [--rate 1000] [--every 10]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HOME = [0.0, 0.0, 0.512414, 0.0, 0.0, 0.0, 1.0]
TARGET_MB_PER_MILLION = 1.0


def _rss_mb(pid: int) -> float | None:
    try:
        import psutil

        return psutil.Process(pid).memory_info().rss / 2**20
    except ImportError:
        pass
    except Exception:
        return None
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _spawn(module: str, args: list[str], log: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *args], stdout=log.open("w"),
                            stderr=subprocess.STDOUT, env=env, start_new_session=True)


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000, help="samples sim_legs publishes (default 10^6)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sim_legs rate_hz (default 1000)")
    ap.add_argument("--every", type=float, default=10.0, help="seconds between memory samples (default 10)")
    args = ap.parse_args(argv)
    duration = args.messages / args.rate
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(random.randint(150, 229))),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    logs = Path(tempfile.mkdtemp(prefix="gough_dk_soak_"))
    pose = "initial_pose:=[" + ",".join(repr(v) for v in HOME) + "]"
    node = _spawn("gough_dk_ros.ros.node", ["-p", pose], logs / "dk_node.log", env)
    time.sleep(3.0)  # the node up and subscribed before the first sample
    sim = _spawn("gough_dk_ros.ros.sim_legs", ["-p", f"rate_hz:={args.rate!r}", "-p", f"duration_s:={duration!r}"],
                 logs / "sim_legs.log", env)
    print(f"soak: {args.messages} messages at {args.rate:g} Hz ({duration:.0f} s); logs in {logs}", flush=True)
    print("| t [s] | messages | dk_node RSS [MB] | sim_legs RSS [MB] |")
    print("|---|---|---|---|")
    series = []
    t0 = time.monotonic()
    try:
        while sim.poll() is None:
            t = time.monotonic() - t0
            row = (t, min(args.messages, int(t * args.rate)), _rss_mb(node.pid), _rss_mb(sim.pid))
            if row[2] is not None and row[3] is not None:
                series.append(row)
                print(f"| {t:7.1f} | {row[1]:9d} | {row[2]:8.2f} | {row[3]:8.2f} |", flush=True)
            time.sleep(args.every)
    except KeyboardInterrupt:
        pass
    finally:
        _stop(sim)
        _stop(node)
    if len(series) < 3:
        print("soak: too short to measure growth", file=sys.stderr)
        return 1
    start = next(r for r in series if r[0] >= 0.1 * series[-1][0])
    end = series[-1]
    scale = 1e6 / max(1, end[1] - start[1])
    print(f"\ngrowth from {start[0]:.0f} s to {end[0]:.0f} s ({end[1] - start[1]} messages), per 10^6 messages:")
    for name, i in (("dk_node", 2), ("sim_legs", 3)):
        g = (end[i] - start[i]) * scale
        print(f"- {name}: {g:+.2f} MB ({'meets' if g < TARGET_MB_PER_MILLION else 'misses'} the target < {TARGET_MB_PER_MILLION:g} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
