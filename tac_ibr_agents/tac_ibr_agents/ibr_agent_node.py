"""`ibr_agent` node: thin adapter; parameters in tac_ros.params.IbrAgentParams."""

from __future__ import annotations

import sys

from rclpy.node import Node

from tac_ros.node import declare_params, run_node
from tac_ros.params import IbrAgentParams


class IbrAgentNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("ibr_agent", **kwargs)
        self.params = declare_params(self, IbrAgentParams)
        self.get_logger().info(f"ibr_agent up: {self.params.model_dump()}")


def main(args: list[str] | None = None) -> int:
    return run_node(IbrAgentNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
