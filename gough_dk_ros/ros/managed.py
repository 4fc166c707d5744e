"""The ``gough_dk`` node as a managed (lifecycle) node: executable
``dk_managed_node``, the same topics, parameters and behaviour as
``dk_node`` once active, with the transitions a launch system or a
lifecycle manager drives through ``~/change_state``:

- ``configure``: load the robot, build the solver and the tracker, create
  the topics, timers and ``~/reset`` (a parameter it cannot run with fails
  the transition, with the reason logged, and the node stays unconfigured);
- ``activate``: certify from the next sample on; ``stop`` is published true
  until a sample localises (by ``solve_all``, or around ``initial_pose``);
- ``deactivate``: publish ``stop`` true, then ignore the samples (the
  tracker forgets its pose: the next activation localises again);
- ``cleanup``: destroy what ``configure`` made; ``shutdown``: the same,
  from any state.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from ..realtime import CollectorPolicy
from ..tracker import Tracker
from .node import NODE_NAME, ParameterError, _Core, _tear_down, init_with_stop_flag, make_executor, spin

__all__ = ["ManagedDKNode", "main"]


class ManagedDKNode(_Core, LifecycleNode):
    """The ``gough_dk`` node with a lifecycle. Keyword arguments go to
    ``rclpy.lifecycle.LifecycleNode``. The parameters are declared at
    construction (so they can be set before ``configure``); nothing else
    is made until then."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self._active = False
        try:
            self._declare()
        except BaseException:
            self.destroy_node()
            raise

    def _publisher(self, msg_type, topic: str, qos):
        return self.create_lifecycle_publisher(msg_type, topic, qos)

    def _destroy_publisher(self, pub) -> None:
        self.destroy_lifecycle_publisher(pub)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._build()
        except ParameterError as exc:
            self.get_logger().error(f"configure refused: invalid parameter: {exc}")
            self._teardown()
            return TransitionCallbackReturn.FAILURE
        if self.realtime_status is None:  # once per process, as dk_node does at start
            self.apply_realtime()
        self.get_logger().info(f"configured: robot {self.robot.name!r}, input {self.input_mode}")
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)  # the publishers first: the stop below must go out
        if ret != TransitionCallbackReturn.SUCCESS:
            return ret
        self.tracker = Tracker(self.tracker.solver, self.tracker.config)  # localise afresh
        self._active = True
        self._start()
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._publish_stop(True)  # while the publishers are still active
        self._active = False
        self.get_logger().info("deactivated: stop published; samples are ignored until activate")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._active:
            self._publish_stop(True)
            self._active = False
        if self._built:  # configured
            self._teardown()
        return super().on_shutdown(state)


def main(args=None) -> int:
    """Init, spin the managed node (unconfigured until a lifecycle manager
    configures it), clean shutdown on SIGINT/SIGTERM."""
    stopping = init_with_stop_flag(args)
    node = executor = None
    status = 0
    try:
        executor = make_executor()
        node = ManagedDKNode()
        executor.add_node(node)
        node.collector = CollectorPolicy()
        node.collector.start()  # no automatic collection inside a sample (gough_dk_ros.realtime)
        node.get_logger().info("unconfigured: waiting for configure (~/change_state)")
        spin(executor, stop=stopping)
    except ParameterError as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"invalid parameter: {exc}")
        status = 2
    except KeyboardInterrupt:
        pass
    finally:
        _tear_down(executor, node)
    return status


if __name__ == "__main__":
    sys.exit(main())
