"""`tac bench engines`: the flop counter's rule, the step counts, and the machine-readable last
lines of a tiny Kundur run (no timing asserts)."""

from __future__ import annotations

import re

import pytest
import torch

from tac.data.bench import FlopCounter, peak_gflops, run_steps


def test_flop_counter_counts_matmul_elementwise_and_reductions():
    a = torch.randn(64, 32, dtype=torch.float64)
    b = torch.randn(32, 16, dtype=torch.float64)
    z = torch.randn(8, 8, dtype=torch.complex128)
    with FlopCounter() as fc:
        c = a @ b  # 2 * 64 * 16 * 32
        d = c * 2.0 + 1.0  # two elementwise ops over 64 x 16
        s = d.sum()  # a reduction: one flop per input element
        v = a.T[0].clone()  # views and copies: nothing
        m = (c > 0) & (d > 0)  # two float compares; the boolean and: nothing
        w = z @ z  # complex matmul: x4
        y = z * z + z  # complex mul x4, complex add x2
    assert torch.isfinite(s) and v.shape == (64,) and m.shape == c.shape and w.shape == y.shape
    expect = {
        "mm": 2 * 64 * 16 * 32 + 4 * 2 * 8 * 8 * 8,
        "mul": 64 * 16 + 4 * 64,
        "add": 64 * 16 + 2 * 64,
        "sum": 64 * 16,
        "gt": 2 * 64 * 16,
    }
    assert dict(fc.by_op) == expect
    assert fc.flops == sum(expect.values())


def test_flop_counter_counts_addmm_bmm_and_foreach():
    x = torch.randn(4, 5, 6, dtype=torch.float64)
    y = torch.randn(4, 6, 3, dtype=torch.float64)
    bias = torch.randn(5, 3, dtype=torch.float64)
    p, q = torch.randn(5, 6, dtype=torch.float64), torch.randn(6, 3, dtype=torch.float64)
    with FlopCounter() as fc:
        torch.bmm(x, y)
        torch.addmm(bias, p, q)
        torch._foreach_add([p, q], [p, q])
    assert fc.by_op["bmm"] == 2 * 4 * 5 * 6 * 3
    assert fc.by_op["addmm"] == 2 * 5 * 6 * 3
    assert fc.by_op["_foreach_add"] == 30 + 18


def test_run_steps_follow_the_segments():
    h = 1.0 / 60.0
    s1, s2 = run_steps(2.0, 2.05, 2.55, 20.0, h)
    assert (s1, s2) == (120 + 3 + 30, 1047)


def test_peak_gflops_is_a_positive_rate():
    assert peak_gflops(n=128, repeats=2, threads=1) > 0


@pytest.mark.andes
@pytest.mark.slow
def test_bench_engines_ends_with_the_machine_readable_lines(capsys):
    from tac import cli
    from tac.data import commands

    c = cli.CommandLine()
    commands.register(c)
    args = c.parser.parse_args(["bench", "engines", "--case", "kundur", "--faults", "1",
                                "--andes-sims", "1", "--t-end", "3.0", "--devices", "cpu"])
    assert args.func(args) == 0
    out = capsys.readouterr().out.strip().splitlines()
    num = r"([0-9]+(?:\.[0-9]+)?)"
    m = re.fullmatch(rf"engines speedup={num} per_machine={num} andes_sims_per_h={num} "
                     rf"batch_sims_per_h={num} gflops={num}", out[-1])
    assert m, out[-1]
    speedup, per_machine, a, b, g = (float(x) for x in m.groups())
    assert a > 0 and b > 0 and g > 0 and speedup > 0
    assert per_machine == pytest.approx(b / a, rel=0.05, abs=0.1)
    p = re.match(rf"peak gflops={num} ", out[-2])
    assert p and float(p.group(1)) > 0, out[-2]
    assert any(line.startswith("andes per machine: ") and "summed over workers" in line
               for line in out)
    assert any(line.startswith("batch per machine: ") and "MB per 1,000 sims" in line
               for line in out)
    assert any(line.startswith("batch[cpu] per process: ") for line in out)
