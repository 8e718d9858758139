"""`tac param list|get|set NODE ...`: a node's parameters through its parameter services (what
`ros2 param` does). Structural parameters are read-only: a set is refused, with the reason."""

from __future__ import annotations

import argparse
import time

from tac_ros.workspace import ros_env


class _Session:
    """A node of its own and a parameter client of ``target``, spun until each answer."""

    def __init__(self, target: str, timeout_s: float) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("tac_param", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.client = AsyncParameterClient(self.node, target)
        self.target, self.timeout_s = target, timeout_s
        end = time.monotonic() + timeout_s
        while not self.client.services_are_ready():
            if time.monotonic() > end:
                self.close()
                from tac.errors import TacError

                raise TacError(f"node {target}: no parameter services after {timeout_s:g}s "
                               "(is it running? full name, e.g. /ibr/dc6/ibr_agent)")
            self.ex.spin_once(timeout_sec=0.1)

    def wait(self, future):
        end = time.monotonic() + self.timeout_s
        while not future.done():
            if time.monotonic() > end:
                from tac.errors import TacError

                raise TacError(f"node {self.target}: no answer within {self.timeout_s:g}s")
            self.ex.spin_once(timeout_sec=0.05)
        return future.result()

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _value(pv):
    from rclpy.parameter import parameter_value_to_python

    return parameter_value_to_python(pv)


def _list(args: argparse.Namespace) -> int:
    s = _Session(args.node, args.timeout)
    try:
        names = sorted(s.wait(s.client.list_parameters()).result.names)
        descs = s.wait(s.client.describe_parameters(names)).descriptors
        vals = s.wait(s.client.get_parameters(names)).values
        for d, v in zip(descs, vals, strict=True):
            ro = " (read-only)" if d.read_only else ""
            print(f"  {d.name}: {_value(v)!r}{ro}  # {d.description}" if d.description
                  else f"  {d.name}: {_value(v)!r}{ro}")
    finally:
        s.close()
    return 0


def _get(args: argparse.Namespace) -> int:
    s = _Session(args.node, args.timeout)
    try:
        v = s.wait(s.client.get_parameters([args.name])).values
    finally:
        s.close()
    print(_value(v[0]) if v else f"parameter {args.name!r} not set")
    return 0 if v else 1


def coerce(text: str, declared_type: int):
    """The value of ``text`` for a parameter of ``declared_type`` (rcl_interfaces
    ParameterType): a string parameter takes the text as it is (``0.8`` or ``{kind: fixed,
    value: 0.2}`` for a latency), any other the YAML value of the text."""
    import yaml
    from rcl_interfaces.msg import ParameterType

    if declared_type == ParameterType.PARAMETER_STRING:
        return text
    return yaml.safe_load(text)


def _set(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    s = _Session(args.node, args.timeout)
    try:
        desc = s.wait(s.client.describe_parameters([args.name])).descriptors
        value = coerce(args.value, desc[0].type if desc else 0)
        res = s.wait(s.client.set_parameters([Parameter(args.name, value=value)])).results[0]
    finally:
        s.close()
    if res.successful:
        print(f"set {args.node} {args.name} = {value!r}")
        return 0
    print(f"refused: {args.node} {args.name}: {res.reason}")
    return 1


def register(cli) -> None:
    for name, func, help_ in (("list", _list, "a node's parameters, values and descriptions"),
                              ("get", _get, "one parameter's value"),
                              ("set", _set, "set a parameter (tunable ones only; YAML value, "
                               "or the text as it is for a string parameter)")):
        p = cli.command("param", name, help=help_, func=lambda a, f=func: _env() or f(a))
        p.add_argument("node", help="full node name, e.g. /supervisor or /ibr/dc6/ibr_agent")
        if name != "list":
            p.add_argument("name")
        if name == "set":
            p.add_argument("value")
        p.add_argument("--timeout", type=float, default=10.0, help="wall s to wait")


def _env() -> None:
    import os

    os.environ.update(ros_env())
