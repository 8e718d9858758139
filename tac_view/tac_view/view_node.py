"""`view` node: the live view. Serves every tac topic and /clock, unchanged (CDR), plus the
decision summary and each DC's on/off, on a Foxglove WebSocket server (loopback by default).
Logic: tac_tools.view.bridge.FoxgloveBridge."""

from __future__ import annotations

import sys

from rclpy.node import Node

from tac_ros.diagnostics import Diagnostics
from tac_ros.node import declare_params, run_node
from tac_ros.params import ViewParams
from tac_tools.view.bridge import FoxgloveBridge, check_bind


class ViewNode(Node):
    def __init__(self, node_name: str = "view", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, ViewParams)
        check_bind(p.host, p.allow_remote)  # before anything listens
        self.diag = Diagnostics(self)
        self.bridge = FoxgloveBridge(self, p, self.diag)
        self.get_logger().info(f"view up: serving {self.bridge.url} (Foxglove: Open connection "
                               f"-> Foxglove WebSocket -> {self.bridge.url}; layouts in "
                               f"config/foxglove/)")

    def destroy_node(self):
        self.bridge.close()
        return super().destroy_node()


NODE_CLASS = ViewNode


def main(args: list[str] | None = None) -> int:
    return run_node(ViewNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
