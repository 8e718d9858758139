"""Running a TAC node: parameters from its pydantic model, clean SIGINT / SIGTERM shutdown."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from tac.errors import TacError
from tac_ros.params import NodeParams, describe, validate


def declare_params(node: Node, model: type[NodeParams]) -> NodeParams:
    """Declare every field of `model` as a ROS parameter; return the validated values.

    Values from ``--params-file`` / ``-p`` overrides apply at declaration, as usual in rclpy. An
    invalid value raises :class:`tac.errors.ConfigError` naming the parameter.
    """
    values = {}
    for name, (default, description) in describe(model).items():
        desc = ParameterDescriptor(description=description)
        if isinstance(default, list) and not default:
            desc.dynamic_typing = True
        values[name] = node.declare_parameter(name, default, desc).value
    return validate(model, values, f"node {node.get_fully_qualified_name()}")


POLL_S = 0.1  #: the spin loop checks for a stop request this often, at the latest


class StopOnSignal:
    """SIGINT/SIGTERM handling for a ROS process, in place of rclpy's (installed for good).

    rclpy's handler invalidates the context at once, so a callback running at that moment fails
    (``RCLError: publisher's context is invalid``). Here a signal raises KeyboardInterrupt while
    `interrupt` is true (building the node); after that it only sets `requested`, the spin loop
    returns after the current callback (within :data:`POLL_S`) and teardown races nothing."""

    def __init__(self, interrupt: bool = True) -> None:
        self.requested, self.interrupt = False, interrupt
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, self._on_signal)

    def _on_signal(self, signum, frame) -> None:
        self.requested = True
        if self.interrupt:
            raise KeyboardInterrupt


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """rclpy.init, build the node, spin until SIGINT / SIGTERM / shutdown, tear down; 0 then."""
    stop = StopOnSignal()
    node = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stop.interrupt = False
        while not stop.requested and node.context.ok():
            executor.spin_once(timeout_sec=POLL_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except TacError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        stop.interrupt = False  # a signal during teardown is only noted
        if node is not None:
            if node.context.ok():
                node.get_logger().info("shutting down")
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
