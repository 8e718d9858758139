"""The README: rebuilt from every results/<section>.json present (derived sections recomputed)."""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path
from types import ModuleType

import numpy as np

from .config import SECTION_MODULES, SECTIONS
from .context import Context


def section(key: str) -> ModuleType:
    """The module of section `key` (config.SECTION_MODULES)."""
    return importlib.import_module(f"{__package__}.{SECTION_MODULES[key]}")


def now() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S")


def json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def info(ctx: Context) -> dict:
    """What the sections' text needs of the case, dataset and model."""
    m = ctx.model
    return {"case": ctx.case.case_id, "case_name": ctx.case.name, "case_hash": ctx.case.hash, "data": str(ctx.cfg.data),
            "model": str(ctx.cfg.model), "model_id": m.model_id, "engine": ctx.ds.meta.engine,
            "n_events": len(ctx.events), "n_combos": 2**ctx.n_c, "t_end": ctx.ds.meta.t_end,
            "t_switch": ctx.ds.meta.t_switch, "fixed_set": list(ctx.case.spec.fixed_set),
            "dc_ids": list(ctx.case.dc_ids), "model_structure": m.net.structure(),
            "model_params": int(sum(p.numel() for p in m.net.parameters())),
            "model_split": m.info.get("split", "?"), "model_config": m.info.get("config"),
            "andes_case": ctx.case.spec.andes_case}


def _header(ctx: Context, inf: dict) -> list[str]:
    return [f"# The paper's experiments on {inf['case']}", "",
            "Reproduction of the experiments of Zelaya-Arrazabal et al., *Coordination of Damping "
            "Controllers: A Novel Data-Informed Approach for Adaptability*, on our system, with "
            "the paper's numbers beside ours (theirs: PowerFactory, wNAPS; see docs/PAPER.md).", "",
            f"- case `{inf.get('case_name', inf['case'])}` (hash {inf['case_hash'][:12]}), DCs "
            f"{inf['dc_ids']}, fixed "
            f"set {inf['fixed_set']}", f"- dataset `{inf['data']}`: {inf['n_events']} events x "
            f"{inf['n_combos']} combinations, engine {inf['engine']}, t_a = {inf['t_switch']} s, "
            f"t_e = {inf['t_end']} s",
            f"- model `{inf['model']}` ({inf['model_id']}, {inf['model_params']} parameters, "
            f"trained with split `{inf['model_split']}`)",
            f"- everything: `{ctx.cfg.command(','.join(SECTIONS))}`", ""]


def _section(ctx: Context, key: str, r: dict, inf: dict) -> list[str]:
    mod = section(key)
    L = [f"## {key}. {mod.TITLE}", "",
         f"Regenerate: `{r.get('command', ctx.cfg.command(key))}` ({r.get('created', '')}"
         + (f", {r['wall_s']:.0f} s" if "wall_s" in r else "") + ")", ""]
    L += mod.render(r, inf)
    for fig in r.get("figures", []):
        if f"({fig})" not in "\n".join(L):
            L += ["", f"![{key}]({fig})"]
    return L + [""]


def write_readme(ctx: Context) -> Path:
    """Rebuild <out>/README.md from the stored results; derived sections are recomputed (and
    stored) when selected or already present."""
    results = {}
    for s in SECTIONS:
        p = ctx.out / "results" / f"{s}.json"
        if p.is_file():
            results[s] = json.loads(p.read_text())
    inf = info(ctx)
    for s in SECTIONS:
        if getattr(section(s), "DERIVED", False) and (s in results or s in ctx.cfg.section_list()):
            others = {k: v for k, v in results.items() if k != s}
            results[s] = {**section(s).run(others, inf), "command": ctx.cfg.command(s),
                          "created": now()}
            (ctx.out / "results" / f"{s}.json").write_text(json.dumps(results[s], indent=1))
    L = _header(ctx, inf)
    for s in SECTIONS:
        if s in results:
            L += _section(ctx, s, results[s], inf)
    path = ctx.out / "README.md"
    path.write_text("\n".join(L))
    return path
