"""The whole graph in one process: every node in one executor (the `tac launch --single-process`
option, also what the ROS tests use)."""

from __future__ import annotations

import importlib

from rclpy.parameter import Parameter

from tac_tools.graph import GraphSpec, clock_remap, expand, use_sim_time


def node_class(package: str, executable: str):
    """The node class behind `<package> <executable>`: module <package>.<executable>_node,
    attribute NODE_CLASS."""
    module = importlib.import_module(f"{package}.{executable}_node")
    return module.NODE_CLASS


def build_nodes(spec: GraphSpec, context, source: str = "graph", extra=None) -> list:
    nodes = []
    remap = clock_remap(spec.namespace)
    for place, _, values in expand(spec, source, extra):
        n = place.node
        params = [Parameter(k, value=v) for k, v in values.items()]
        params.append(Parameter("use_sim_time", value=use_sim_time(place)))
        cls = node_class(n.package, n.executable)
        nodes.append(cls(context=context, parameter_overrides=params,
                         node_name=n.name or n.executable, namespace=place.namespace,
                         cli_args=["--ros-args", *remap] if remap else None))
    return nodes
