"""`tac view`: the live view of a running graph in Foxglove (the ``tac_view view`` node, started
as `tac run` would, with the graph's namespace and its case's params file)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tac_tools.view.bridge import check_bind, url


def view_args(args: argparse.Namespace) -> tuple[list[str], str]:
    """The node's ROS arguments for the command line, and the layout file to suggest."""
    from tac.runtime.topics import join
    from tac_tools.graph import _path, clock_remap, load_graph
    from tac_tools.view.layout import layout_path

    ros = ["--ros-args"]
    case = "kundur"
    namespace = args.namespace or ""
    if args.graph:
        spec = load_graph(args.graph)
        case, namespace = spec.case, args.namespace or spec.namespace
        params = next((n.params for n in spec.nodes if n.params), "")
        if params:
            ros += ["--params-file", str(_path(params))]
    ros += ["-p", "use_sim_time:=true", "-p", f"host:={args.host}", "-p", f"port:={args.port}",
            "-p", f"allow_remote:={'true' if args.allow_remote else 'false'}"]
    if join(namespace, "") != "/":
        ros += ["-r", f"__ns:={join(namespace, '')}", *clock_remap(namespace)]
    return ros, str(layout_path(case))


def connect_hint(address: str, layout: Path) -> str:
    """What to tell a user: where to connect and which layout to import."""
    from tac_ros.workspace import repo_root

    shown = layout.relative_to(repo_root()) if layout.is_relative_to(repo_root()) else layout
    return (f"live view: {address} (in Foxglove: Open connection -> Foxglove WebSocket -> "
            f"{address}; layout: Layouts -> Import from file -> {shown})")


def _view(args: argparse.Namespace) -> int:
    from tac_ros.workspace import ros_env
    from tac_tools.ament import resolve_executable

    check_bind(args.host, args.allow_remote)
    ros, layout = view_args(args)
    env = ros_env()
    os.environ.update(env)
    exe = resolve_executable("tac_view", "view")
    print(connect_hint(url(args.host, args.port) if args.port else "the URL the node logs",
                       Path(layout)), flush=True)
    argv = [str(exe), *ros]
    os.execve(argv[0], argv, env)  # the node replaces this process, as `tac run` does
    return 0  # unreachable


def register(cli) -> None:
    p = cli.command("view", help="Live view: serve the running graph to Foxglove over its "
                    "WebSocket protocol (loopback only unless --allow-remote).", func=_view)
    p.add_argument("--graph", help="the graph file being watched: its namespace, its case's "
                   "params file and layout (default: the root namespace)")
    p.add_argument("--namespace", default=None, help="the graph's namespace (overrides the "
                   "graph file's)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0 = any)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a non-loopback --host: the protocol has no authentication, "
                   "anyone who reaches the port sees every topic")
