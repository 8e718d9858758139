"""`tac design dcs`: the residue-method design of a case's DCs (overlay + report)."""

from __future__ import annotations

import argparse
import math
import re
import shlex
from pathlib import Path

# the options' valid ranges: (low, high, low included, high included, what it is)
RANGES = {
    "points": (0.0, 1.0, False, False, "damping added to the target mode, a fraction"),
    "swing_mhz": (0.0, math.inf, False, False, "mHz"),
    "tw": (0.0, math.inf, False, False, "s"),
}


def _range_text(lo: float, hi: float, lo_in: bool, hi_in: bool) -> str:
    return f"{'[' if lo_in else '('}{lo:g}, {'inf' if math.isinf(hi) else f'{hi:g}'}" + (
        "]" if hi_in else ")")


def check_options(args: argparse.Namespace, case) -> None:
    """ConfigError naming the first out-of-range option of ``tac design dcs`` and its range,
    before anything is computed or written."""
    from tac.errors import ConfigError

    n_dcs = len(case.dc_ids)
    for name, (lo, hi, lo_in, hi_in, what) in RANGES.items():
        v = getattr(args, name)
        ok = math.isfinite(v) and (v >= lo if lo_in else v > lo) and (v <= hi if hi_in else v < hi)
        if not ok:
            raise ConfigError(f"--{name.replace('_', '-')} {v:g}: must be in "
                              f"{_range_text(lo, hi, lo_in, hi_in)} ({what})")
    if args.modes < max(1, n_dcs):
        raise ConfigError(f"--modes {args.modes}: must be an integer >= {max(1, n_dcs)} (at least "
                          f"one mode per DC; the case has {n_dcs} DCs)")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", args.name):
        raise ConfigError(f"--name {args.name!r}: must be letters, digits, '_', '-' or '.' (it "
                          "names the overlay file)")
    margin = getattr(args, "margin", None)
    if margin is not None and not (math.isfinite(margin) and margin >= 1.0):
        raise ConfigError(f"--margin {margin:g}: must be in [1, inf) (each DC's gain leaves room "
                          "for this many times itself)")
    if args.oc is not None:
        case.oc(args.oc)  # ConfigError naming the case's OCs


def _dcs(args: argparse.Namespace) -> int:
    from tac.design.closedloop import ClosedLoop
    from tac.design.dcs import design_dcs, write_overlay
    from tac.design.report import nonlinear_check, write_report
    from tac.grid.case import load_case

    if args.k:
        return _independent(args)
    command = (f"tac design dcs --case {shlex.quote(args.case)} --name {args.name} "
               f"--points {args.points:g} --swing-mhz {args.swing_mhz:g} --tw {args.tw:g}")
    case = load_case(args.case)
    check_options(args, case)
    res = design_dcs(case, oc=args.oc, design=args.name, n_modes=args.modes, points=args.points,
                     swing_mhz=args.swing_mhz, Tw=args.tw)
    overlay = write_overlay(res, command)
    print(f"wrote {overlay}")
    designed = load_case(f"{case.path}@{args.name}")
    other = {}
    for name in args.compare:
        prev = load_case(f"{case.path}@{name}")
        cl = ClosedLoop(prev, designed.oc(res.oc_name))
        rows = {}
        if prev.spec.fixed_set:
            rows["fixed set"] = cl.track(res.modes, list(prev.spec.fixed_set))
        rows["all DCs"] = cl.track(res.modes, prev.dc_ids)
        other[name] = rows
    nl = None if args.no_nonlinear else nonlinear_check(designed, res.oc_name)
    out = Path(args.out or f"reports/design/{case.case_id}")
    path = write_report(res, out, command, overlay, nonlinear=nl, other=other)
    print(f"wrote {path}")
    fixed = res.interaction.get("fixed set")
    from tac.design.openloop import damping

    print(f"design case={case.case_id} name={args.name} "
          + " ".join(f"{d.dc_id}={100 * d.zeta_closed:.2f}%" for d in res.dcs)
          + ("" if fixed is None else f" fixed_min={100 * min(damping(x) for x in fixed):.2f}%"))
    return 0


