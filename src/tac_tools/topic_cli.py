"""`tac topic list | echo | hz`: topic introspection without the ROS 2 CLI (there is no ros2cli
wheel), on rclpy's graph API and the message classes.

* ``list [-t]``: the topics (with their types) discovered within ``--spin-time`` s.
* ``echo TOPIC [--once | --count N]``: each message as YAML, then ``---``, as ``ros2 topic echo``
  prints it (sequences and strings cut at 128 items unless ``--full-length``).
* ``hz TOPIC [--window N]``: every second, the average rate and the min / max / std dev of the
  period over the last N periods, as ``ros2 topic hz`` prints them, but in **wall time** (arrival
  on the steady clock), not sim time.

A topic not in the graph: wait ``--timeout`` s, then an error naming it and the known topics.
QoS as ros2's: reliable / transient-local only if every publisher is, so best-effort PMU
streams are heard too. Ctrl-C or SIGTERM ends any of them with status 0.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time
from collections import deque

import yaml

from tac.errors import TacError

TRUNCATE = 128  #: ros2 topic echo's default --truncate-length


def message_class(type_name: str):
    """The class of ``pkg/msg/Type``, as rosidl_runtime_py's get_message (not in the venv)."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise TacError(f"cannot load message type {type_name!r} ({exc}); is its package built "
                       "and env.sh sourced?") from None


def to_plain(value, truncate: int | None = TRUNCATE):
    """A message as dicts / lists / scalars, field by field (``get_fields_and_field_types``),
    as rosidl_runtime_py's message_to_ordereddict; bytes as integers."""
    if hasattr(value, "get_fields_and_field_types"):
        fields = value.get_fields_and_field_types()
        return {f: to_plain(getattr(value, f), truncate) for f in fields}
    if isinstance(value, str):
        return value[:truncate] + "..." if truncate is not None and len(value) > truncate else value
    if isinstance(value, bytes | bytearray):
        value = list(value)
    if hasattr(value, "tolist"):  # array.array, numpy arrays and scalars
        value = value.tolist()
    if isinstance(value, list | tuple):
        cut = truncate is not None and len(value) > truncate
        return [to_plain(v, truncate) for v in value[:truncate]] + (["..."] if cut else [])
    return value


def message_to_yaml(msg, truncate: int | None = TRUNCATE) -> str:
    return yaml.safe_dump(to_plain(msg, truncate), sort_keys=False, allow_unicode=True,
                          default_flow_style=False, width=sys.maxsize)


class Session:
    """A hidden node on a context of its own; SIGINT / SIGTERM set `stop.requested`."""

    def __enter__(self) -> Session:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from tac_ros.node import StopOnSignal

        self.stop = StopOnSignal(interrupt=False)
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"_tac_topic_{os.getpid()}", context=self.ctx,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.ctx)

    def spin_until(self, done=lambda: False, timeout: float = math.inf) -> bool:
        """Spin until `done()`, `timeout` s or a stop request; `done()` then."""
        end = time.monotonic() + timeout
        while not done() and not self.stop.requested and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
        return bool(done())

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def wait_for_topic(self, topic: str, timeout: float) -> str | None:
        """`topic`'s type once the graph has a publisher of it (whose QoS the subscription must
        match: a subscriber alone, discovered first, says nothing of it); None on a stop
        request; TacError after timeout if the graph has no such topic at all."""
        self.spin_until(lambda: topic in self.topics()
                        and self.node.count_publishers(topic) > 0, timeout)
        if self.stop.requested:
            return None
        types = self.topics().get(topic)
        if types is not None and self.node.count_publishers(topic) == 0:
            print(f"{topic}: no publisher after {timeout:g} s; subscribing reliable (a "
                  "best-effort publisher that comes later will not be heard)", file=sys.stderr)
        if types is None:
            from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

            known = [t for t in sorted(self.topics()) if not topic_or_service_is_hidden(t)]
            raise TacError(f"topic {topic} not found after {timeout:g} s; known topics: "
                           f"{', '.join(known) or 'none'}")
        if len(types) != 1:
            raise TacError(f"topic {topic} has more than one type: {', '.join(types)}")
        return types[0]

    def subscribe(self, topic: str, type_name: str, callback, raw: bool = False):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        pubs = [i.qos_profile for i in self.node.get_publishers_info_by_topic(topic)]
        best_effort = any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in pubs)
        latched = bool(pubs) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in pubs)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else
                         ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if latched else DurabilityPolicy.VOLATILE)
        return self.node.create_subscription(message_class(type_name), topic, callback, qos,
                                             raw=raw)

    def resolve(self, topic: str) -> str:
        return self.node.resolve_topic_name(topic)


