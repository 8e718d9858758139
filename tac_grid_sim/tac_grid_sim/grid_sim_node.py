"""`grid_sim` node: thin adapter; parameters in tac_ros.params.GridSimParams."""

from __future__ import annotations

import sys

from rclpy.node import Node

from tac_ros.node import declare_params, run_node
from tac_ros.params import GridSimParams


class GridSimNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("grid_sim", **kwargs)
        self.params = declare_params(self, GridSimParams)
        self.get_logger().info(f"grid_sim up: {self.params.model_dump()}")


def main(args: list[str] | None = None) -> int:
    return run_node(GridSimNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