def _independent(args: argparse.Namespace) -> int:
    """``--k``: each DC tuned alone (no joint derating), then every gain times each k; one
    overlay ``<name>-k<k>`` and one report per k, written only when every k passes."""
    from tac.design.dcs import design_dcs, scale_design, write_overlay
    from tac.design.openloop import damping
    from tac.design.report import write_report, write_sweep_report
    from tac.errors import ConfigError
    from tac.experiments.paper.config import floats
    from tac.grid.case import load_case

    ks = floats(args.k, "--k")
    if not ks or any(not k > 0 for k in ks):
        raise ConfigError(f"--k {args.k!r}: expected comma-separated positive gain factors")
    margin = args.margin if args.margin is not None else max(ks)
    name = args.name if args.name != "residue" else "independent"
    command = (f"tac design dcs --case {shlex.quote(args.case)} --name {name} --k {args.k} "
               f"--margin {margin:g} --points {args.points:g} --swing-mhz {args.swing_mhz:g} "
               f"--tw {args.tw:g}")
    case = load_case(args.case)
    check_options(args, case)  # (the --points, --swing-mhz, ... ranges hold here too)
    base = design_dcs(case, oc=args.oc, design=name, n_modes=args.modes, points=args.points,
                      swing_mhz=args.swing_mhz, Tw=args.tw, margin=margin)
    scaled = scale_design(base, ks)  # refuses (nothing written) a k out of bounds
    out = Path(args.out or f"reports/design/{case.case_id}-{name}")
    for res in scaled:
        rep = out / res.design.rsplit("-", 1)[1]
        overlay = write_overlay(res, command, report=f"{rep.as_posix()}/README.md")
        print(f"wrote {overlay}")
        write_report(res, rep, command, overlay, note=_NOTE.format(m=margin))
        fixed = res.interaction.get("fixed set")
        print(f"design case={case.case_id} name={res.design} "
              + " ".join(f"{d.dc_id}={100 * d.zeta_closed:.2f}%" for d in res.dcs)
              + ("" if fixed is None else
                 f" fixed_min={100 * min(damping(x) for x in fixed):.2f}%"))
    print(f"wrote {write_sweep_report(base, scaled, out, command)}")
    return 0


_NOTE = ("Independently tuned: each DC designed alone (the others off) for its own mode, no joint "
         "derating; its gain leaves room for {m:g} x itself (capped at K cap / {m:g}, halved until "
         "the DC alone is stable at {m:g} x), then scaled by k; at this k each DC was checked "
         "stable alone and inside its linear range.")


def register(cli) -> None:
    p = cli.command("design", "dcs", help="design every DC of a case by the residue method "
                    "(writes the case's DC design overlay and a report)", func=_dcs)
    p.add_argument("--case", default="wecc179")
    p.add_argument("--oc", default=None, help="operating condition (default: the case's base OC)")
    p.add_argument("--name", default="residue", help="design name (the overlay file's name)")
    p.add_argument("--modes", type=int, default=8, help="least-damped modes considered")
    p.add_argument("--points", type=float, default=0.05,
                   help="damping added to each DC's target mode, alone (0.05 = 5 points)")
    p.add_argument("--swing-mhz", type=float, default=20.0,
                   help="leading-machine swing up to which a DC stays linear (gain cap)")
    p.add_argument("--tw", type=float, default=10.0, help="washout time constant (s)")
    p.add_argument("--compare", nargs="*", default=["frequency-gain"],
                   help="other designs of the case to put in the interaction table")
    p.add_argument("--no-nonlinear", action="store_true", help="skip the batch-engine check")
    p.add_argument("--out", default=None, help="report folder (default reports/design/<case>)")
    p.add_argument("--k", default="", help="independently tuned DCs: gain factors, e.g. "
                   "1,1.5,2,3 (one overlay <name>-k<k> each; a k where a DC is unstable alone or "
                   "out of its linear range is refused)")
    p.add_argument("--margin", type=float, default=None,
                   help="with --k: room each DC's gain leaves (default the largest k)")
