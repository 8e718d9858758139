"""`tac mbc decide|superset|pick|check|compare`: the model-based coordination baseline."""

from __future__ import annotations

import argparse
import json


def _ints(s: str | None) -> list[int] | None:
    from tac.errors import ConfigError

    if not s:
        return None
    try:
        return [int(x) for x in s.split(",") if x]
    except ValueError as exc:
        raise ConfigError(f"{s!r}: expected comma-separated bus numbers") from exc


def _strs(s: str | None) -> list[str] | None:
    return [x for x in s.split(",") if x] if s else None


def _horizon(s: str):
    from tac.errors import ConfigError

    if s in ("case", "inf"):
        return None if s == "inf" else "case"
    try:
        return float(s)
    except ValueError as exc:
        raise ConfigError(f"--horizon {s!r}: 'case', 'inf' or seconds") from exc


def _mbc_kw(args) -> dict:
    return {"t0": args.t0, "horizon": _horizon(args.horizon), "h": args.h, "tas": args.tas,
            "cache_dir": args.cache, "linearisation": args.linearisation}


def _decide(args: argparse.Namespace) -> int:
    from tac.mbc.decide import ModelBasedCoordinator

    mbc = ModelBasedCoordinator(args.case, args.oc, **_mbc_kw(args))
    q0 = None
    if args.q0 is not None:
        from tac.errors import ConfigError

        try:
            q0 = [float(x) for x in args.q0.split(",")]
        except ValueError as exc:
            raise ConfigError(f"--q0 {args.q0!r}: expected comma-separated numbers") from exc
    d = mbc.decide(args.fault_bus, q0=q0, statuses=not args.no_statuses)
    if args.json:
        print(json.dumps(d.to_dict(), indent=1))
        return 0
    hz = "inf" if d.horizon is None else f"{d.horizon:.2f} s"
    print(f"MBC {d.case_id} {d.oc} fault bus {d.fault_bus}: t0 = {d.t0:.3f} s, horizon {hz}")
    print("TAS dS/dq at q0=" + str(d.q0.astype(float).tolist()) + ": "
          + ", ".join(f"{dc} {v:+.4g}" for dc, v in zip(d.dc_ids, d.tas, strict=True)))
    on = [dc for dc, v in zip(d.dc_ids, d.q, strict=True) if v]
    print(f"chosen combination: q = {d.q.tolist()} (code {d.code}; on: {on or 'none'}), "
          f"eq.3 S = {d.S_q:.5g} (q0: {d.S_q0:.5g})")
    if d.S_status is not None:
        from tac.combos import all_combos

        print("eq.3 S per status:")
        for k, (c, s) in enumerate(zip(all_combos(len(d.dc_ids)), d.S_status, strict=True)):
            mark = " <- chosen" if k == d.code else ""
            mark += " <- eq.3 argmin" if k == int(d.S_status.argmin()) else ""
            print(f"  {k:4d} {''.join(map(str, c))}  {s:.5g}{mark}")
    print(f"({d.info['n_eig']} linearisations, {d.info['wall_s']:.2f} s)")
    return 0


def _superset(args: argparse.Namespace) -> int:
    from tac.mbc.superset import build_superset

    sup = build_superset(args.case, args.out, ocs=_strs(args.ocs), faults=_ints(args.faults),
                         statuses=args.statuses, progress=True, **_mbc_kw(args))
    print(f"wrote {args.out}: {len(sup.entries)} scenarios, {len(sup.meta['failed'])} failed, "
          f"{sup.meta['wall_s']:.1f} s")
    for e in sup.entries:
        print(f"  {e['oc']:5s} f{e['fault_bus']:<4d} q={''.join(map(str, e['q']))}  "
              + " ".join(f"{v:+.3g}" for v in e["tas"]))
    return 0


def _pick(args: argparse.Namespace) -> int:
    from tac.grid.case import load_case
    from tac.grid.factory import make_engine
    from tac.mbc.initial import initial_condition
    from tac.mbc.superset import Superset

    case = load_case(args.case)
    sup = Superset.load(args.superset, case)
    ic = initial_condition(make_engine("andes", case, args.oc), case, args.fault_bus)
    e, dist = sup.nearest(ic.y01, ic.y02)
    print(f"measured event {args.oc} f{args.fault_bus}: nearest scenario {e['oc']} "
          f"f{e['fault_bus']} (distance {dist:.3f}) -> q = {e['q']} (code {e['code']})")
    return 0


