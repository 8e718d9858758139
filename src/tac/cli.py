"""The `tac` command.

Each top-level word (``tac train``, ``tac bench ...``) belongs to the modules that
:data:`COMMANDS` names. Each such module defines ``register(cli: CommandLine) -> None`` and adds
its commands with :meth:`CommandLine.command`, next to the code they run.

:data:`COMMANDS` is the one place where the CLI stays light: ``tac WORD ...`` imports only
WORD's modules, so torch, scipy, ANDES or rclpy come only with a command that needs them, and
``tac --help`` imports none of them (``tac bench startup`` times it;
tests/unit/test_cli_startup.py checks the table against what the modules register).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

from tac.errors import TacError

#: word -> (the line ``tac --help`` shows, the modules that register the word's commands)
COMMANDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "bag": ("record, play and reindex bags", ("tac_tools.bag_cli",)),
    "bench": ("benchmarks that print figures", (
        "tac.c37.bench", "tac.coordinate.commands", "tac.data.commands", "tac.repair.commands",
        "tac.runtime.commands", "tac_tools.bench_graph", "tac_tools.bench_startup",
        "tac_tools.view.bench")),
    "data": ("make and inspect data sets (Algorithm 1)", ("tac.data.commands",)),
    "demo": ("the main job: the graph in closed loop on one fault", ("tac_tools.demo",)),
    "design": ("design the damping controllers", ("tac.design.commands",)),
    "evaluate": ("evaluate a TA model on held-out events", ("tac.learn.commands",)),
    "experiment": ("scripted experiments: paper, delay, faults", (
        "tac.experiments.paper_commands", "tac_tools.experiment_delay",
        "tac_tools.experiment_faults")),
    "fault": ("inject a fault into a running plant", ("tac_tools.fault_cli",)),
    "grid": ("check a case's grid", ("tac.grid.commands",)),
    "keys": ("signing keys of the graph", ("tac.runtime.commands",)),
    "launch": ("start a graph of TAC nodes", ("tac_tools.launch_cli",)),
    "mbc": ("the model-based baseline", ("tac.mbc.commands",)),
    "nodes": ("list the packages and their executables", ("tac_tools.commands",)),
    "param": ("get and set a running node's parameters", ("tac_tools.param_cli",)),
    "report": ("reports on the plant", ("tac.grid.commands",)),
    "run": ("run a package's executable, as `ros2 run` does", ("tac_tools.commands",)),
    "topic": ("list, echo and time topics", ("tac_tools.topic_cli",)),
    "train": ("train a Total-Action model (CV over a grid)", ("tac.learn.commands",)),
    "validate": ("validate the engines, the features, decisions under PMU impairments and MBC's "
                 "linearisation", (
        "tac.experiments.feature_fidelity", "tac.experiments.impairments", "tac.grid.commands",
        "tac.mbc.crosscheck")),
    "view": ("live view of the running graph (Foxglove)", ("tac_tools.view.cli",)),
}


class CommandLine:
    """Builds the argparse tree; groups (``tac bench ...``) are created on first use."""

    def __init__(self) -> None:
        self.parser = argparse.ArgumentParser(
            prog="tac",
            description="Total-Action Coordination of damping controllers (TAC).",
        )
        self._top = self.parser.add_subparsers(dest="command", metavar="COMMAND")
        self._groups: dict[str, argparse._SubParsersAction] = {}
        self.registered: set[str] = set()  #: the top-level words registered so far

    def command(
        self, *path: str, help: str, func: Callable[[argparse.Namespace], int | None]
    ) -> argparse.ArgumentParser:
        """Add ``tac <path...>`` (one or two words) running ``func(args)``; returns its parser."""
        if path and path[0] not in COMMANDS:
            raise ValueError(f"command word {path[0]!r} is not in tac.cli.COMMANDS")
        self.registered.add(path[0])
        summary = COMMANDS[path[0]][0]
        if len(path) == 1:
            parser = self._top.add_parser(path[0], help=summary, description=help)
        elif len(path) == 2:
            group, name = path
            if group not in self._groups:
                gp = self._top.add_parser(group, help=summary, description=summary)
                self._groups[group] = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND")
                gp.set_defaults(func=lambda a, gp=gp: gp.print_help() or 2)
            parser = self._groups[group].add_parser(name, help=help, description=help)
        else:
            raise ValueError(f"command path must have one or two words, got {path!r}")
        parser.set_defaults(func=func)
        return parser

    def list_only(self, word: str, summary: str) -> None:
        """Show ``word`` in ``tac --help`` without registering its commands (not asked for)."""
        self._top.add_parser(word, help=summary, add_help=False)


def _word(argv: Sequence[str]) -> str | None:
    """The top-level word of ``argv`` (there are no options before it but ``-h``)."""
    return argv[0] if argv and not argv[0].startswith("-") else None


def build(words: Sequence[str] | None = None) -> CommandLine:
    """The parser with the commands of ``words`` (default: all) registered and the other words
    listed, so ``tac --help`` shows them all."""
    cli = CommandLine()
    chosen = COMMANDS if words is None else [w for w in words if w in COMMANDS]
    modules = sorted({m for w in chosen for m in COMMANDS[w][1]})
    for name in modules:
        importlib.import_module(name).register(cli)
    for word, (summary, _) in COMMANDS.items():
        if word not in cli.registered:
            cli.list_only(word, summary)
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    word = _word(argv)
    cli = build([word] if word else [])
    args, extra = cli.parser.parse_known_args(argv)
    if not getattr(args, "func", None):
        cli.parser.print_help()
        return 2
    if extra and not getattr(args, "accepts_extra", False):
        cli.parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    try:
        rc = args.func(args)
    except TacError as exc:
        print(f"tac: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
