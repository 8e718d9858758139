"""`tac report plant` and `tac grid check`."""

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


def register(cli) -> None:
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
