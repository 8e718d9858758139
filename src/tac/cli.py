"""The `tac` command.

Subcommands are contributed by modules named ``commands`` in the subpackages of ``tac`` and
``tac_ros`` (for instance ``tac.data.commands``). Each such module defines
``register(cli: CommandLine) -> None`` and adds its commands with :meth:`CommandLine.command`,
so a feature brings its command with it and this file never needs editing.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import pkgutil
import sys
from collections.abc import Callable, Sequence

from tac.errors import TacError

COMMAND_PACKAGES = ("tac", "tac_ros")


class CommandLine:
    """Builds the argparse tree; groups (``tac bench ...``) are created on first use."""

    def __init__(self) -> None:
        self.parser = argparse.ArgumentParser(
            prog="tac",
            description="Total-Action Coordination of damping controllers (TAC).",
        )
        self._top = self.parser.add_subparsers(dest="command", metavar="COMMAND")
        self._groups: dict[str, argparse._SubParsersAction] = {}

    def command(
        self, *path: str, help: str, func: Callable[[argparse.Namespace], int | None]
    ) -> argparse.ArgumentParser:
        """Add ``tac <path...>`` (one or two words) running ``func(args)``; returns its parser."""
        if len(path) == 1:
            parser = self._top.add_parser(path[0], help=help, description=help)
        elif len(path) == 2:
            group, name = path
            if group not in self._groups:
                gp = self._top.add_parser(group, help=f"{group} commands")
                self._groups[group] = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND")
                gp.set_defaults(func=lambda a, gp=gp: gp.print_help() or 2)
            parser = self._groups[group].add_parser(name, help=help, description=help)
        else:
            raise ValueError(f"command path must have one or two words, got {path!r}")
        parser.set_defaults(func=func)
        return parser


def _command_modules() -> list[str]:
    names = []
    for pkg_name in COMMAND_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        if importlib.util.find_spec(f"{pkg_name}.commands"):
            names.append(f"{pkg_name}.commands")
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.ispkg and importlib.util.find_spec(f"{pkg_name}.{info.name}.commands"):
                names.append(f"{pkg_name}.{info.name}.commands")
    return sorted(names)


def build() -> CommandLine:
    cli = CommandLine()
    for name in _command_modules():
        importlib.import_module(name).register(cli)
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    cli = build()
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
