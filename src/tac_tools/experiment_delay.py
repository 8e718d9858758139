"""`tac experiment delay`: sweep the total delay tau_b of the closed loop (issue 6, paper Sec. on
delays): for each delay the whole graph runs on one fault; the report compares the Total Action
with no DC and the fixed set, with E(t)/E(t0) plots, and checks run-to-run reproducibility."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from tac.errors import ConfigError
from tac.latency import parse_config
from tac.runtime.switch_delay import SwitchDelay
from tac_ros.workspace import repo_root


class DelayCase(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    command_latency: str
    # the coordinator's expected_latency (a delay-aware model is asked for switching at the
    # decision time + it); "" = the node's default (measured from the agents' confirmations)
    expected_latency: str = ""


class DelayExperiment(BaseModel):
    model_config = ConfigDict(extra="forbid")
    case: str = "kundur"
    graph: str = "config/graph/kundur.yaml"
    model: str = ""
    fault_bus: int = 0
    horizon_s: float = Field(10.0, gt=0)
    real_time_factor: float = Field(1.0, ge=0)
    lockstep: bool = Field(False, description="every node's `lockstep` parameter: the closed "
                           "loop deterministic for a given seed (tac.runtime.lockstep)")
    repeats: int = Field(1, ge=1)
    timeout_s: float = Field(900.0, gt=0)
    delays: list[DelayCase] = Field(min_length=1)


def run(args: argparse.Namespace) -> int:
    import yaml

    from tac.experiments.compare import counterfactuals
    from tac.grid import Fault, load_case
    from tac_ros.params import latency
    from tac_tools.demo import plant_engine, run_closed_loop
    from tac_tools.graph import load_graph

    root = repo_root()
    cfg_path = Path(args.config)
    exp = parse_config(DelayExperiment, yaml.safe_load(cfg_path.read_text()), str(cfg_path))
    for d in exp.delays:
        latency(d.command_latency, f"{cfg_path}: delays[{d.name}].command_latency")
        if d.expected_latency:
            try:
                SwitchDelay.parse(d.expected_latency)
            except ConfigError as exc:
                raise ConfigError(f"{cfg_path}: delays[{d.name}]: {exc}") from exc
    graph = root / exp.graph
    spec = load_graph(graph)
    case = load_case(exp.case)
    fault_bus = exp.fault_bus or case.fault_buses[0]
    out = Path(args.out or root / "reports" / "delay" / case.case_id)
    out.mkdir(parents=True, exist_ok=True)
    extra_model = {"coordinator": {"model": str((root / exp.model).resolve())}} if exp.model else {}
    lockstep = {k: {"lockstep": exp.lockstep}
                for k in ("grid_sim", "supervisor", "coordinator", "ibr_agent")}
    rows, traces = [], {}
    wall0 = time.monotonic()
    for rep in range(exp.repeats):
        for d in exp.delays:
            print(f"[{rep + 1}/{exp.repeats}] delay {d.name}: running the graph ...", flush=True)
            extra = {k: dict(v) for k, v in lockstep.items()}
            extra["ibr_agent"]["command_latency"] = d.command_latency
            if d.expected_latency:
                extra["coordinator"]["expected_latency"] = d.expected_latency
            for k, v in extra_model.items():
                extra.setdefault(k, {}).update(v)
            r = run_closed_loop(spec, graph, case, out / "runs" / f"{_slug(d.name)}-{rep}",
                                fault_bus, exp.horizon_s, exp.real_time_factor, exp.timeout_s,
                                extra=extra)
            dec, res = r.decision, r.result
            q_log = [(c.t, c.dc_id, c.q) for c in res.q_log]
            rows.append({"delay": d.name, "rep": rep, "S": res.S,
                         "q": [int(v) for v in dec.q] if dec else None,
                         "decided_for": _decided_for(dec),
                         "applied_at": min((t for t, _, _ in q_log), default=None),
                         "q_log": q_log, "wall_s": r.wall_s, "lockstep": res.lockstep})
            traces.setdefault(d.name, (res.t, res.E, res.t0))
            print(f"    S={rows[-1]['S']:.5g} q={rows[-1]['q']} decided for tau="
                  f"{rows[-1]['decided_for']} applied at "
                  f"{rows[-1]['applied_at']}", flush=True)
    fault = Fault(fault_bus, case.spec.t_fault, case.spec.t_clear)
    chosen = next((r["q"] for r in rows if r["q"]), [0] * len(case.dc_ids))
    ref = counterfactuals(case, None, fault, chosen, case.spec.t_clear, exp.horizon_s,
                          engine=plant_engine(spec), fixed_pre=True)
    base = {"none": ref[0].S, "fixed": ref[1].S, "fixed_pre": ref[-1].S}
    _plot(out / "delay_energy.png", traces, [ref[0], ref[1], ref[-1]], case.case_id, fault_bus)
    _bars(out / "delay_ta.png", rows, base)
    spread = _reproducibility(rows)
    same_steps = _same_q_logs(rows)
    _write(out / "README.md", exp, cfg_path, case, fault_bus, rows, base, spread,
           same_steps, time.monotonic() - wall0)
    worst = max(spread.values()) if spread else float("nan")
    print(f"wrote {out / 'README.md'}")
    print(f"delay runs={len(rows)} S_nodc={base['none']:.5g} S_fixed={base['fixed']:.5g} "
          f"S_fixed_pre={base['fixed_pre']:.5g} "
          f"max_repeat_spread_pct={worst:.3f} "
          f"identical_q_logs={sum(same_steps.values())}/{len(same_steps)}")
    return 0


def _decided_for(dec) -> float | None:
    """The switching delay a delay-aware model decided for (None: delay-blind, no decision)."""
    v = float(getattr(dec, "switch_delay_s", float("nan"))) if dec is not None else float("nan")
    return v if np.isfinite(v) else None


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in s).strip("_")


def _reproducibility(rows) -> dict[str, float]:
    by: dict[str, list[float]] = {}
    for r in rows:
        by.setdefault(r["delay"], []).append(r["S"])
    return {k: 100 * (max(v) - min(v)) / min(v) for k, v in by.items() if len(v) > 1}


def _same_q_logs(rows) -> dict[str, bool]:
    """Per delay (with repeats): did every repeat apply the same q at the same plant steps?"""
    by: dict[str, list] = {}
    for r in rows:
        # DCs switched at one step may reach the plant in either order: same step, same run
        by.setdefault(r["delay"], []).append(sorted((round(t, 9), dc, q) for t, dc, q in r["q_log"]))
    return {k: all(v == logs[0] for v in logs) for k, logs in by.items() if len(logs) > 1}


def _plot(path, traces, refs, case_id, bus):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tac.experiments.report import _normalised

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for s in refs:
        tt, ee = _normalised(np.asarray(s.t), np.asarray(s.E), float(s.t[0]))
        ax.plot(tt, ee, lw=2.2, alpha=0.6, label=f"{s.name} S={s.S:.4g}")
    for name, (t, E, t0) in traces.items():
        tt, ee = _normalised(np.asarray(t), np.asarray(E), t0)
        ax.plot(tt, ee, lw=1.0, label=f"DIC, delay {name}")
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("E(t) / E(t0)")
    ax.set_title(f"{case_id}: fault at bus {bus}, DIC under delay")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _bars(path, rows, base: dict[str, float]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["delay"] for r in rows))
    S = [np.mean([r["S"] for r in rows if r["delay"] == n]) for n in names]
    fig, ax = plt.subplots(figsize=(7, 3.8), dpi=110)
    ax.bar(names, S, color="tab:green", label="DIC (closed loop)")
    ax.axhline(base["none"], color="tab:red", ls="--", label=f"no DC {base['none']:.4g}")
    ax.axhline(base["fixed"], color="tab:blue", ls=":",
               label=f"fixed set switched at clearing {base['fixed']:.4g}")
    ax.axhline(base["fixed_pre"], color="tab:purple", ls="-.",
               label=f"fixed set on before the fault {base['fixed_pre']:.4g}")
    ax.set_ylabel("Total Action")
    ax.set_xlabel("total delay tau_b")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _write(path, exp, cfg_path, case, bus, rows, base, spread, same_steps, wall):
    mode = ("**lockstep on**: the plant waits, after each step, for the supervisor's, the "
            "coordinator's and every agent's ack, so a command is applied at exactly the first "
            "plant step at or after its due time (`tac.runtime.lockstep`); the real-time factor "
            "is an upper bound on pace" if exp.lockstep else
            "lockstep off: the plant runs against the wall clock and a command lands at whatever "
            "step is current when the agent's status arrives")
    lines = [f"# Delay robustness — {case.case_id}, fault at bus {bus}", "",
             f"Command: `tac experiment delay --config {cfg_path}` "
             f"(horizon {exp.horizon_s} s, real-time factor {exp.real_time_factor}, "
             f"{exp.repeats} repeat(s), {wall:.0f} s wall in all). The delay is the agents' "
             "injected command latency in sim time, on top of the supervisor's lag time and the "
             f"graph's own latency; {mode}.", "",
             "| delay | repeat | q | decided for tau (s) | applied at (s) | Total Action | vs no DC "
             "| vs fixed set at clearing | vs fixed set on before the fault | wall (s) |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        q = "".join(map(str, r["q"])) if r["q"] else "-"
        at = f"{r['applied_at']:.3f}" if r["applied_at"] is not None else "never"
        dropped = (r.get("lockstep") or {}).get("dropped")
        note = f" (lockstep dropped {', '.join(dropped)})" if dropped else ""
        tau = "blind" if r.get("decided_for") is None else f"{r['decided_for']:.3f}"
        lines.append(f"| {r['delay']} | {r['rep'] + 1} | {q} | {tau} | {at}{note} | "
                     f"{r['S']:.5g} | "
                     + " | ".join(f"{100 * (1 - r['S'] / base[k]):.1f} %"
                                  for k in ("none", "fixed", "fixed_pre")) +
                     f" | {r['wall_s']:.0f} |")
    fixed = ", ".join(case.spec.fixed_set) or "none"
    lines += ["", "Decided for tau: the switching delay after clearing a delay-aware model was "
              "asked for (the coordinator's `expected_latency`, tac.runtime.switch_delay; "
              "clipped to its training delays); blind: a delay-blind model.", "",
              f"No DC: S = {base['none']:.5g}; fixed set ({fixed}) switched at fault "
              f"clearing: S = {base['fixed']:.5g}; the same fixed set on from before the fault (as "
              f"deployed in practice): S = {base['fixed_pre']:.5g}. Each simulated on the plant's "
              "own stepping path (tac.experiments.compare.counterfactuals).", ""]
    if spread:
        lines.append("Repeat spread (max-min)/min of S per delay: " +
                     ", ".join(f"{k}: {v:.3f} %" for k, v in spread.items()) +
                     f"; worst {max(spread.values()):.3f} %.")
    if same_steps:
        lines += ["", "Same q applied at the same plant steps (every DC) in every repeat: " +
                  ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in same_steps.items()) + "."]
    lines += ["", "![TA per delay](delay_ta.png)", "", "![E(t)/E(t0)](delay_energy.png)", ""]
    Path(path).write_text("\n".join(lines))


def register(cli) -> None:
    p = cli.command("experiment", "delay", help="Sweep the closed loop's total delay.", func=run)
    p.add_argument("--config", default="config/experiments/delay.yaml")
    p.add_argument("--out", help="report folder (default reports/delay/<case>)")
