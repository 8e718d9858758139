"""`tac report plant`, `tac grid check`, `tac validate engines`."""

from __future__ import annotations

import argparse


def _report_plant(args: argparse.Namespace) -> int:
    from tac.grid import load_case
    from tac.grid.report import write_report

    case = load_case(args.case)
    fixed = None if args.fixed is None else [d for d in args.fixed.split(",") if d]
    path = write_report(case, args.out, data=args.data, fixed=fixed, oc_table=not args.no_oc_table,
                        n_bench=args.bench)
    print(f"wrote {path}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from tac.grid import load_case, make_engine

    case = load_case(args.case)
    ocs = case.operating_conditions() if args.oc == "all" else [case.oc(args.oc)]
    for oc in ocs:
        r = make_engine("andes", case, oc).oc_report()
        print(f"{case.case_id} {oc.name}: " + ", ".join(f"{k}={v:.3f}" for k, v in r.items()))
    return 0


def _ints(s: str | None) -> list[int] | None:
    return None if s in (None, "", "all") else [int(x) for x in s.split(",") if x]


def _validate(args: argparse.Namespace) -> int:
    from tac.grid.batch.against_andes import validate

    ocs = None if args.oc in (None, "") else args.oc.split(",")
    out = args.out or f"reports/engines/{args.case}"
    cmd = " ".join(["tac validate engines", f"--case {args.case}"]
                   + [f"--{k.replace('_', '-')} {getattr(args, k)}"
                      for k in ("oc", "faults", "combos", "t_end", "reference")
                      if getattr(args, k) not in (None, "")] + [f"--out {out}"])
    checks = validate(args.case, ocs, _ints(args.faults), out, t_end=args.t_end,
                      n_combos=args.combos, reference=args.reference, command=cmd)
    bad = [c for c in checks if not c.passed]
    print(f"validate engines: {len(checks) - len(bad)}/{len(checks)} events pass")
    return 1 if bad else 0


def register(cli) -> None:
    v = cli.command("validate", "engines", help="batch engine vs ANDES: TA error per combination, "
                    "Spearman per event, speed RMSE; writes a Markdown report + PNG", func=_validate)
    v.add_argument("--case", required=True)
    v.add_argument("--oc", default=None, help="OC names, comma separated (default: the base OC)")
    v.add_argument("--faults", default=None, help="fault buses, comma separated (default: all)")
    v.add_argument("--combos", type=int, default=None,
                   help="check N combinations (all-off, all-on and N-2 random; default: all)")
    v.add_argument("--t-end", type=float, default=None)
    v.add_argument("--reference", default=None,
                   help="ANDES dataset folder: take the ANDES TA from it instead of simulating")
    v.add_argument("--out", default=None, help="report folder (default reports/engines/<case>)")
    p = cli.command("report", "plant", help="plant report: modes, OCs, TA table, E(t) plots",
                    func=_report_plant)
    p.add_argument("--case", required=True)
    p.add_argument("--out", default="reports/plant")
    p.add_argument("--data", default=None, help="dataset folder for the TA table (and E(t) traces)")
    p.add_argument("--fixed", default=None, help="fixed DC set, comma separated "
                   "(default: the DCs at the paper's buses 63, 79, 107, 140)")
    p.add_argument("--bench", type=int, default=2, help="full-horizon runs timed (0: none)")
    p.add_argument("--no-oc-table", action="store_true")
    q = cli.command("grid", "check", help="build the plant at one or all OCs and report feasibility",
                    func=_check)
    q.add_argument("--case", required=True)
    q.add_argument("--oc", default="all")
