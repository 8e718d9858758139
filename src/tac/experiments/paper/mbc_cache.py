"""MBC's pick per event (tac.mbc.evaluate.compare_with_dataset), cached in results/mbc_cache.json
(per case hash, data set and linearisation)."""

from __future__ import annotations

import json
from pathlib import Path

from tac.errors import TacError

from .context import Context


def cache_path(ctx: Context) -> Path:
    return ctx.out / "results" / "mbc_cache.json"


def ensure_mbc(ctx: Context, keys: list[tuple[str, int]]) -> None:
    """Fill ctx.mbc_rows for these (OC, fault) events, from the cache or by running tac.mbc."""
    if not ctx.cfg.mbc:
        return
    from tac.mbc.evaluate import compare_with_dataset

    path = cache_path(ctx)
    if not ctx.mbc_rows and path.is_file():
        c = json.loads(path.read_text())
        if (c.get("case_hash") == ctx.case.hash and c.get("data") == str(ctx.cfg.data)
                and c.get("linearisation", "andes") == ctx.cfg.mbc_linearisation):
            ctx.mbc_rows.update(c["rows"])
    todo: dict[str, list[int]] = {}
    for oc, bus in keys:
        if ctx.event(oc, bus).event_id not in ctx.mbc_rows:
            todo.setdefault(oc, []).append(bus)
    for oc, buses in todo.items():  # one OC at a time (its linearisations are shared), cached
        try:
            rows = compare_with_dataset(ctx.cfg.data, ocs=[oc], faults=buses, statuses=False,
                                        progress=ctx.cfg.progress,
                                        linearisation=ctx.cfg.mbc_linearisation)
        except TacError as exc:  # the OC's linearisation itself failed
            rows = [{"oc": oc, "fault_bus": b, "failed": str(exc)} for b in buses]
        for r in rows:
            key = ctx.event(oc, r["fault_bus"]).event_id
            if "failed" in r:
                print(f"MBC: {oc} fault {r['fault_bus']}: no pick ({r['failed']})", flush=True)
                r = {"failed": r["failed"]}
            ctx.mbc_rows[key] = r
        path.write_text(json.dumps({"case_hash": ctx.case.hash, "data": str(ctx.cfg.data),
                                    "linearisation": ctx.cfg.mbc_linearisation,
                                    "rows": ctx.mbc_rows}, indent=1))