def _list(args: argparse.Namespace) -> int:
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    with Session() as s:
        s.spin_until(timeout=args.spin_time)
        # discovery goes on while the graph still grows (a loaded machine): until it has been
        # stable for half a second, at most three times --spin-time in all
        end, seen = time.monotonic() + 2 * args.spin_time, set(s.topics())
        while time.monotonic() < end:
            s.spin_until(timeout=0.5)
            now = set(s.topics())
            if now == seen:
                break
            seen = now
        for name, types in sorted(s.topics().items()):
            if args.include_hidden_topics or not topic_or_service_is_hidden(name):
                print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _echo(args: argparse.Namespace) -> int:
    want = 1 if args.once else args.count
    truncate = None if args.full_length else TRUNCATE
    got = 0

    def on_msg(msg) -> None:
        nonlocal got
        if not want or got < want:
            got += 1
            sys.stdout.write(message_to_yaml(msg, truncate) + "---\n")
            sys.stdout.flush()

    with Session() as s:
        topic = s.resolve(args.topic)
        type_name = s.wait_for_topic(topic, args.timeout)
        if type_name is not None:
            s.subscribe(topic, type_name, on_msg)
            s.spin_until(lambda: bool(want) and got >= want)
    return 0


def rate_line(periods) -> str:
    """ros2 topic hz's report of the periods (seconds) between the last messages."""
    n = len(periods)
    mean = sum(periods) / n
    std = math.sqrt(sum((p - mean) ** 2 for p in periods) / n)
    return (f"average rate: {1.0 / mean if mean > 0 else math.inf:.3f}\n\tmin: {min(periods):.3f}s "
            f"max: {max(periods):.3f}s std dev: {std:.5f}s window: {n + 1}")


def _hz(args: argparse.Namespace) -> int:
    periods: deque[float] = deque(maxlen=args.window)
    last = [None, 0]  # arrival of the last message (steady clock), messages so far

    def on_msg(_raw) -> None:
        now = time.monotonic()
        if last[0] is not None:
            periods.append(now - last[0])
        last[0], last[1] = now, last[1] + 1

    with Session() as s:
        topic = s.resolve(args.topic)
        type_name = s.wait_for_topic(topic, args.timeout)
        if type_name is None:
            return 0
        s.subscribe(topic, type_name, on_msg, raw=True)  # no deserialisation: just arrivals
        seen = 0
        while not s.stop.requested:
            s.spin_until(timeout=1.0)
            if last[1] > seen and periods:
                print(rate_line(periods), flush=True)
            elif seen and last[1] == seen:
                print("no new messages", flush=True)
            seen = last[1]
    return 0


def _safe(func):
    """`func`, quiet when stdout is closed early (``| head``)."""
    def run(args: argparse.Namespace) -> int:
        try:
            return func(args)
        except BrokenPipeError:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
    return run


def register(cli) -> None:
    p = cli.command("topic", "list", help="List the topics of the ROS graph (ros2 topic list).",
                    func=_safe(_list))
    p.add_argument("-t", "--show-types", action="store_true", help="with their message types")
    p.add_argument("-a", "--include-hidden-topics", action="store_true")
    p.add_argument("--spin-time", type=float, default=2.0, help="seconds of discovery (2.0)")
    p = cli.command("topic", "echo", help="Print a topic's messages as YAML (ros2 topic echo).",
                    func=_safe(_echo))
    p.add_argument("topic")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--count", type=int, default=0, help="exit after N messages (0: Ctrl-C)")
    p.add_argument("--full-length", action="store_true",
                   help=f"do not cut sequences and strings at {TRUNCATE} items")
    p.add_argument("--timeout", type=float, default=5.0,
                   help="seconds to wait for the topic to appear (5.0)")
    p = cli.command("topic", "hz", help="A topic's rate in wall time (ros2 topic hz).",
                    func=_safe(_hz))
    p.add_argument("topic")
    p.add_argument("--window", type=int, default=10000, help="periods averaged (10000)")
    p.add_argument("--timeout", type=float, default=5.0,
                   help="seconds to wait for the topic to appear (5.0)")
