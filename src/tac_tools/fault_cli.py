"""`tac fault inject`: a fault by hand, through the plant's InjectFault service (what
`ros2 service call /grid/inject_fault tac_msgs/srv/InjectFault ...` would do)."""

from __future__ import annotations

import argparse
import time

from tac_ros.workspace import ros_env


def inject(bus: int, duration_s: float = 0.0, at_time_s: float = 0.0, impedance_pu: float = 0.0,
           namespace: str = "", timeout_s: float = 10.0):
    """Call the plant's InjectFault service from a node of its own; the response."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from tac.errors import TacError
    from tac.runtime import topics
    from tac_msgs.srv import InjectFault

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tac_fault_inject", namespace=namespace or "/", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    name = topics.INJECT_FAULT
    try:
        client = node.create_client(InjectFault, name)
        end = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > end:
                raise TacError(f"no plant offers {node.resolve_service_name(name)} after "
                               f"{timeout_s:g}s: is grid_sim running (same ROS_DOMAIN_ID, "
                               "namespace)?")
            ex.spin_once(timeout_sec=0.1)
        req = InjectFault.Request(bus=bus, duration_s=duration_s, at_time_s=at_time_s,
                                  impedance_pu=impedance_pu)
        future = client.call_async(req)
        while not future.done():
            if time.monotonic() > end:
                raise TacError(f"{name}: no response within {timeout_s:g}s")
            ex.spin_once(timeout_sec=0.1)
        return future.result()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _inject(args: argparse.Namespace) -> int:
    import os

    os.environ.update(ros_env())
    res = inject(args.bus, args.duration, args.at, args.impedance, args.namespace, args.timeout)
    if not res.accepted:
        print(f"fault refused: {res.message}")
        return 1
    print(f"fault accepted: event {res.event_id}, {res.message}")
    return 0


def register(cli) -> None:
    q = cli.command("fault", "inject", help="A three-phase fault at a bus of the running plant, "
                    "now or at a sim time (a client of its InjectFault service).", func=_inject)
    q.add_argument("--bus", type=int, required=True, help="fault bus (one of the case's)")
    q.add_argument("--duration", type=float, default=0.0, help="s; 0 = the plant's default")
    q.add_argument("--at", type=float, default=0.0, help="sim time (s); 0 = the next step")
    q.add_argument("--impedance", type=float, default=0.0, help="pu; 0 = the case's")
    q.add_argument("--namespace", default="", help="the graph's namespace (default: root)")
    q.add_argument("--timeout", type=float, default=10.0, help="wall s to wait for the plant")
