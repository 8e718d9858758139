"""Running a TAC node: parameters declared from its pydantic model, clean SIGINT shutdown."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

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


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """rclpy.init, build the node, spin until Ctrl-C / shutdown, tear down cleanly."""
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except TacError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            if node.context.ok():
                node.get_logger().info("shutting down")
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
