"""Running a TAC node: parameters from its pydantic model, clean SIGINT / SIGTERM shutdown."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from tac.errors import ConfigError, TacError
from tac_ros.params import NodeParams, describe, validate


def declare_params(node: Node, model: type[NodeParams],
                   on_change: Callable[[NodeParams, set[str]], None] | None = None) -> NodeParams:
    """Declare every field of `model` as a ROS parameter; return the validated values.

    Values from ``--params-file`` / ``-p`` overrides apply at declaration, as usual in rclpy; an
    invalid value raises :class:`tac.errors.ConfigError` naming the parameter. Descriptors carry
    the description and the schema's range. Fields marked tunable may be set while the node runs
    (validated by the model, then ``on_change(new_params, changed_names)``); every other field is
    read-only, so a ``set`` is refused with the reason instead of being silently ignored.
    """
    values = {}
    info = describe(model)
    for name, pi in info.items():
        desc = ParameterDescriptor(
            description=pi.description + ("" if pi.tunable else " (read-only: restart the node "
                                          "to change it)"),
            read_only=not pi.tunable)
        if isinstance(pi.default, list) and not pi.default:
            desc.dynamic_typing = True
        if isinstance(pi.default, float) and (pi.low is not None or pi.high is not None):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(pi.low if pi.low is not None else -1e308),
                to_value=float(pi.high if pi.high is not None else 1e308), step=0.0)]
        elif isinstance(pi.default, int) and not isinstance(pi.default, bool) and (
                pi.low is not None or pi.high is not None):
            desc.integer_range = [IntegerRange(
                from_value=int(pi.low if pi.low is not None else -(2**63)),
                to_value=int(pi.high if pi.high is not None else 2**63 - 1), step=1)]
        try:
            values[name] = node.declare_parameter(name, pi.default, desc).value
        except InvalidParameterValueException as exc:
            raise ConfigError(f"node {node.get_fully_qualified_name()}: parameter {name}: "
                              f"{exc}") from None
    where = f"node {node.get_fully_qualified_name()}"
    current = validate(model, values, where)
    tunable = {n for n, pi in info.items() if pi.tunable}
    if not tunable:
        return current
    state = {"params": current}

    def check(params) -> SetParametersResult:
        changed = {p.name: p.value for p in params if p.name in tunable}
        if not changed:
            return SetParametersResult(successful=True)
        try:
            new = validate(model, {**state["params"].model_dump(), **changed}, where)
            if on_change is not None:
                on_change(new, set(changed))
        except (TacError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        state["params"] = new
        node.get_logger().info(f"parameters set: {changed}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)
    return current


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


EXECUTORS = ("events", "single")


def make_executor(kind: str | None = None, context=None):
    """The executor a node process spins: rclpy's EventsExecutor by default (``TAC_EXECUTOR``
    = ``events`` | ``single``). Its wait loop is in C++; the SingleThreadedExecutor rebuilds
    its wait set in Python at every message, which on the WECC-179 graph (3,300 PMU samples/s
    into the supervisor) cost 1.9x the supervisor's CPU, 3.4x the coordinator's and 2.5x each
    agent's (measured over one 20 s run). The single-threaded one stays for the in-process
    test harness and as a fallback."""
    kind = kind or os.environ.get("TAC_EXECUTOR", "events")
    if kind not in EXECUTORS:
        raise ConfigError(f"TAC_EXECUTOR={kind!r}: expected one of {EXECUTORS}")
    if kind == "events":
        import contextlib

        from rclpy.experimental import EventsExecutor

        try:  # it enables faulthandler on sys.stderr: a captured one (pytest) has no fileno
            sys.stderr.fileno()
            return EventsExecutor(context=context)
        except (AttributeError, OSError, ValueError):
            with contextlib.redirect_stderr(sys.__stderr__):
                return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """rclpy.init, build the node, spin until SIGINT / SIGTERM / shutdown, tear down; 0 then."""
    stop = StopOnSignal()
    node = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = factory()
        executor = make_executor()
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
