"""`tac experiment ...` commands of the ROS-free core (discovered by tac.cli)."""

from __future__ import annotations


def register(cli) -> None:
    from tac.experiments import features, paper_commands

    paper_commands.register(cli)
    features.register(cli)
