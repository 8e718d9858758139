"""The `tac` command stays light: tac.cli.COMMANDS says which modules register each word, and
`tac WORD` imports only those; `tac --help` and the everyday tools import none of torch, scipy,
ANDES (and `--help` not even numpy or rclpy). Timings are `tac bench startup`'s, not asserted."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

from tac import cli

HEAVY = ("torch", "scipy", "andes", "sympy", "matplotlib", "pandas")


class Recorder:
    """A stand-in for CommandLine that notes the words a module registers."""

    def __init__(self) -> None:
        self.real = cli.CommandLine()
        self.words: set[str] = set()

    def command(self, *path, help, func):  # noqa: A002 - CommandLine's signature
        self.words.add(path[0])
        return self.real.command(*path, help=help, func=func)


def test_the_table_names_exactly_the_modules_that_register_each_word():
    modules = sorted({m for _, mods in cli.COMMANDS.values() for m in mods})
    registers: dict[str, set[str]] = {}
    for name in modules:
        rec = Recorder()
        importlib.import_module(name).register(rec)
        assert rec.words, f"{name} registers no command"
        for word in rec.words:
            registers.setdefault(word, set()).add(name)
    assert registers == {w: set(mods) for w, (_, mods) in cli.COMMANDS.items()}


def test_a_word_missing_from_the_table_is_refused_by_name():
    with pytest.raises(ValueError, match="'frobnicate' is not in tac.cli.COMMANDS"):
        cli.CommandLine().command("frobnicate", help="x", func=lambda a: 0)


def _imported_after(argv: list[str]) -> set[str]:
    """The top-level packages imported by `tac ARGV` in a fresh interpreter."""
    code = ("import sys, json\nfrom tac import cli\n"
            "try:\n    cli.main(json.loads(sys.argv[1]))\nexcept SystemExit:\n    pass\n"
            "sys.stdout.flush()\nprint('MODULES', json.dumps(sorted({m.split('.')[0] "
            "for m in sys.modules})))")
    r = subprocess.run([sys.executable, "-c", code, json.dumps(argv)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    line = [x for x in r.stdout.splitlines() if x.startswith("MODULES ")][-1]
    return set(json.loads(line.split(" ", 1)[1]))


def test_tac_help_imports_nothing_heavy():
    mods = _imported_after(["--help"])
    assert not mods & {*HEAVY, "numpy", "rclpy", "tac_ros", "tac_tools"}, sorted(mods)


@pytest.mark.parametrize("argv", [["topic", "list", "--help"], ["topic", "echo", "--help"],
                                  ["topic", "hz", "--help"], ["fault", "inject", "--help"],
                                  ["keys", "init", "--help"], ["launch", "--help"],
                                  ["bag", "record", "--help"]])
def test_the_everyday_tools_import_no_torch_scipy_or_andes(argv):
    mods = _imported_after(argv)
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))


def test_every_word_listed_in_help_whatever_was_asked(capsys):
    with pytest.raises(SystemExit):
        cli.main(["topic", "--help"])
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for word in cli.COMMANDS:
        assert word in out
