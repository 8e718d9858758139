"""`tac bench supervisor`: align + repair throughput and CPU share on synthetic PMU streams."""

from __future__ import annotations

import argparse

from tac.errors import ConfigError
from tac.latency import Latency

METHODS = ("statistical", "minimal-error", "dnn")


def _bench(args: argparse.Namespace) -> int:
    from tac.repair.bench import bench_supervisor

    methods = list(METHODS) if args.method == "all" else [args.method]
    if args.lat_high < args.lat_low:
        raise ConfigError("--lat-high must be >= --lat-low")
    latency = Latency.uniform(args.lat_low, args.lat_high)
    print(
        f"supervisor bench: {args.pmus} PMUs x {args.fps} fps x {args.seconds:g} s sim, "
        f"{args.flows} flows/PMU, drop {args.drop:.0%}, latency U({args.lat_low:g}, "
        f"{args.lat_high:g}) s, lag {args.lag:g} s"
    )
    print(
        f"{'method':<14}{'samples':>9}{'frames':>8}{'cpu_s':>8}{'samples/s':>11}"
        f"{'cpu_share':>10}{'complete':>9}{'repaired':>9}{'nrmse':>7}"
    )
    shares = []
    for m in methods:
        r = bench_supervisor(
            n_pmus=args.pmus,
            fps=args.fps,
            seconds=args.seconds,
            method=m,
            drop=args.drop,
            flows_per_pmu=args.flows,
            lag=args.lag,
            latency=latency,
            seed=args.seed,
        )
        shares.append(r.cpu_share)
        print(
            f"{m:<14}{r.samples:>9}{r.frames:>8}{r.cpu_s:>8.3f}{r.samples_per_s:>11.0f}"
            f"{r.cpu_share:>10.4f}{r.complete_frac:>9.3f}{r.repaired:>9}{r.nrmse:>7.3f}"
        )
    print("cpu_share: supervisor push+poll process CPU / sim seconds (1.0 = one core at real time)")
    if len(methods) > 1:
        print("last line: the largest cpu_share of the methods")
    print(f"supervisor pmus={args.pmus} fps={args.fps} cpu_share={max(shares):.4f}")
    return 0


def register(cli) -> None:  # noqa: ANN001 - tac.cli.CommandLine
    p = cli.command(
        "bench",
        "supervisor",
        help="Supervisor throughput: align + repair of synthetic impaired PMU streams",
        func=_bench,
    )
    p.add_argument("--pmus", type=int, default=40)
    p.add_argument("--fps", type=int, default=60)
    p.add_argument("--seconds", type=float, default=10.0, help="sim seconds streamed")
    p.add_argument("--method", choices=(*METHODS, "all"), default="minimal-error")
    p.add_argument("--drop", type=float, default=0.2, help="random drop probability per sample")
    p.add_argument("--flows", type=int, default=2, help="line flows metered per PMU")
    p.add_argument("--lag", type=float, default=0.1, help="alignment wait (s)")
    p.add_argument("--lat-low", type=float, default=0.005)
    p.add_argument("--lat-high", type=float, default=0.06)
    p.add_argument("--seed", type=int, default=0)
