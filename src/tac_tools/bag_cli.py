"""`tac bag record`, `tac bag play` and `tac bag reindex`."""

from __future__ import annotations

import argparse
import time

from tac_ros.workspace import ros_env


def _record(args: argparse.Namespace) -> int:
    import os

    os.environ.update(ros_env())
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from tac_tools.bag import FLUSH_PERIOD_S, BagRecorder

    rclpy.init()
    node = rclpy.create_node("tac_bag_recorder", parameter_overrides=[
        Parameter("use_sim_time", value=not args.wall_time)])
    rec = BagRecorder(node, args.output)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    print(f"recording tac topics to {args.output} (Ctrl-C to stop; chunks of <= 1 MiB or "
          f"{FLUSH_PERIOD_S:g} s reach the disk as they close)", flush=True)
    try:
        while time.monotonic() < end and rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rec.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"recorded {rec.count} messages on {len(rec.conns)} topics -> {args.output}")
    return 0


def _play(args: argparse.Namespace) -> int:
    import os

    os.environ.update(ros_env())
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from tac_tools.bag import BagPlayer, read_bag

    msgs = read_bag(args.bag, args.topics or None)
    rclpy.init()
    node = rclpy.create_node("tac_bag_player")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    player = BagPlayer(node, msgs, args.rate)
    try:
        end = time.monotonic() + args.wait
        while time.monotonic() < end:  # give subscribers time to match (DDS discovery)
            ex.spin_once(timeout_sec=0.05)
        n = player.play(lambda s: ex.spin_once(timeout_sec=s))
    except KeyboardInterrupt:
        n = -1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"played {n} messages from {args.bag} at rate {args.rate}")
    return 0


def _reindex(args: argparse.Namespace) -> int:
    from tac_tools.bag import reindex

    r = reindex(args.bag)
    total = sum(r.counts.values())
    if not r.changed:
        print(f"{r.bag}: already indexed (metadata.yaml and MCAP summary present, {total} "
              "messages); nothing to do")
        return 0
    print(f"reindexed {r.bag}: {total} messages recovered on {len(r.counts)} topics")
    for topic, n in sorted(r.counts.items()):
        print(f"  {topic}: {n}")
    for line in r.truncated or ["none (every record was complete)"]:
        print(f"  truncated tail: {line}")
    print(f"  originals kept as {', '.join(p.name for p in r.kept)}")
    return 0


def register(cli) -> None:
    p = cli.command("bag", "record", help="Record the tac topics and /clock to an MCAP rosbag2 bag.",
                    func=_record)
    p.add_argument("-o", "--output", required=True, help="bag folder to create")
    p.add_argument("--duration", type=float, default=0.0, help="wall seconds; 0 = until Ctrl-C")
    p.add_argument("--wall-time", action="store_true", help="stamp with wall time, not /clock")
    p = cli.command("bag", "play", help="Republish a bag with its original timing and /clock.",
                    func=_play)
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    p.add_argument("--topics", nargs="*", help="only these topics")
    p.add_argument("--wait", type=float, default=1.0, help="seconds to wait for subscribers")
    p = cli.command("bag", "reindex", func=_reindex,
                    help="Rebuild metadata.yaml and the MCAP index of a bag whose recorder died.")
    p.add_argument("bag", help="bag folder (or its .mcap file)")
