"""`tac bench supervisor` runs and ends with the machine-readable line."""

from __future__ import annotations

import importlib.util
import re

from tac import cli
from tac.repair import commands


def test_bench_supervisor_command(capsys):
    # `tac` discovers tac.<subpackage>.commands modules (not listed here: importing every
    # package's commands is slow)
    assert importlib.util.find_spec("tac.repair.commands") is not None
    c = cli.CommandLine()
    commands.register(c)
    args = c.parser.parse_args(
        [
            "bench",
            "supervisor",
            "--pmus",
            "4",
            "--fps",
            "30",
            "--seconds",
            "3",
            "--method",
            "statistical",
        ]
    )
    assert args.func(args) == 0
    out = capsys.readouterr().out.strip().splitlines()
    m = re.fullmatch(r"supervisor pmus=4 fps=30 cpu_share=([0-9.]+)", out[-1])
    assert m and 0.0 < float(m.group(1)) < 1.0
    assert any(line.startswith("statistical") for line in out)