def _check(args: argparse.Namespace) -> int:
    from tac.mbc.evaluate import linear_check

    r = linear_check(args.case, args.oc, args.fault_bus, args.xf, args.t_clear)
    print(f"eq.3 vs simulated S, {args.case} {args.oc} fault bus {args.fault_bus} xf={args.xf} "
          f"cleared at {args.t_clear} s (combination applied at clearing):")
    for c, a, b, e in zip(r["combos"], r["S_eq3"], r["S_sim"], r["rel_err"], strict=True):
        print(f"  {''.join(map(str, c))}  eq3 {a:.5g}  sim {b:.5g}  rel err {100 * e:+.2f} %")
    print(f"max |rel err| = {100 * r['max_abs_rel_err']:.2f} %")
    return 0


def _compare(args: argparse.Namespace) -> int:
    import numpy as np

    from tac.mbc.evaluate import compare_with_dataset

    rows = compare_with_dataset(args.data, ocs=_strs(args.ocs), faults=_ints(args.faults),
                                statuses=not args.no_statuses, linearisation=args.linearisation)
    print(f"{'event':12s} {'S none':>9s} {'S best':>9s} {'S MBC':>9s} best MBC eq3min "
          "regret% red.MBC% red.best% spearman")
    for r in rows:
        print(f"{r['oc']:>5s} f{r['fault_bus']:<5d} {r['S_none']:9.4g} {r['S_best']:9.4g} "
              f"{r['S_mbc']:9.4g} {r['best']:4d} {r['mbc']:3d} {r.get('eq3_argmin', -1):6d} "
              f"{r['regret_pct']:7.1f} {r['reduction_pct']:8.1f} {r['best_reduction_pct']:9.1f} "
              f"{r.get('spearman', float('nan')):8.2f}")
    reg = np.array([r["regret_pct"] for r in rows])
    print(f"{len(rows)} events: MBC picks the best in {int(np.sum(reg < 1e-9))}, "
          f"mean regret {reg.mean():.1f} %, median {np.median(reg):.1f} %")
    if args.out:
        from pathlib import Path

        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(rows, indent=1))
        print(f"wrote {args.out}")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--t0", choices=("clear", "switch"), default="clear",
                   help="x0 at fault clearing (paper) or at the case's t_switch (data protocol)")
    p.add_argument("--horizon", default="case",
                   help="'case' (to t_end, as the simulated S), 'inf' (S_inf) or seconds")
    p.add_argument("--h", type=float, default=0.02, help="finite-difference step of the TAS")
    p.add_argument("--tas", choices=("relaxed", "discrete"), default="relaxed",
                   help="dS/dq at relaxed q (paper) or the status-to-status difference")
    p.add_argument("--cache", default=None, help="folder caching A(q) as .npz")
    _linearisation(p)


def _linearisation(p: argparse.ArgumentParser) -> None:
    p.add_argument("--linearisation", choices=("andes", "batch"), default="andes",
                   help="A(q) and x0 from ANDES (EIG, TDS) or the batch engine (autograd "
                        "Jacobian, its own fault run)")


def register(cli) -> None:
    p = cli.command("mbc", "decide", func=_decide,
                    help="MBC decision for one event: TAS, switching law, eq.3 S per status")
    p.add_argument("--case", required=True)
    p.add_argument("--oc", default=None, help="operating condition (default: the case's base)")
    p.add_argument("--fault-bus", type=int, required=True)
    p.add_argument("--q0", default=None, help="status the TAS are taken at (default all off)")
    p.add_argument("--no-statuses", action="store_true", help="skip eq.3 S of every combination")
    p.add_argument("--json", action="store_true")
    _common(p)
    s = cli.command("mbc", "superset", func=_superset,
                    help="offline superset: MBC decisions for every OC x fault")
    s.add_argument("--case", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--ocs", default=None, help="comma-separated OC names (default all)")
    s.add_argument("--faults", default=None, help="comma-separated fault buses (default all)")
    s.add_argument("--statuses", action="store_true", help="also eq.3 S of every combination")
    _common(s)
    k = cli.command("mbc", "pick", func=_pick,
                    help="online pick: simulate an event, nearest superset scenario from y01, y02")
    k.add_argument("--case", required=True)
    k.add_argument("--superset", required=True)
    k.add_argument("--oc", default=None)
    k.add_argument("--fault-bus", type=int, required=True)
    c = cli.command("mbc", "check", func=_check,
                    help="eq.3 vs simulated Total Action for one (small) fault")
    c.add_argument("--case", default="kundur")
    c.add_argument("--oc", default=None)
    c.add_argument("--fault-bus", type=int, default=8)
    c.add_argument("--xf", type=float, default=0.3, help="fault reactance, pu")
    c.add_argument("--t-clear", type=float, default=2.05)
    m = cli.command("mbc", "compare", func=_compare,
                    help="MBC's pick vs the simulated best on every event of a data set")
    m.add_argument("--data", required=True)
    m.add_argument("--ocs", default=None)
    m.add_argument("--faults", default=None)
    m.add_argument("--no-statuses", action="store_true")
    m.add_argument("--out", default=None, help="JSON file for the rows")
    _linearisation(m)
