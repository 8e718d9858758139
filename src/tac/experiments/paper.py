"""`tac experiment paper`: the paper's experiments on our system, side by side with its numbers.

    cfg = PaperConfig(case="kundur", data="data/kundur", model="models/kundur/default",
                      out="reports/paper/kundur", sections="a,f")
    run_paper(cfg)            # writes <out>/README.md, PNGs and <out>/results/<section>.json

Sections (each skippable with ``sections``; the README is rebuilt from every ``results/*.json``
present, so regenerating one section keeps the others):

a. Total Action and reduction vs no DC per scheme (no DC, fixed set, DIC, MBC, best combination)
   at the paper's faults at the base OC, then every fault at the base OC and every event.
   S of a scheme = the dataset's simulated S of the combination the scheme picks.
b. Case studies (OC, fault): E(t) of the schemes re-simulated with the batch engine, and the
   normalised TA of every combination with the chosen and the best marked.
c. Generalisation to unseen fault buses (``case.spec.generalisation_fault_buses``), simulated with
   the batch engine: Spearman of predicted vs simulated TA, DIC's regret; Fourier spectra of the
   COI-referenced speeds for trained vs unseen faults; optionally a model trained on the corridor
   faults only (the paper's test).
d. Test MAPE against the number of training OCs (``tac.learn`` learning-curve machinery).
e. Delay robustness, offline: DIC's combination switched at t_clear + tau, communication loss
   (nothing switched) and the fixed set switched at the case's t_switch.
f. Decision time of the coordinator (every combination + argmin), p50 / p99.
g. Where we differ from the paper and why, generated from the numbers above.

No ROS here: datasets, the trained surrogate, the coordinator, tac.mbc and the batch engine.
"""

from __future__ import annotations

import json
import shlex
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from tac.combos import all_combos, combo_codes
from tac.errors import ArtifactError, ConfigError, TacError

SECTIONS = ("a", "b", "c", "d", "e", "f", "g")
SECTION_TITLES = {
    "a": "Total Action and reduction per scheme",
    "b": "Case studies: oscillation energy and the TA of every combination",
    "c": "Generalisation to unseen faults",
    "d": "MAPE against the number of training OCs",
    "e": "Delay robustness against the fixed set",
    "f": "Decision time",
    "g": "Where we differ from the paper and why",
}
SCHEMES = ("no DC", "fixed set", "DIC", "MBC", "best")

# The paper's numbers (docs/PAPER.md), WECC/wNAPS in PowerFactory.
PAPER = {
    "ta": {  # fault bus -> scheme -> (TA, reduction % vs no DC)
        157: {"no DC": (1.241, 0.0), "fixed set": (0.998, 19.6), "DIC": (0.328, 73.5),
              "MBC": (0.500, 59.7)},
        69: {"no DC": (0.840, 0.0), "fixed set": (0.998, -18.8), "DIC": (0.295, 64.9),
             "MBC": (0.473, 43.7)},
        57: {"fixed set": (None, 21.6), "DIC": (None, 38.7)},
    },
    "cases": {("OC2", 107): "DIC picks the best combination",
              ("OC10", 154): "DIC picks the best combination",
              ("OC6", 85): "DIC picks a near-best combination"},
    "corridor_spearman_pct": 95.7,
    "corridor": {"train": [13, 7], "test": [28, 27, 6]},
    "mape_vs_ocs": "improves markedly beyond 6 OCs",
    "decision_ms": 78.0,
    "decision_setup": "128 predictions + argmin, TensorFlow, GTX 1650, mean of 1,000 tests",
    "delay_vs_fc_pct": {0.149: 41.4, 2.0: 23.8},
    "delay_loss": "never worse than the base case",
}
# per-case defaults: the paper's faults / cases exist only on WECC-179
CASE_DEFAULTS = {
    "wecc179": {"faults_a": [157, 69], "cases_b": [("OC2", 107), ("OC10", 154), ("OC6", 85)],
                "gen_train_faults": [13, 7]},
}
DELAYS = (0.149, 0.5, 1.0, 2.0)


# ------------------------------------------------------------------------------------------------
# configuration


@dataclass
class PaperConfig:
    case: str
    data: str
    model: str
    out: str
    sections: str = "a,b,c,d,e,f,g"
    mbc: bool = True
    mbc_ocs: str = "base"  # base | all | OC1,OC2 (events whose MBC pick is computed)
    faults_a: str = ""  # comma list; default: the paper's (157, 69) on WECC, else 2 dataset faults
    cases_b: str = ""  # OC:bus,...; default: the paper's 3 cases on WECC, else 3 picked events
    gen_faults: str = ""  # default case.spec.generalisation_fault_buses
    gen_ocs: str = "base"
    gen_train_faults: str = ""  # corridor model trained on these faults ("none" = skip)
    lc_epochs: int = 60
    lc_counts: str = ""  # default 2, 4, ..., all training OCs
    lc_test_ocs: str = ""  # default a seeded quarter of the OCs
    delays: str = ",".join(f"{d:g}" for d in DELAYS)
    delay_ocs: str = "base"
    n_decide: int = 1000
    seed: int = 0
    progress: bool = True

    def section_list(self) -> list[str]:
        got = [s.strip().lower() for s in self.sections.split(",") if s.strip()]
        bad = [s for s in got if s not in SECTIONS]
        if bad or not got:
            raise ConfigError(f"--sections {self.sections!r}: use a comma list of {SECTIONS}")
        return [s for s in SECTIONS if s in got]

    def command(self, sections: str | None = None) -> str:
        """The `tac experiment paper` command line reproducing this config (non-defaults only)."""
        parts = ["tac", "experiment", "paper"]
        defaults = PaperConfig("", "", "", "")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "sections":
                v = sections or v
                if v == defaults.sections:
                    continue
            elif f.name in ("case", "data", "model", "out"):
                pass
            elif f.name == "progress":
                continue
            elif v == getattr(defaults, f.name):
                continue
            flag = "--" + f.name.replace("_", "-")
            if f.name == "mbc":
                parts.append("--no-mbc")
            else:
                parts += [flag, str(v)]
        return " ".join(shlex.quote(p) for p in parts)


