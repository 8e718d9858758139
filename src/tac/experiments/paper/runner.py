"""run_paper: compute the selected sections, store each result, rebuild the README."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .config import PaperConfig
from .context import load_inputs
from .report import json_default, now, section, write_readme


def run_paper(cfg: PaperConfig) -> Path:
    """Run the selected sections, store their results and rebuild the README; returns its path."""
    sections = cfg.section_list()
    ctx = load_inputs(cfg)
    for s in sections:
        mod = section(s)
        if getattr(mod, "DERIVED", False):  # computed by write_readme from the others
            continue
        t0 = time.time()
        if cfg.progress:
            print(f"[paper] section {s}: {mod.TITLE}", flush=True)
        res = mod.run(ctx)
        res.update(command=cfg.command(s), created=now(), wall_s=time.time() - t0)
        (ctx.out / "results" / f"{s}.json").write_text(
            json.dumps(res, indent=1, default=json_default))
    return write_readme(ctx)
