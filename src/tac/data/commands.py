"""`tac data generate` (Algorithm 1) and `tac data info`."""

from __future__ import annotations

import argparse
import json

from tac.errors import ConfigError


def _parse_list(s: str | None) -> list[str] | None:
    if s is None or s == "all":
        return None
    return [x for x in s.replace(",", " ").split() if x]


def _generate(args: argparse.Namespace) -> int:
    from tac.data.generate import generate
    from tac.grid import load_case, sample_oc

    case = load_case(args.case)
    names = _parse_list(args.ocs)
    ocs = case.operating_conditions() if names is None else [case.oc(n) for n in names]
    for seed in range(args.random_ocs):
        ocs.append(sample_oc(case, args.seed + seed, check=False))
    fl = _parse_list(args.faults)
    buses = case.fault_buses if fl is None else [int(b) for b in fl]
    for b in buses:
        if b not in case.all_fault_buses:
            raise ConfigError(
                f"--faults: bus {b} is not a fault bus of case {case.case_id} "
                f"({case.all_fault_buses})"
            )
    s = generate(
        case,
        args.out,
        ocs,
        buses,
        t_switch=args.t_switch,
        t_end=args.t_end,
        workers=args.workers,
        threads=args.threads,
        scheduler=args.scheduler,
        keep_traces=args.traces,
        engine=args.engine,
    )
    rate = s["sims"] / s["wall_s"] * 3600 if s["wall_s"] else 0.0
    print(json.dumps({**s, "sims_per_hour": round(rate)}, indent=1))
    return 0


def _info(args: argparse.Namespace) -> int:
    from tac.data.dataset import Dataset

    ds = Dataset.open(args.root)
    ids = ds.event_ids()
    fails = ds.failures()
    print(ds.meta.model_dump_json(indent=1))
    print(f"events: {len(ids)}  failed events: {len(fails)}")
    n_ok = n_all = 0
    for ev in ds.events():
        n_ok += int(ev.ok.sum())
        n_all += len(ev.ok)
    print(f"rows: {n_ok} ok of {n_all}")
    for f in fails[:10]:
        print(f"  failed {f['event_id']}: {f['reason']}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from tac.data.bench import bench
    from tac.errors import ConfigError

    devices = tuple(d for d in args.devices.split(",") if d)
    bp = None
    if args.batch_parallelism:
        try:
            w, t = (int(x) for x in args.batch_parallelism.lower().split("x"))
        except ValueError as exc:
            raise ConfigError(f"--batch-parallelism {args.batch_parallelism!r}: expected "
                              f"WORKERSxTHREADS, e.g. 2x1") from exc
        bp = (max(1, w), max(1, t))
    bench(args.case, args.oc, args.faults, args.andes_sims, args.t_end, args.h, args.threads,
          devices, cores=args.cores, batch_parallelism=bp)
    return 0


def register(cli) -> None:
    p = cli.command(
        "data",
        "generate",
        help="Algorithm 1: simulate OCs x faults x 2^n_c combinations "
        "into a resumable dataset folder",
        func=_generate,
    )
    p.add_argument("--case", required=True, help="case name (config/cases/<name>.yaml) or path")
    p.add_argument("--out", required=True, help="dataset folder (created or resumed)")
    p.add_argument("--ocs", default="all", help="OC names, comma separated, or 'all' (default)")
    p.add_argument("--random-ocs", type=int, default=0, help="add N random OCs (sampler)")
    p.add_argument("--seed", type=int, default=0, help="first seed of the random OCs")
    p.add_argument("--faults", default="all", help="fault buses, comma separated, or 'all'")
    p.add_argument("--t-switch", type=float, default=None, help="t_a (default: the case's)")
    p.add_argument("--t-end", type=float, default=None, help="t_e (default: the case's)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: one per core of this process's "
                   "affinity, os.sched_getaffinity)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads per worker (default: chosen for the engine, 1; see "
                   "tac.data.generate.default_parallelism)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    p.add_argument("--traces", action="store_true", help="store E(t) traces of every combination")
    p.add_argument("--engine", default="andes", choices=["andes", "batch"],
                   help="andes: one ANDES run per combination; batch: every fault x combination "
                   "of an OC in one batched torch integration (tac.grid.batch)")
    q = cli.command("data", "info", help="summarise a dataset folder", func=_info)
    q.add_argument("root")
    b = cli.command("bench", "engines", help="simulations per hour: ANDES vs the batch engine, "
                    "same case, OC, faults, horizon and combinations, per process and per "
                    "machine (as `tac data generate` runs each on every core), with the batch "
                    "engine's achieved GFLOP/s against the machine's matmul peak", func=_bench)
    b.add_argument("--case", required=True)
    b.add_argument("--oc", default=None)
    b.add_argument("--faults", type=int, default=None, help="first N fault buses (default: all)")
    b.add_argument("--andes-sims", type=int, default=3,
                   help="ANDES simulations timed per process (and per worker)")
    b.add_argument("--t-end", type=float, default=None, help="horizon (default: the case's)")
    b.add_argument("--h", type=float, default=None, help="batch engine step (default 1/60 s)")
    b.add_argument("--threads", type=int, default=None, help="torch threads of the per-process "
                   "batch run (default: the generator's per-worker threads)")
    b.add_argument("--cores", type=int, default=None,
                   help="cores of the per-machine runs (default: all, os.sched_getaffinity)")
    b.add_argument("--batch-parallelism", default=None, metavar="WxT",
                   help="batch per-machine run on W workers x T torch threads instead of the "
                   "generator's default (to compare choices, e.g. 2x1 vs 1x2)")
    b.add_argument("--devices", default="cpu,cuda", help="batch devices to time (cuda if present)")
