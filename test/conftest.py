"""What the ROS tests share: one context and executor per test, in the DDS
domain of the test's file (its ``DOMAIN``), so that parallel runs do not
cross-talk."""

from __future__ import annotations

import time

import pytest


@pytest.fixture
def ros(request):
    """``(context, executor)`` in the module's ``DOMAIN``. The nodes are
    destroyed first on the way out: a node left alive keeps its DDS
    endpoints (a latched stop, say) visible to the next test in the
    domain."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=request.module.DOMAIN)
    ex = SingleThreadedExecutor(context=ctx)
    yield ctx, ex
    for node in ex.get_nodes():
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()
    rclpy.shutdown(context=ctx)


def spin_until(ex, cond, timeout=10.0) -> bool:
    """Spin ``ex`` until ``cond()`` holds or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        ex.spin_once(timeout_sec=0.02)
    return bool(cond())