def _ints(text: str, what: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ConfigError(f"{what} {text!r}: expected comma-separated bus numbers") from exc


def _floats(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ConfigError(f"{what} {text!r}: expected comma-separated numbers") from exc


def _cases(text: str) -> list[tuple[str, int]]:
    out = []
    for part in text.split(","):
        if not part.strip():
            continue
        try:
            oc, bus = part.split(":")
            out.append((oc.strip(), int(bus)))
        except ValueError as exc:
            raise ConfigError(f"--cases-b {text!r}: expected OC:bus,OC:bus (e.g. OC2:107)") from exc
    return out


# ------------------------------------------------------------------------------------------------
# inputs


@dataclass
class EventView:
    """One dataset event with S indexed by combination code (NaN where missing or failed)."""

    event_id: str
    oc_name: str
    bus: int
    oc: dict
    fault: dict
    y0: np.ndarray
    S: np.ndarray  # [2^n_c]


@dataclass
class Context:
    cfg: PaperConfig
    case: Any
    ds: Any
    model: Any
    coord: Any
    events: dict[tuple[str, int], EventView]
    fixed_code: int
    out: Path
    _plant: tuple[str, Any] | None = None
    mbc_rows: dict[str, dict] = field(default_factory=dict)

    @property
    def n_c(self) -> int:
        return len(self.case.dc_ids)

    @property
    def base_oc(self) -> str:
        return self.case.spec.base_oc

    def ocs(self) -> list[str]:
        return sorted({k[0] for k in self.events}, key=_oc_key)

    def faults(self, oc: str | None = None) -> list[int]:
        return sorted({k[1] for k in self.events if oc is None or k[0] == oc})

    def event(self, oc: str, bus: int) -> EventView:
        ev = self.events.get((oc, bus))
        if ev is None:
            raise ConfigError(f"{self.cfg.data}: no event ({oc}, fault {bus}) in the dataset "
                              f"(OCs {self.ocs()}, faults {self.faults()})")
        return ev

    def oc_set(self, spec: str, what: str) -> list[str]:
        if spec == "base":
            names = [self.base_oc]
        elif spec == "all":
            names = self.ocs()
        else:
            names = [v.strip() for v in spec.split(",") if v.strip()]
        bad = [n for n in names if n not in self.ocs()]
        if bad or not names:
            raise ConfigError(f"{what} {spec!r}: OCs {bad} not in the dataset ({self.ocs()}); "
                              "use base, all or a comma list")
        return names

    def oc_of(self, oc_name: str):
        from tac.grid.oc import OperatingCondition

        ev = next(e for (o, _), e in self.events.items() if o == oc_name)
        return OperatingCondition.from_dict(ev.oc)

    def plant(self, oc_name: str):
        """The batch plant of one OC (one kept at a time)."""
        from tac.grid.batch import BatchPlant

        if self._plant is None or self._plant[0] != oc_name:
            self._plant = None
            self._plant = (oc_name, BatchPlant.build(self.case, self.oc_of(oc_name)))
        return self._plant[1]


def _oc_key(name: str):
    digits = "".join(ch for ch in name if ch.isdigit())
    return (name.rstrip("0123456789"), int(digits) if digits else 0, name)


def load_inputs(cfg: PaperConfig) -> Context:
    """Open and cross-check the case, dataset and model; ConfigError naming what is wrong."""
    import torch

    from tac.coordinate import Coordinator
    from tac.data.dataset import Dataset
    from tac.grid.case import load_case
    from tac.learn.artifact import load_model

    torch.set_num_threads(1)
    try:
        case = load_case(cfg.case)
    except TacError as exc:
        raise ConfigError(f"--case {cfg.case!r}: {exc}") from exc
    data = Path(cfg.data)
    if not data.is_dir():
        raise ConfigError(f"--data {cfg.data}: dataset folder not found")
    try:
        ds = Dataset.open(data)
    except ArtifactError as exc:
        raise ConfigError(f"--data {cfg.data}: {exc}") from exc
    if ds.meta.case_id != case.case_id:
        raise ConfigError(f"--data {cfg.data}: dataset is for case {ds.meta.case_id!r}, "
                          f"not --case {case.case_id!r}")
    if ds.meta.case_hash != case.hash:
        raise ConfigError(f"--data {cfg.data}: dataset was made for another version of case "
                          f"{case.case_id!r} (hash {ds.meta.case_hash[:12]} != {case.hash[:12]})")
    if list(ds.meta.dc_ids) != list(case.dc_ids):
        raise ConfigError(f"--data {cfg.data}: DCs {ds.meta.dc_ids} differ from the case's "
                          f"{case.dc_ids}")
    if not Path(cfg.model).exists():
        raise ConfigError(f"--model {cfg.model}: model folder not found")
    try:
        mj = json.loads((Path(cfg.model) / "model.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"--model {cfg.model}: not a TAC model ({exc})") from exc
    if mj.get("case_id") != case.case_id:
        raise ConfigError(f"--model {cfg.model}: model is for case {mj.get('case_id')!r}, "
                          f"not --case {case.case_id!r}")
    try:
        model = load_model(cfg.model, case_hash=ds.meta.case_hash, dc_ids=list(ds.meta.dc_ids),
                           feature_names=list(ds.meta.feature_names))
    except ArtifactError as exc:
        raise ConfigError(f"--model {cfg.model}: {exc}") from exc
    n_c = len(case.dc_ids)
    events: dict[tuple[str, int], EventView] = {}
    for ev in ds.events():
        S = np.full(2**n_c, np.nan)
        S[combo_codes(ev.combos)] = np.where(ev.ok & np.isfinite(ev.S), ev.S, np.nan)
        if not np.isfinite(S).any():
            continue
        key = (str(ev.oc["name"]), int(ev.fault["bus"]))
        events[key] = EventView(ev.event_id, key[0], key[1], ev.oc, ev.fault,
                                np.concatenate([ev.y01, ev.y02]).astype(float), S)
    if not events:
        raise ConfigError(f"--data {cfg.data}: dataset has no usable event")
    fixed = np.array([d in case.spec.fixed_set for d in case.dc_ids], np.uint8)
    out = Path(cfg.out)
    (out / "results").mkdir(parents=True, exist_ok=True)
    return Context(cfg=cfg, case=case, ds=ds, model=model, coord=Coordinator(model, threads=1),
                   events=events, fixed_code=int(combo_codes(fixed[None])[0]), out=out)


# ------------------------------------------------------------------------------------------------
# schemes per event


def _mbc_cache_path(ctx: Context) -> Path:
    return ctx.out / "results" / "mbc_cache.json"


def ensure_mbc(ctx: Context, keys: list[tuple[str, int]]) -> None:
    """MBC's pick (tac.mbc.evaluate.compare_with_dataset) for these events, cached on disk."""
    if not ctx.cfg.mbc:
        return
    from tac.mbc.evaluate import compare_with_dataset

    path = _mbc_cache_path(ctx)
    if not ctx.mbc_rows and path.is_file():
        c = json.loads(path.read_text())
        if c.get("case_hash") == ctx.case.hash and c.get("data") == str(ctx.cfg.data):
            ctx.mbc_rows.update(c["rows"])
    todo: dict[str, list[int]] = {}
    for oc, bus in keys:
        if ctx.event(oc, bus).event_id not in ctx.mbc_rows:
            todo.setdefault(oc, []).append(bus)
    for oc, buses in todo.items():
        for bus in buses:  # one at a time: MBC's x0 comes from ANDES, which may fail an event
            try:
                rows = compare_with_dataset(ctx.cfg.data, ocs=[oc], faults=[bus],
                                            statuses=False, progress=ctx.cfg.progress)
            except TacError as exc:
                print(f"MBC: {oc} fault {bus}: no pick ({exc})", flush=True)
                ctx.mbc_rows[ctx.event(oc, bus).event_id] = {"failed": str(exc)}
                continue
            for r in rows:
                ctx.mbc_rows[ctx.event(r["oc"], r["fault_bus"]).event_id] = r
        path.write_text(json.dumps({"case_hash": ctx.case.hash, "data": str(ctx.cfg.data),
                                    "rows": ctx.mbc_rows}, indent=1))


def scheme_row(ctx: Context, ev: EventView) -> dict:
    """Codes, simulated S (from the dataset) and reduction vs no DC of every scheme."""
    d = ctx.coord.decide(ev.y0)
    S = ev.S
    codes = {"no DC": 0, "fixed set": ctx.fixed_code, "DIC": d.code,
             "best": int(np.nanargmin(S))}
    mbc = ctx.mbc_rows.get(ev.event_id)
    if mbc is not None and "mbc" in mbc:
        codes["MBC"] = int(mbc["mbc"])
    S_of = {k: float(S[c]) for k, c in codes.items()}
    red = {k: float(100 * (1 - v / S_of["no DC"])) for k, v in S_of.items()}
    return {
        "event_id": ev.event_id, "oc": ev.oc_name, "fault_bus": ev.bus, "codes": codes,
        "S": S_of, "reduction_pct": red,
        "dic_regret_pct": float(100 * (S_of["DIC"] / S_of["best"] - 1)),
        "dic_vs_fixed_pct": float(100 * (1 - S_of["DIC"] / S_of["fixed set"])),
        "S_hat": [float(v) for v in d.S_hat_all],
    }


def _combo_str(ctx: Context, code: int) -> str:
    q = all_combos(ctx.n_c)[code]
    on = [d for d, v in zip(ctx.case.dc_ids, q, strict=True) if v]
    return "+".join(on) if on else "none"


# ------------------------------------------------------------------------------------------------
# plotting helpers


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _bar_reductions(ax, labels, series: dict[str, list[float]], title: str) -> None:
    n = len(series)
    x = np.arange(len(labels))
    w = 0.8 / max(1, n)
    for i, (name, vals) in enumerate(series.items()):
        hatch = "//" if name.startswith("paper") else None
        ax.bar(x + (i - (n - 1) / 2) * w, vals, w, label=name, hatch=hatch,
               alpha=0.6 if hatch else 0.9)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("TA reduction vs no DC (%)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)


# ------------------------------------------------------------------------------------------------
# a. TA per scheme


def section_a(ctx: Context) -> dict:
    cfg, base = ctx.cfg, ctx.base_oc
    faults = _ints(cfg.faults_a, "--faults-a") if cfg.faults_a else None
    if faults is None:
        faults = [f for f in CASE_DEFAULTS.get(ctx.case.case_id, {}).get("faults_a", [])
                  if (base, f) in ctx.events] or ctx.faults(base)[:2]
    for f in faults:
        ctx.event(base, f)
    mbc_keys = [(o, f) for o in ctx.oc_set(cfg.mbc_ocs, "--mbc-ocs") for f in ctx.faults(o)]
    ensure_mbc(ctx, list(dict.fromkeys([(base, f) for f in faults] + mbc_keys)))
    from tqdm import tqdm

    rows = [scheme_row(ctx, ev) for ev in tqdm(
        sorted(ctx.events.values(), key=lambda e: (_oc_key(e.oc_name), e.bus)),
        desc="a: schemes per event", disable=not cfg.progress, leave=False)]
    base_rows = [r for r in rows if r["oc"] == base]
    summary = _summary(rows)
    test_ids = set(ctx.model.info.get("test_events", []) or [])
    held = [r for r in rows if r["event_id"] in test_ids]
    res = {
        "base_oc": base, "paper_faults": faults, "rows_base": base_rows,
        "rows_paper": [r for f in faults for r in base_rows if r["fault_bus"] == f],
        "summary_all": summary, "summary_held_out": _summary(held) if held else None,
        "n_events": len(rows), "model_split": ctx.model.info.get("split", "?"),
        "mbc_ocs": cfg.mbc_ocs if cfg.mbc else "skipped",
        "figures": ["a_ta_schemes.png"],
    }
    res["summary_mbc_events"] = _summary([r for r in rows if "MBC" in r["codes"]])
    _plot_a(ctx, res)
    return res


def _summary(rows: list[dict]) -> dict:
    if not rows:
        return {}
    out: dict[str, Any] = {"n": len(rows)}
    for s in SCHEMES:
        if all(s in r["reduction_pct"] for r in rows):  # a mean over a subset would mislead
            out[f"mean_red_{s}"] = float(np.mean([r["reduction_pct"][s] for r in rows]))
    out["dic_top1"] = int(sum(r["codes"]["DIC"] == r["codes"]["best"] for r in rows))
    out["dic_beats_fixed"] = int(sum(r["S"]["DIC"] <= r["S"]["fixed set"] * (1 + 1e-12)
                                     for r in rows))
    out["dic_worse_than_none"] = int(sum(r["S"]["DIC"] > r["S"]["no DC"] * (1 + 1e-12)
                                         for r in rows))
    out["fixed_worse_than_none"] = int(sum(r["S"]["fixed set"] > r["S"]["no DC"] * (1 + 1e-12)
                                           for r in rows))
    reg = [r["dic_regret_pct"] for r in rows]
    out["dic_mean_regret_pct"] = float(np.mean(reg))
    out["dic_median_regret_pct"] = float(np.median(reg))
    out["dic_max_regret_pct"] = float(np.max(reg))
    m = [r for r in rows if "MBC" in r["codes"]]
    if m and len(m) == len(rows):
        out["n_mbc"] = len(m)
        out["mbc_top1"] = int(sum(r["codes"]["MBC"] == r["codes"]["best"] for r in m))
        out["dic_beats_mbc"] = int(sum(r["S"]["DIC"] <= r["S"]["MBC"] * (1 + 1e-12) for r in m))
        out["mbc_mean_regret_pct"] = float(np.mean([100 * (r["S"]["MBC"] / r["S"]["best"] - 1)
                                                    for r in m]))
    return out


def _plot_a(ctx: Context, res: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1, 2]})
    schemes = [s for s in SCHEMES[1:] if any(s in r["codes"] for r in res["rows_base"])]
    labels = [f"fault {r['fault_bus']}" for r in res["rows_paper"]]
    series: dict[str, list[float]] = {}
    for s in schemes:
        series[f"ours: {s}"] = [r["reduction_pct"].get(s, np.nan) for r in res["rows_paper"]]
        pv = [PAPER["ta"].get(r["fault_bus"], {}).get(s, (None, None))[1]
              for r in res["rows_paper"]]
        if ctx.case.case_id == "wecc179" and any(v is not None for v in pv):
            series[f"paper: {s}"] = [np.nan if v is None else v for v in pv]
    _bar_reductions(ax[0], labels, series, f"{ctx.case.case_id} {res['base_oc']}: the paper's "
                    "faults")
    rb = res["rows_base"]
    _bar_reductions(ax[1], [str(r["fault_bus"]) for r in rb],
                    {s: [r["reduction_pct"].get(s, np.nan) for r in rb] for s in schemes},
                    f"{ctx.case.case_id} {res['base_oc']}: every fault (bus)")
    fig.tight_layout()
    fig.savefig(ctx.out / "a_ta_schemes.png", dpi=110)
    plt.close(fig)


def render_a(res: dict, ctx_info: dict) -> list[str]:
    sch = [s for s in SCHEMES if any(s in r["codes"] for r in res["rows_base"])]
    wecc = ctx_info["case"] == "wecc179"
    L = [f"Base OC {res['base_oc']}; S = the dataset's simulated Total Action of the combination "
         "each scheme picks; DIC = the model's argmin from the event's y01/y02; MBC = tac.mbc's "
         f"switching law ({res['mbc_ocs']}); best = the argmin over all combinations.",
         "", "**The paper's faults** (ours; the paper's in brackets where it gives them):", "",
         "| fault | " + " | ".join(f"{s} TA (red.)" for s in sch) + " | DIC pick | best |",
         "|---|" + "---:|" * len(sch) + "---|---|"]
    for r in res["rows_paper"]:
        cells = []
        for s in sch:
            if s not in r["S"]:
                cells.append("n/a")
                continue
            c = f"{r['S'][s]:.4g} ({r['reduction_pct'][s]:+.1f} %)"
            p = PAPER["ta"].get(r["fault_bus"], {}).get(s) if wecc else None
            if p:
                c += f" [{p[0] if p[0] is not None else '-'}, {p[1]:+.1f} %]"
            cells.append(c)
        L.append(f"| {r['fault_bus']} | " + " | ".join(cells) +
                 f" | {r['codes']['DIC']} | {r['codes']['best']} |")
    L += ["", f"**Every fault at {res['base_oc']}** (reduction vs no DC; DIC regret = "
          "S(DIC)/S(best) - 1):", "",
          "| fault | S no DC | " + " | ".join(sch[1:]) + " | DIC regret |",
          "|---|---:|" + "---:|" * (len(sch) - 1) + "---:|"]
    for r in res["rows_base"]:
        L.append(f"| {r['fault_bus']} | {r['S']['no DC']:.4g} | " + " | ".join(
            f"{r['reduction_pct'][s]:+.1f} %" if s in r["S"] else "n/a" for s in sch[1:]) +
            f" | {r['dic_regret_pct']:.1f} % |")
    L.append("")
    for title, s in (("every event", res["summary_all"]),
                     ("events with an MBC pick", res.get("summary_mbc_events")),
                     ("held-out events of the model", res.get("summary_held_out"))):
        if not s:
            continue
        means = ", ".join(f"{k} {s[f'mean_red_{k}']:+.1f} %" for k in SCHEMES
                          if f"mean_red_{k}" in s and k != "no DC")
        line = (f"- **{title}** ({s['n']}): mean reduction vs no DC {means}; DIC picks the best "
                f"in {s['dic_top1']}, is no worse than the fixed set in {s['dic_beats_fixed']}, "
                f"worse than no DC in {s['dic_worse_than_none']} (fixed set: "
                f"{s['fixed_worse_than_none']}); DIC regret mean {s['dic_mean_regret_pct']:.1f} %,"
                f" median {s['dic_median_regret_pct']:.1f} %, max {s['dic_max_regret_pct']:.1f} %")
        if "n_mbc" in s:
            line += (f"; MBC picks the best in {s['mbc_top1']}/{s['n_mbc']} (mean regret "
                     f"{s['mbc_mean_regret_pct']:.1f} %), DIC no worse than MBC in "
                     f"{s['dic_beats_mbc']}/{s['n_mbc']}")
        L.append(line + ".")
    if res.get("model_split") == "none":
        L.append("- The model was trained on every event of this dataset (split `none`): these "
                 "are in-sample decisions; section c holds out whole faults.")
    if wecc:
        L.append("- Paper (fault 57): DIC 38.7 %, fixed set 21.6 % reduction.")
    return L


# ------------------------------------------------------------------------------------------------
# b. case studies


def _default_cases(ctx: Context) -> list[tuple[str, int]]:
    want = CASE_DEFAULTS.get(ctx.case.case_id, {}).get("cases_b")
    if want and all(k in ctx.events for k in want):
        return list(want)
    fl = ctx.faults()
    picks = [("OC2", fl[min(1, len(fl) - 1)]), ("OC10", fl[len(fl) // 2]), ("OC6", fl[-1])]
    out = [k for k in picks if k in ctx.events]
    return out or sorted(ctx.events)[:3]


def section_b(ctx: Context) -> dict:
    from tqdm import tqdm

    from tac.grid.batch import run_events
    from tac.grid.fault import Fault

    cases = _cases(ctx.cfg.cases_b) if ctx.cfg.cases_b else _default_cases(ctx)
    for oc, bus in cases:
        ctx.event(oc, bus)
    ensure_mbc(ctx, cases)
    out_cases = []
    for i, (oc, bus) in enumerate(tqdm(cases, desc="b: case studies", disable=not ctx.cfg.progress)):
        ev = ctx.event(oc, bus)
        row = scheme_row(ctx, ev)
        codes = list(dict.fromkeys(row["codes"].values()))
        plant = ctx.plant(oc)
        r = run_events(plant, [Fault(**ev.fault)], all_combos(ctx.n_c)[codes], keep_traces=True)[0]
        sim = {s: float(r.S[codes.index(c)]) for s, c in row["codes"].items()}
        traces = {s: r.E[codes.index(c)].tolist() for s, c in row["codes"].items()}
        png = f"b_case{i + 1}_{oc}_f{bus}.png"
        case = {"label": f"Case-{i + 1}", "oc": oc, "fault_bus": bus, "row": row,
                "S_resim": sim, "t": r.t_grid.tolist(), "E": traces, "figure": png,
                "paper": PAPER["cases"].get((oc, bus)) if ctx.case.case_id == "wecc179" else None,
                "rank_dic": int(np.sum(ev.S[np.isfinite(ev.S)] < ev.S[row["codes"]["DIC"]])) + 1,
                "n_valid": int(np.isfinite(ev.S).sum())}
        _plot_b(ctx, ev, case)
        out_cases.append(case)
    return {"cases": out_cases, "figures": [c["figure"] for c in out_cases]}


def _plot_b(ctx: Context, ev: EventView, c: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    t = np.asarray(c["t"])
    for s, E in c["E"].items():
        ax[0].plot(t, E, lw=1.4 if s in ("DIC", "best") else 1.0,
                   ls="--" if s == "best" else "-", label=f"{s}: S={c['S_resim'][s]:.4g}")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("oscillation energy E(t)")
    ax[0].set_title(f"{c['label']}: {c['oc']}, fault {c['fault_bus']} (re-simulated, batch engine)",
                    fontsize=9)
    ax[0].grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    S = ev.S / ev.S[0]
    k = np.arange(len(S))
    Sh = np.asarray(c["row"]["S_hat"])
    ax[1].scatter(k, S, s=14, c="tab:gray", label="simulated S / S(no DC)")
    ax[1].scatter(k, Sh / Sh[0], s=8, marker="x", c="tab:cyan", alpha=0.7,
                  label="predicted S / S(no DC)")
    marks = {"best": ("*", "tab:green", 180), "DIC": ("o", "tab:red", 90),
             "MBC": ("^", "tab:purple", 80), "fixed set": ("s", "tab:orange", 70)}
    for s, (m, col, size) in marks.items():
        if s in c["row"]["codes"]:
            kk = c["row"]["codes"][s]
            ax[1].scatter([kk], [S[kk]], marker=m, s=size, facecolors="none" if s != "best" else col,
                          edgecolors=col, linewidths=1.6, label=f"{s} (code {kk})")
    ax[1].set_xlabel("combination code (bit l = DC l)")
    ax[1].set_ylabel("normalised Total Action")
    ax[1].set_title("every combination", fontsize=9)
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ctx.out / c["figure"], dpi=110)
    plt.close(fig)


def render_b(res: dict, ctx_info: dict) -> list[str]:
    L = ["E(t) re-simulated with the batch engine (`run_events`, keep_traces) at each case's OC "
         "and fault; the scatter is the dataset's S of every combination over S(no DC), the "
         "model's estimate beside it.", "",
         "| case | event | DIC pick (rank of n) | best | DIC regret | red. DIC / fixed / best "
         "| MBC pick | paper |", "|---|---|---|---|---:|---|---|---|"]
    for c in res["cases"]:
        r = c["row"]
        red = r["reduction_pct"]
        mbc = r["codes"].get("MBC", "n/a")
        L.append(f"| {c['label']} | {c['oc']}, fault {c['fault_bus']} | {r['codes']['DIC']} "
                 f"({c['rank_dic']} of {c['n_valid']}) | {r['codes']['best']} | "
                 f"{r['dic_regret_pct']:.1f} % | {red['DIC']:+.1f} / {red['fixed set']:+.1f} / "
                 f"{red['best']:+.1f} % | {mbc} | {c['paper'] or '-'} |")
    dev = [abs(c["S_resim"][s] / c["row"]["S"][s] - 1) for c in res["cases"] for s in c["S_resim"]]
    if dev:
        L += ["", f"Re-simulated S vs the dataset's S of the same combinations: max deviation "
              f"{100 * max(dev):.2f} % (dataset engine: {ctx_info['engine']})."]
    for c in res["cases"]:
        L += ["", f"![{c['label']}]({c['figure']})"]
    return L


# ------------------------------------------------------------------------------------------------
# c. generalisation


def coi_spectrum(t: np.ndarray, w: np.ndarray, H: np.ndarray, t0: float,
                 dt: float = 1 / 30) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum of the COI-referenced speeds w [T, ng] from t0 on (inertia-weighted RMS
    over machines, Hann window); returns (frequencies Hz, amplitude)."""
    t, idx = np.unique(np.asarray(t, float), return_index=True)
    w = np.asarray(w, float)[idx]
    H = np.asarray(H, float).reshape(-1)
    grid = np.arange(t0, t[-1] + 1e-9, dt)
    wg = np.stack([np.interp(grid, t, w[:, g]) for g in range(w.shape[1])], 1)
    coi = (wg * H).sum(1, keepdims=True) / H.sum()
    x = wg - coi
    x = x - x.mean(0, keepdims=True)
    win = np.hanning(len(grid))[:, None]
    X = np.fft.rfft(x * win, axis=0)
    amp = np.sqrt((np.abs(X) ** 2 * H).sum(1) / H.sum()) * 2 / win.sum()
    return np.fft.rfftfreq(len(grid), dt), amp


def _spearman(a, b) -> float:
    from scipy import stats

    m = np.isfinite(a) & np.isfinite(b)
    return float(stats.spearmanr(np.asarray(a)[m], np.asarray(b)[m]).statistic)


def _corridor_model(ctx: Context, train_faults: list[int]):
    from tac.learn.data import EventTable
    from tac.learn.training import TrainConfig, as_model, train_net

    table = EventTable.from_dataset(ctx.ds)
    idx = [i for i, f in enumerate(table.faults) if int(f) in train_faults]
    if not idx:
        raise ConfigError(f"--gen-train-faults {train_faults}: no such faults in the dataset "
                          f"({sorted(set(table.faults))})")
    cfg = TrainConfig(**ctx.model.info.get("config", {}))
    cfg = cfg.model_copy(update={"epochs": ctx.cfg.lc_epochs, "seed": ctx.cfg.seed})
    sub = table.subset(idx)
    net, sc, tg, _ = train_net(sub, cfg, progress=ctx.cfg.progress, desc="c: corridor model")
    model = as_model(net, sc, tg, sub)
    rest = [i for i in range(table.n_events) if int(table.faults[i]) not in train_faults]
    sp = []
    if rest:
        Sh = model.predict_S(table.y0[rest], table.combos)
        sp = [_spearman(Sh[j][table.mask[i]], table.S[i][table.mask[i]])
              for j, i in enumerate(rest)]
    return model, {"train_faults": train_faults, "n_train_events": len(idx),
                   "epochs": cfg.epochs,
                   # nanmean: an event whose TA does not depend on the DCs (no wind) has none
                   "mean_spearman_other_dataset_faults":
                       float(np.nanmean(sp)) if np.isfinite(sp).any() else None}


def section_c(ctx: Context) -> dict:
    from tqdm import tqdm

    from tac.coordinate import Coordinator
    from tac.grid.batch import run_events

    cfg = ctx.cfg
    gen = _ints(cfg.gen_faults, "--gen-faults") if cfg.gen_faults else \
        list(ctx.case.spec.generalisation_fault_buses)
    if not gen:
        raise ConfigError(f"case {ctx.case.case_id}: no generalisation_fault_buses and no "
                          "--gen-faults")
    trained = sorted(ctx.faults())
    if cfg.gen_train_faults.lower() in ("", "auto"):
        gtf = [f for f in CASE_DEFAULTS.get(ctx.case.case_id, {}).get("gen_train_faults", [])
               if f in trained]
    elif cfg.gen_train_faults.lower() == "none":
        gtf = []
    else:
        gtf = _ints(cfg.gen_train_faults, "--gen-train-faults")
    models = {"shipped model": ctx.model}
    corridor_info = None
    if gtf:
        m, corridor_info = _corridor_model(ctx, gtf)
        models[f"corridor model (faults {','.join(map(str, gtf))})"] = m
    coords = {k: Coordinator(m, threads=1) for k, m in models.items()}
    rows, spectra = [], []
    for oc in tqdm(ctx.oc_set(cfg.gen_ocs, "--gen-ocs"), desc="c: unseen faults",
                   disable=not cfg.progress):
        plant = ctx.plant(oc)
        bar = tqdm(total=round(ctx.case.spec.t_end, 2), desc=f"c: simulate {oc} (sim s)",
                   disable=not cfg.progress, leave=False, unit="s")

        def tick(t, bar=bar):
            bar.update(max(0.0, round(t, 2) - bar.n))

        res = run_events(plant, gen, raise_pre=False, progress=tick)
        bar.close()
        nc = all_combos(ctx.n_c)
        S_none = {}
        for bus, r in zip(gen, res, strict=True):
            if not np.isfinite(r.S).any():
                rows.append({"oc": oc, "fault_bus": bus, "error": r.info.get("error", "failed")})
                continue
            S = np.full(2**ctx.n_c, np.nan)
            S[combo_codes(r.combos)] = r.S
            y0 = np.concatenate([r.y01, r.y02])
            S_none[bus] = float(S[0])
            row = {"oc": oc, "fault_bus": bus, "S_none": float(S[0]),
                   "S_fixed": float(S[ctx.fixed_code]), "best": int(np.nanargmin(S)),
                   "S_best": float(np.nanmin(S)), "models": {}}
            for name, co in coords.items():
                d = co.decide(y0)
                Sh = models[name].predict_S(y0, nc)[0]
                row["models"][name] = {
                    "spearman": _spearman(Sh, S), "pick": d.code, "S_pick": float(S[d.code]),
                    "regret_pct": float(100 * (S[d.code] / np.nanmin(S) - 1)),
                    "red_pct": float(100 * (1 - S[d.code] / S[0])),
                    "vs_fixed_pct": float(100 * (1 - S[d.code] / S[ctx.fixed_code])),
                    "mape_pct": float(100 * np.nanmean(np.abs(Sh - S) / S)),
                }
            rows.append(row)
        # spectra: no DC, every trained and unseen fault at this OC
        buses = [b for b in trained if b in plant.model.fault_buses] + list(gen)
        sr = run_events(plant, buses, np.zeros((1, ctx.n_c), np.uint8), keep_speeds=True,
                        raise_pre=False)
        H = np.asarray(plant.model.H, float)
        for bus, r in zip(buses, sr, strict=True):
            if "speed" not in r.info:
                continue
            f, a = coi_spectrum(r.info["t_speed"], r.info["speed"][0], H, ctx.case.spec.t_clear)
            spectra.append({"oc": oc, "fault_bus": bus, "unseen": bus in gen,
                            "f": f.tolist(), "amp": a.tolist()})
    _add_similarity(spectra)
    res = {"gen_faults": gen, "rows": rows, "spectra": spectra, "corridor": corridor_info,
           "models": list(models), "figures": ["c_generalisation.png"]}
    res["summary"] = {name: {
        "mean_spearman": float(np.nanmean([r["models"][name]["spearman"] for r in rows
                                           if "models" in r] or [np.nan])),
        "mean_regret_pct": float(np.nanmean([r["models"][name]["regret_pct"] for r in rows
                                             if "models" in r] or [np.nan])),
        "top1": int(sum(r["models"][name]["pick"] == r["best"] for r in rows if "models" in r)),
        "n": int(sum("models" in r for r in rows))} for name in models}
    _plot_c(ctx, res)
    return res


def _add_similarity(spectra: list[dict]) -> None:
    """Dominant frequency of each spectrum; for unseen faults the cosine similarity to the
    closest trained-fault spectrum (1 = same shape)."""
    for s in spectra:
        f, a = np.asarray(s["f"]), np.asarray(s["amp"])
        band = (f > 0.1) & (f < 2.5)
        s["f_peak"] = float(f[band][np.argmax(a[band])]) if band.any() else float("nan")
    for s in spectra:
        if not s["unseen"]:
            continue
        a = np.asarray(s["amp"])
        best = (-1.0, None)
        for t in spectra:
            if t["unseen"] or t["oc"] != s["oc"]:
                continue
            b = np.asarray(t["amp"])
            cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300))
            if cos > best[0]:
                best = (cos, t["fault_bus"])
        s["closest_trained"], s["cosine"] = best[1], best[0]


def _plot_c(ctx: Context, res: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    for s in res["spectra"]:
        f, a = np.asarray(s["f"]), np.asarray(s["amp"])
        m = f <= 2.5
        if s["unseen"]:
            ax[0].plot(f[m], a[m], lw=1.8, label=f"unseen {s['fault_bus']} ({s['oc']})")
        else:
            ax[0].plot(f[m], a[m], lw=0.8, color="tab:gray", alpha=0.6,
                       label="trained faults" if not any(
                           ln.get_label() == "trained faults" for ln in ax[0].lines) else None)
    ax[0].set_xlabel("frequency (Hz)")
    ax[0].set_ylabel("|FFT| of COI-referenced speed (pu)")
    ax[0].set_title("spectra, no DC: trained vs unseen faults", fontsize=9)
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=7)
    rows = [r for r in res["rows"] if "models" in r]
    x = np.arange(len(rows))
    w = 0.8 / max(1, len(res["models"]))
    for i, name in enumerate(res["models"]):
        ax[1].bar(x + (i - (len(res["models"]) - 1) / 2) * w,
                  [100 * r["models"][name]["spearman"] for r in rows], w, label=name)
    if ctx.case.case_id == "wecc179":
        ax[1].axhline(PAPER["corridor_spearman_pct"], color="k", ls="--", lw=1,
                      label=f"paper mean {PAPER['corridor_spearman_pct']} %")
    ax[1].set_xticks(x, [f"{r['oc']} f{r['fault_bus']}" for r in rows], fontsize=8)
    ax[1].set_ylabel("Spearman predicted vs simulated TA (%)")
    ax[1].set_title("unseen faults: ranking of every combination", fontsize=9)
    ax[1].grid(True, axis="y", alpha=0.3)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ctx.out / "c_generalisation.png", dpi=110)
    plt.close(fig)


def render_c(res: dict, ctx_info: dict) -> list[str]:
    L = [f"Unseen fault buses {res['gen_faults']} simulated with the batch engine (every "
         "combination); each model ranks the combinations from the simulated y01/y02.", ""]
    if res.get("corridor"):
        c = res["corridor"]
        other = c["mean_spearman_other_dataset_faults"]
        L.append(f"Corridor model: the shipped model's configuration retrained for {c['epochs']} "
                 f"epochs on faults {c['train_faults']} only ({c['n_train_events']} events), as "
                 "in the paper; its mean Spearman on the dataset's other faults: "
                 f"{'n/a' if other is None else f'{100 * other:.1f} %'}.")
        L.append("")
    L += ["| OC | fault | model | Spearman | DIC pick / best | regret | red. vs no DC | vs fixed "
          "| MAPE |", "|---|---|---|---:|---|---:|---:|---:|---:|"]
    for r in res["rows"]:
        if "models" not in r:
            L.append(f"| {r['oc']} | {r['fault_bus']} | - | failed: {r['error']} | | | | | |")
            continue
        for name, m in r["models"].items():
            L.append(f"| {r['oc']} | {r['fault_bus']} | {name} | {100 * m['spearman']:.1f} % | "
                     f"{m['pick']} / {r['best']} | {m['regret_pct']:.1f} % | "
                     f"{m['red_pct']:+.1f} % | {m['vs_fixed_pct']:+.1f} % | {m['mape_pct']:.1f} % |")
    L.append("")
    for name, s in res["summary"].items():
        L.append(f"- {name}: mean Spearman **{100 * s['mean_spearman']:.1f} %** over {s['n']} "
                 f"unseen events (paper: {PAPER['corridor_spearman_pct']} % on 28, 27, 6), "
                 f"picks the best in {s['top1']}, mean regret {s['mean_regret_pct']:.1f} %.")
    un = [s for s in res["spectra"] if s["unseen"]]
    if un:
        L.append("- Spectra (no DC, COI-referenced speeds): " + "; ".join(
            f"fault {s['fault_bus']} peak {s['f_peak']:.2f} Hz, closest trained fault "
            f"{s['closest_trained']} (cosine {s['cosine']:.2f})" for s in un) + ".")
        tr = [s["f_peak"] for s in res["spectra"] if not s["unseen"]]
        if tr:
            L.append(f"- Trained faults' peaks: {min(tr):.2f}–{max(tr):.2f} Hz.")
    L += ["", "![generalisation](c_generalisation.png)"]
    return L


# ------------------------------------------------------------------------------------------------
# d. learning curve


def section_d(ctx: Context) -> dict:
    from tac.learn.commands import learning_curve
    from tac.learn.data import EventTable
    from tac.learn.report import plot_curve
    from tac.learn.training import TrainConfig

    cfg = ctx.cfg
    table = EventTable.from_dataset(ctx.ds)
    ocs = sorted(set(table.ocs), key=_oc_key)
    if len(ocs) < 3:
        raise ConfigError(f"--data {cfg.data}: the learning curve needs at least 3 OCs, has {ocs}")
    if cfg.lc_test_ocs:
        test_ocs = [v.strip() for v in cfg.lc_test_ocs.split(",") if v.strip()]
        bad = [o for o in test_ocs if o not in ocs]
        if bad:
            raise ConfigError(f"--lc-test-ocs: {bad} not in the dataset ({ocs})")
    else:
        n = max(1, round(len(ocs) / 4))
        test_ocs = sorted(np.random.default_rng(cfg.seed).choice(ocs, n, replace=False).tolist(),
                          key=_oc_key)
    is_test = np.array([o in test_ocs for o in table.ocs])
    train_idx, test_idx = np.nonzero(~is_test)[0], np.nonzero(is_test)[0]
    n_train = len(set(ocs) - set(test_ocs))
    counts = _ints(cfg.lc_counts, "--lc-counts") if cfg.lc_counts else \
        sorted(set(list(range(2, n_train + 1, 2)) + [n_train]))
    tc = TrainConfig(**ctx.model.info.get("config", {}))
    tc = tc.model_copy(update={"epochs": cfg.lc_epochs})
    fixed = list(ctx.case.spec.fixed_set) or None
    curve = learning_curve(table, train_idx, test_idx, tc, counts, cfg.seed, fixed, cfg.progress)
    fig = plot_curve(ctx.out, curve)
    (ctx.out / fig).replace(ctx.out / "d_learning_curve.png")
    return {"test_ocs": test_ocs, "n_train_ocs": n_train, "epochs": cfg.lc_epochs,
            "config": tc.label(), "curve": curve, "figures": ["d_learning_curve.png"]}


def render_d(res: dict, ctx_info: dict) -> list[str]:
    L = [f"The shipped model's configuration ({res['config']}) retrained for {res['epochs']} epochs "
         f"on the events of the first n of {res['n_train_ocs']} training OCs (seeded order); all "
         f"evaluated on the events of the held-out OCs {res['test_ocs']} "
         "(`tac.learn.commands.learning_curve`, as `tac evaluate --learning-curve`).", "",
         "| training OCs | events | MAPE | Spearman | top-1 | regret |", "|---:|---:|---:|---:|---:|---:|"]
    for c in res["curve"]:
        L.append(f"| {c['n_ocs']} | {c['n_train_events']} | {100 * c['mean_mape']:.1f} % | "
                 f"{c['mean_spearman']:.3f} | {100 * c['mean_top1']:.0f} % | "
                 f"{100 * c['mean_regret']:.1f} % |")
    L += ["", f"Paper: MAPE {PAPER['mape_vs_ocs']}.", "", "![learning curve](d_learning_curve.png)"]
    return L


# ------------------------------------------------------------------------------------------------
# e. delay robustness


def section_e(ctx: Context) -> dict:
    from tqdm import tqdm

    from tac.grid.batch import run_events
    from tac.grid.fault import Fault

    cfg, sp = ctx.cfg, ctx.case.spec
    taus = _floats(cfg.delays, "--delays")
    bad = [t for t in taus if not 0 <= t < sp.t_end - sp.t_clear]
    if bad:
        raise ConfigError(f"--delays: {bad} outside [0, t_end - t_clear)")
    nc = all_combos(ctx.n_c)
    rows = []
    for oc in tqdm(ctx.oc_set(cfg.delay_ocs, "--delay-ocs"), desc="e: delays",
                   disable=not cfg.progress):
        evs = [ctx.event(oc, b) for b in ctx.faults(oc)]
        faults = [Fault(**ev.fault) for ev in evs]
        dic = [ctx.coord.decide(ev.y0).code for ev in evs]
        uniq = sorted(set(dic))
        plant = ctx.plant(oc)
        ref_codes = list(dict.fromkeys([0, ctx.fixed_code] + uniq))
        ref = run_events(plant, faults, nc[ref_codes], t_switch=sp.t_switch, raise_pre=False)
        per_tau = {}
        for tau in taus:
            per_tau[tau] = run_events(plant, faults, nc[uniq], t_switch=sp.t_clear + tau,
                                      raise_pre=False)
        for i, ev in enumerate(evs):
            S_none = float(ref[i].S[ref_codes.index(0)])
            S_fc = float(ref[i].S[ref_codes.index(ctx.fixed_code)])
            S_dic_nominal = float(ref[i].S[ref_codes.index(dic[i])])
            d = {f"{tau:g}": float(per_tau[tau][i].S[uniq.index(dic[i])]) for tau in taus}
            rows.append({"oc": oc, "fault_bus": ev.bus, "dic": dic[i], "S_none": S_none,
                         "S_fixed": S_fc, "S_dic_t_switch": S_dic_nominal, "S_dic": d,
                         "S_loss": S_none})
    summ = {}
    for tau in taus:
        k = f"{tau:g}"
        v = [r for r in rows if np.isfinite(r["S_dic"][k])]
        summ[k] = {
            "mean_vs_fixed_pct": float(np.mean([100 * (1 - r["S_dic"][k] / r["S_fixed"])
                                                for r in v])),
            "mean_vs_none_pct": float(np.mean([100 * (1 - r["S_dic"][k] / r["S_none"])
                                               for r in v])),
            "worse_than_fixed": int(sum(r["S_dic"][k] > r["S_fixed"] for r in v)),
            "worse_than_none": int(sum(r["S_dic"][k] > r["S_none"] for r in v)), "n": len(v)}
    summ["loss"] = {"mean_vs_fixed_pct": float(np.mean([100 * (1 - r["S_none"] / r["S_fixed"])
                                                         for r in rows])),
                    "mean_vs_none_pct": 0.0,
                    "worse_than_fixed": int(sum(r["S_none"] > r["S_fixed"] for r in rows)),
                    "worse_than_none": 0, "n": len(rows)}
    res = {"taus": taus, "rows": rows, "summary": summ, "t_switch": sp.t_switch,
           "t_clear": sp.t_clear, "figures": ["e_delay.png"]}
    _plot_e(ctx, res)
    return res


def _plot_e(ctx: Context, res: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    taus = res["taus"]
    s = res["summary"]
    ax[0].plot(taus, [s[f"{t:g}"]["mean_vs_fixed_pct"] for t in taus], "o-",
               label="ours: DIC at t_clear + tau")
    ax[0].axhline(s["loss"]["mean_vs_fixed_pct"], color="tab:red", ls=":",
                  label="ours: communication loss (no DC)")
    if ctx.case.case_id == "wecc179":
        pt = PAPER["delay_vs_fc_pct"]
        ax[0].plot(list(pt), list(pt.values()), "s--", color="k", label="paper")
    ax[0].axhline(0, color="k", lw=0.6)
    ax[0].set_xlabel("delay tau after fault clearing (s)")
    ax[0].set_ylabel("mean TA reduction vs fixed set (%)")
    ax[0].set_title("delay robustness (offline, batch engine)", fontsize=9)
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=7)
    rows = res["rows"]
    x = np.arange(len(rows))
    w = 0.8 / (len(taus) + 1)
    for i, t in enumerate(taus):
        ax[1].bar(x + (i - len(taus) / 2) * w,
                  [100 * (1 - r["S_dic"][f"{t:g}"] / r["S_fixed"]) for r in rows], w,
                  label=f"DIC, tau {t:g} s")
    ax[1].bar(x + (len(taus) / 2) * w, [100 * (1 - r["S_none"] / r["S_fixed"]) for r in rows], w,
              label="loss (no DC)", color="tab:gray")
    ax[1].axhline(0, color="k", lw=0.6)
    ax[1].set_xticks(x, [f"{r['oc']} f{r['fault_bus']}" for r in rows], fontsize=7, rotation=45)
    ax[1].set_ylabel("TA reduction vs fixed set (%)")
    ax[1].set_title("per event", fontsize=9)
    ax[1].grid(True, axis="y", alpha=0.3)
    ax[1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(ctx.out / "e_delay.png", dpi=110)
    plt.close(fig)


def render_e(res: dict, ctx_info: dict) -> list[str]:
    L = [f"Each event re-simulated with the batch engine: DIC's combination switched at t_clear + "
         f"tau (t_clear = {res['t_clear']} s), communication loss = nothing switched (no DC), the "
         f"fixed set switched at t_switch = {res['t_switch']} s; {len(res['rows'])} events.", "",
         "| scheme | mean red. vs fixed set | vs no DC | worse than fixed | worse than no DC "
         "| paper (vs fixed set) |", "|---|---:|---:|---:|---:|---|"]
    wecc = ctx_info["case"] == "wecc179"
    for k, s in res["summary"].items():
        name = "communication loss (no DC)" if k == "loss" else f"DIC, tau = {k} s"
        p = "-"
        if wecc and k != "loss" and float(k) in PAPER["delay_vs_fc_pct"]:
            p = f"{PAPER['delay_vs_fc_pct'][float(k)]} %"
        if wecc and k == "loss":
            p = PAPER["delay_loss"]
        L.append(f"| {name} | {s['mean_vs_fixed_pct']:+.1f} % | {s['mean_vs_none_pct']:+.1f} % | "
                 f"{s['worse_than_fixed']}/{s['n']} | {s['worse_than_none']}/{s['n']} | {p} |")
    L += ["", "![delay](e_delay.png)"]
    return L


# ------------------------------------------------------------------------------------------------
# f. decision time


def section_f(ctx: Context) -> dict:
    import platform

    import torch

    y0s = np.stack([ev.y0 for ev in ctx.events.values()])
    n = max(10, ctx.cfg.n_decide)
    for i in range(20):
        ctx.coord.decide(y0s[i % len(y0s)])
    wall, inf = [], []
    for i in range(n):
        t0 = time.perf_counter()
        d = ctx.coord.decide(y0s[i % len(y0s)])
        wall.append((time.perf_counter() - t0) * 1e3)
        inf.append(d.inference_ms)
    w = np.asarray(wall)
    res = {"n": n, "n_combos": 2**ctx.n_c, "p50_ms": float(np.percentile(w, 50)),
           "p99_ms": float(np.percentile(w, 99)), "mean_ms": float(w.mean()),
           "max_ms": float(w.max()), "threads": torch.get_num_threads(),
           "cpu": platform.processor() or platform.machine(), "method": d.method,
           "params": int(sum(p.numel() for p in ctx.model.net.parameters())), "figures": []}
    return res


def render_f(res: dict, ctx_info: dict) -> list[str]:
    return [f"`Coordinator.decide` (every one of the {res['n_combos']} combinations in one batch + "
            f"argmin, method {res['method']}, {res['params']} parameters), {res['n']} decisions on "
            f"the dataset's y0, CPU ({res['cpu']}), {res['threads']} torch thread:", "",
            "| | p50 | p99 | mean | max |", "|---|---:|---:|---:|---:|",
            f"| ours | {res['p50_ms']:.3f} ms | {res['p99_ms']:.3f} ms | {res['mean_ms']:.3f} ms | "
            f"{res['max_ms']:.3f} ms |",
            f"| paper ({PAPER['decision_setup']}) | | | {PAPER['decision_ms']:.0f} ms | |"]


# ------------------------------------------------------------------------------------------------
# g. differences


def section_g(results: dict, info: dict) -> dict:
    B: list[str] = []
    wecc = info["case"] == "wecc179"
    B.append(f"**System and data.** Ours: {info['case']} rebuilt in ANDES (public data) and "
             f"simulated by the {info['engine']} engine (dataset: {info['n_events']} events, "
             f"{info['n_combos']} combinations each, S integrated to t_end = {info['t_end']} s, "
             f"switching at t_a = {info['t_switch']} s); the paper: its wNAPS in DIgSILENT "
             "PowerFactory. Absolute TA values are not comparable (different machine data, "
             "inertia base, horizon and step size); reductions in % and orderings are.")
    st = info["model_structure"]
    members = st.get("members")
    if isinstance(members, list) and members:  # an ensemble: its size and one member's shape
        st = {"kind": f"ensemble of {len(members)}", **{k: v for k, v in members[0].items()
                                                       if k != "kind"}}
    net = ", ".join(f"{k} {v}" for k, v in st.items() if k not in ("n_features", "n_c"))
    B.append(f"**Approximator.** Ours: {net} ({info['model_params']} "
             "parameters, log-TA target + listwise ranking loss, Adam); the paper: an MLP of "
             "3-6 hidden layers of 3000-5000 units trained with SGD on MSE.")
    a = results.get("a")
    if a:
        s = a["summary_all"]
        for r in a["rows_paper"]:
            red = r["reduction_pct"]
            p = PAPER["ta"].get(r["fault_bus"], {}) if wecc else {}
            txt = (f"Fault {r['fault_bus']}: DIC {red['DIC']:+.1f} % vs no DC"
                   + (f" (paper {p['DIC'][1]:+.1f} %)" if "DIC" in p else "")
                   + f", fixed set {red['fixed set']:+.1f} %"
                   + (f" (paper {p['fixed set'][1]:+.1f} %)" if "fixed set" in p else ""))
            if "MBC" in red:
                txt += f", MBC {red['MBC']:+.1f} %" + (f" (paper {p['MBC'][1]:+.1f} %)"
                                                       if "MBC" in p else "")
            txt += f", best {red['best']:+.1f} %."
            if r["S"]["DIC"] > r["S"]["fixed set"]:
                txt += " **DIC does not beat the fixed set here.**"
            if "MBC" in r["S"] and r["S"]["DIC"] > r["S"]["MBC"]:
                txt += " **MBC beats DIC here.**"
            B.append(txt)
        n = s["n"]
        B.append(f"Over every event ({n}): DIC is no worse than the fixed set in "
                 f"{s['dic_beats_fixed']}/{n} and picks the best in {s['dic_top1']}/{n} (mean "
                 f"regret {s['dic_mean_regret_pct']:.1f} %, max {s['dic_max_regret_pct']:.1f} %)"
                 f"; the fixed set is worse than no DC in {s['fixed_worse_than_none']}/{n} events"
                 f" and DIC in {s['dic_worse_than_none']}/{n}.")
        lose = [r for r in a["rows_base"] if r["S"]["DIC"] > r["S"]["fixed set"] * (1 + 1e-12)]
        if lose:
            B.append("DIC loses to the fixed set at the base OC for faults "
                     + ", ".join(str(r["fault_bus"]) for r in lose) + ".")
        sm = a.get("summary_mbc_events") or {}
        if "n_mbc" in sm:
            B.append(f"MBC (eq. 3 on the linearised plant, TAS switching law) picks the best in "
                     f"{sm['mbc_top1']}/{sm['n_mbc']} events (mean regret "
                     f"{sm['mbc_mean_regret_pct']:.1f} % against DIC's "
                     f"{sm['dic_mean_regret_pct']:.1f} %); DIC is no worse than MBC in "
                     f"{sm['dic_beats_mbc']}/{sm['n_mbc']}. MBC's law uses first-order sensitivities "
                     "at all-off on a linearised plant, so it can miss interactions between DCs "
                     "and the nonlinearity of large faults; DIC learns from the simulations.")
        if a.get("model_split") == "none":
            B.append("The shipped model saw every dataset event in training, so section a "
                     "measures fit and the optimiser, not generalisation (see c, d).")
    b = results.get("b")
    if b:
        for c in b["cases"]:
            t = (f"{c['label']} ({c['oc']}, fault {c['fault_bus']}): DIC's pick ranks "
                 f"{c['rank_dic']} of {c['n_valid']} (regret {c['row']['dic_regret_pct']:.1f} %)")
            if c.get("paper"):
                t += f"; paper: {c['paper']}"
            B.append(t + ".")
    c = results.get("c")
    if c:
        for name, s in c["summary"].items():
            B.append(f"Unseen faults, {name}: mean Spearman {100 * s['mean_spearman']:.1f} % "
                     f"(paper {PAPER['corridor_spearman_pct']} %), mean regret "
                     f"{s['mean_regret_pct']:.1f} %."
                     + (" Below the paper's ranking quality." if 100 * s["mean_spearman"]
                        < PAPER["corridor_spearman_pct"] else ""))
    d = results.get("d")
    if d and d["curve"]:
        cv = d["curve"]
        first, last = cv[0], cv[-1]
        six = [x for x in cv if x["n_ocs"] <= 6]
        txt = (f"MAPE {100 * first['mean_mape']:.1f} % with {first['n_ocs']} OCs -> "
               f"{100 * last['mean_mape']:.1f} % with {last['n_ocs']}")
        if six and six[-1] is not last:
            txt += (f" ({100 * six[-1]['mean_mape']:.1f} % at {six[-1]['n_ocs']}; paper: "
                    f"{PAPER['mape_vs_ocs']})")
        B.append(txt + f"; curve runs use {d['epochs']} epochs, fewer than the shipped model.")
    e = results.get("e")
    if e:
        s = e["summary"]
        parts = [f"tau {k} s {v['mean_vs_fixed_pct']:+.1f} %" for k, v in s.items() if k != "loss"]
        B.append("Delay (mean TA reduction vs the fixed set): " + ", ".join(parts)
                 + f"; communication loss {s['loss']['mean_vs_fixed_pct']:+.1f} %"
                 + (" (paper: 41.4 % at 149 ms, 23.8 % at 2 s)." if wecc else "."))
        worst = [k for k, v in s.items() if k != "loss" and v["worse_than_fixed"]]
        if worst:
            B.append("With delay, DIC is worse than the fixed set in some events at tau = "
                     + ", ".join(f"{k} s ({s[k]['worse_than_fixed']}/{s[k]['n']})" for k in worst)
                     + ": the chosen combination was optimal for switching at t_a = "
                     f"{e['t_switch']} s, not later.")
    f = results.get("f")
    if f:
        B.append(f"Decision time p99 {f['p99_ms']:.2f} ms on one CPU thread against the paper's "
                 f"{PAPER['decision_ms']:.0f} ms mean on a GPU: a much smaller network, evaluated "
                 "with the combination embeddings pre-computed.")
    return {"bullets": B, "figures": []}


def render_g(res: dict, ctx_info: dict) -> list[str]:
    return [f"- {b}" for b in res["bullets"]]


# ------------------------------------------------------------------------------------------------
# driver

RUN = {"a": section_a, "b": section_b, "c": section_c, "d": section_d, "e": section_e,
       "f": section_f}
RENDER = {"a": render_a, "b": render_b, "c": render_c, "d": render_d, "e": render_e,
          "f": render_f, "g": render_g}


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def _info(ctx: Context) -> dict:
    m = ctx.model
    return {"case": ctx.case.case_id, "case_hash": ctx.case.hash, "data": str(ctx.cfg.data),
            "model": str(ctx.cfg.model), "model_id": m.model_id, "engine": ctx.ds.meta.engine,
            "n_events": len(ctx.events), "n_combos": 2**ctx.n_c, "t_end": ctx.ds.meta.t_end,
            "t_switch": ctx.ds.meta.t_switch, "fixed_set": list(ctx.case.spec.fixed_set),
            "dc_ids": list(ctx.case.dc_ids), "model_structure": m.net.structure(),
            "model_params": int(sum(p.numel() for p in m.net.parameters())),
            "model_split": m.info.get("split", "?")}


def write_readme(ctx: Context) -> Path:
    results = {}
    for s in SECTIONS:
        p = ctx.out / "results" / f"{s}.json"
        if p.is_file():
            results[s] = json.loads(p.read_text())
    info = _info(ctx)
    if "g" in results or "g" in ctx.cfg.section_list():
        results["g"] = {**section_g({k: v for k, v in results.items() if k != "g"}, info),
                        "command": ctx.cfg.command("g"), "created": _now()}
        (ctx.out / "results" / "g.json").write_text(json.dumps(results["g"], indent=1))
    L = [f"# The paper's experiments on {info['case']}", "",
         "Reproduction of the experiments of Zelaya-Arrazabal et al., *Coordination of Damping "
         "Controllers: A Novel Data-Informed Approach for Adaptability*, on our system, with the "
         "paper's numbers beside ours (theirs: PowerFactory, wNAPS; see docs/PAPER.md).", "",
         f"- case `{info['case']}` (hash {info['case_hash'][:12]}), DCs {info['dc_ids']}, fixed set "
         f"{info['fixed_set']}", f"- dataset `{info['data']}`: {info['n_events']} events x "
         f"{info['n_combos']} combinations, engine {info['engine']}, t_a = {info['t_switch']} s, "
         f"t_e = {info['t_end']} s",
         f"- model `{info['model']}` ({info['model_id']}, {info['model_params']} parameters, "
         f"trained with split `{info['model_split']}`)",
         f"- everything: `{ctx.cfg.command(','.join(SECTIONS))}`", ""]
    for s in SECTIONS:
        if s not in results:
            continue
        r = results[s]
        L += [f"## {s}. {SECTION_TITLES[s]}", "",
              f"Regenerate: `{r.get('command', ctx.cfg.command(s))}` ({r.get('created', '')}"
              + (f", {r['wall_s']:.0f} s" if "wall_s" in r else "") + ")", ""]
        L += RENDER[s](r, info)
        for fig in r.get("figures", []):
            if f"({fig})" not in "\n".join(L):
                L += ["", f"![{s}]({fig})"]
        L.append("")
    path = ctx.out / "README.md"
    path.write_text("\n".join(L))
    return path


def _now() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S")


def run_paper(cfg: PaperConfig) -> Path:
    """Run the selected sections, store their results and rebuild the README; returns its path."""
    sections = cfg.section_list()
    ctx = load_inputs(cfg)
    for s in sections:
        if s not in RUN:
            continue
        t0 = time.time()
        if cfg.progress:
            print(f"[paper] section {s}: {SECTION_TITLES[s]}", flush=True)
        res = RUN[s](ctx)
        res.update(command=cfg.command(s), created=_now(), wall_s=time.time() - t0)
        (ctx.out / "results" / f"{s}.json").write_text(
            json.dumps(res, indent=1, default=_json_default))
    return write_readme(ctx)
