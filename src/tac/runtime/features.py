"""The surrogate's feature names <-> what the online side must measure."""

from __future__ import annotations

import re

from tac.errors import ArtifactError

_FLOW = re.compile(r"^p_tl\[(.+)\]$")
_DW = re.compile(r"^dw_sg\[(\d+)\]$")


def parse_feature_names(names: list[str]) -> tuple[list[str], list[int]]:
    """["p_tl[6-7]", ..., "dw_sg[10]", ...] -> (tie_lines, gen_buses), order kept."""
    tie, gens = [], []
    for n in names:
        if m := _FLOW.match(n):
            if gens:
                raise ArtifactError(f"feature {n!r} after the dw_sg features: y0 = [p_tl, dw_sg]")
            tie.append(m.group(1))
        elif m := _DW.match(n):
            gens.append(int(m.group(1)))
        else:
            raise ArtifactError(f"unknown feature name {n!r} (expected p_tl[<line>] or dw_sg[<bus>])")
    return tie, gens
