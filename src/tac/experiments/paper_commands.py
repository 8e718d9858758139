"""`tac experiment paper`: the paper's experiments and figures (tac.experiments.paper)."""

from __future__ import annotations

import argparse


def _paper(args: argparse.Namespace) -> int:
    from tac.experiments.paper.config import PaperConfig
    from tac.experiments.paper.runner import run_paper

    out = args.out or f"reports/paper/{args.case}"
    cfg = PaperConfig(
        case=args.case, data=args.data, model=args.model, out=out, sections=args.sections,
        mbc=not args.no_mbc, mbc_ocs=args.mbc_ocs, mbc_linearisation=args.mbc_linearisation,
        faults_a=args.faults_a, cases_b=args.cases_b,
        gen_faults=args.gen_faults, gen_ocs=args.gen_ocs, gen_train_faults=args.gen_train_faults,
        lc_epochs=args.lc_epochs, lc_counts=args.lc_counts, lc_test_ocs=args.lc_test_ocs,
        lc_data=args.lc_data,
        delays=args.delays, delay_ocs=args.delay_ocs, delay_faults=args.delay_faults,
        delay_model=args.delay_model,
        n_decide=args.n_decide, seed=args.seed,
        heldout_model=args.heldout_model, compare=args.compare, progress=not args.quiet,
    )
    path = run_paper(cfg)
    print(f"report: {path}")
    return 0


def register(cli) -> None:
    from tac.experiments.paper.config import DELAYS, SECTIONS

    p = cli.command("experiment", "paper", func=_paper,
                    help="the paper's experiments on a dataset + model: README.md and PNGs")
    p.add_argument("--case", required=True, help="case name or file (e.g. kundur, wecc179)")
    p.add_argument("--data", required=True, help="dataset folder (tac data generate)")
    p.add_argument("--model", required=True, help="trained model folder")
    p.add_argument("--out", default=None, help="report folder (default reports/paper/<case>)")
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help="comma list of sections to (re)compute: a TA per scheme, b case studies, "
                        "c unseen faults, d learning curve, e delays, f decision time, "
                        "g differences, h DC designs side by side, i interaction strength (gain "
                        "sweep of independently tuned DCs) (default all)")
    p.add_argument("--no-mbc", action="store_true", help="skip the model-based baseline (slow)")
    p.add_argument("--mbc-ocs", default="all",
                   help="OCs whose events get an MBC pick: base | all | OC1,OC2 (default all)")
    p.add_argument("--mbc-linearisation", choices=("batch", "andes"), default="batch",
                   help="MBC's A(q) and x0 from the batch engine (autograd Jacobian, its own "
                        "fault run: every event) or from ANDES (EIG, TDS; default batch)")
    p.add_argument("--heldout-model", default="",
                   help="section h: a model trained without some OCs, scored on them (default "
                        "models/wecc179/eval/ocs-OC6-OC10/structured-ens5 on wecc179)")
    p.add_argument("--compare", default="",
                   help="sections h, i: other paper reports (other DC designs) to put beside "
                        "this one, comma separated")
    p.add_argument("--faults-a", default="",
                   help="the headline faults of section a (default 157,69 on wecc179)")
    p.add_argument("--cases-b", default="",
                   help="case studies as OC:bus,... (default OC2:107,OC10:154,OC6:85 on wecc179)")
    p.add_argument("--gen-faults", default="",
                   help="unseen fault buses (default the case's generalisation_fault_buses)")
    p.add_argument("--gen-ocs", default="base", help="OCs for section c: base | all | list")
    p.add_argument("--gen-train-faults", default="",
                   help="also train a model on these faults only (paper: 13,7; default that on "
                        "wecc179; 'none' to skip)")
    p.add_argument("--lc-epochs", type=int, default=60,
                   help="epochs of the small models of sections c and d (default 60)")
    p.add_argument("--lc-counts", default="", help="training-OC counts (default 2,4,...,all)")
    p.add_argument("--lc-test-ocs", default="",
                   help="held-out OCs of section d: names, or a count of seeded picks (default a "
                        "seeded quarter)")
    p.add_argument("--lc-data", default="",
                   help="section d's data set (default --data), e.g. sampled OCs from "
                        "`tac data generate --random-ocs N` on the same plant")
    p.add_argument("--delays", default=",".join(f"{d:g}" for d in DELAYS),
                   help="delays after fault clearing, s (default 0.149,0.5,1,2)")
    p.add_argument("--delay-ocs", default="base", help="OCs for section e: base | all | list")
    p.add_argument("--delay-faults", default="",
                   help="fault buses for section e, comma separated (default every fault)")
    p.add_argument("--delay-model", default="",
                   help="section e: a delay-aware model (tac train on data sets of several "
                        "--t-switch), decided with each delay beside delay-blind DIC "
                        "(default per case: models/<case>/delay-aware if present; none = without)")
    p.add_argument("--n-decide", type=int, default=1000, help="decisions timed in section f")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
