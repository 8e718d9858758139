"""The `tac` command: discovery of command modules, help everywhere, clean errors."""

from __future__ import annotations

import pytest

from tac import cli


def test_help_lists_core_commands(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for name in ("run", "nodes"):
        assert name in out


def test_every_command_has_help(capsys):
    parser = cli.build().parser
    actions = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    names = list(actions[0].choices)
    assert names
    for name in names:
        with pytest.raises(SystemExit) as exit_:
            cli.main([name, "--help"])
        assert exit_.value.code == 0, name


def test_unknown_command_fails():
    with pytest.raises(SystemExit) as exit_:
        cli.main(["no-such-command"])
    assert exit_.value.code == 2
