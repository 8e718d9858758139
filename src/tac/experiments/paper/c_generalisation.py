"""c. Generalisation to unseen fault buses: ranking quality, regret, spectra; a corridor model."""

from __future__ import annotations

import numpy as np

from tac.combos import all_combos, combo_codes
from tac.errors import ConfigError

from . import plots
from .config import CASE_DEFAULTS, ints
from .context import Context
from .reference import PAPER, paper_case
from .spectra import add_similarity, coi_spectrum

TITLE = "Generalisation to unseen faults"
FIGURE = "c_generalisation.png"


def _gen_faults(ctx: Context) -> list[int]:
    cfg = ctx.cfg
    gen = ints(cfg.gen_faults, "--gen-faults") if cfg.gen_faults else \
        list(ctx.case.spec.generalisation_fault_buses)
    if not gen:
        raise ConfigError(f"case {ctx.case.case_id}: no generalisation_fault_buses and no "
                          "--gen-faults")
    return gen


def _corridor_faults(ctx: Context, trained: list[int]) -> list[int]:
    """--gen-train-faults: '' / auto = the case's default (those in the dataset), none = []."""
    spec = ctx.cfg.gen_train_faults
    if spec.lower() in ("", "auto"):
        return [f for f in CASE_DEFAULTS.get(ctx.case.case_id, {}).get("gen_train_faults", [])
                if f in trained]
    if spec.lower() == "none":
        return []
    return ints(spec, "--gen-train-faults")


def _models(ctx: Context, trained: list[int]) -> tuple[dict, dict | None]:
    """The shipped model and, with corridor faults, one retrained on those faults only."""
    from tac.learn.data import EventTable
    from tac.learn.studies import retrain_config, train_on_faults

    models = {"shipped model": ctx.model}
    gtf = _corridor_faults(ctx, trained)
    if not gtf:
        return models, None
    cfg = retrain_config(ctx.model, epochs=ctx.cfg.lc_epochs, seed=ctx.cfg.seed)
    m, info = train_on_faults(EventTable.from_dataset(ctx.ds), gtf, cfg, ctx.cfg.progress,
                              desc="c: corridor model", what="--gen-train-faults")
    models[f"corridor model (faults {','.join(map(str, gtf))})"] = m
    return models, info


def _event_row(ctx: Context, oc: str, bus: int, r, models: dict, coords: dict) -> dict:
    """Each model's Spearman, pick, regret, reductions and MAPE on one simulated unseen event."""
    from tac.learn.metrics import spearman

    if not np.isfinite(r.S).any():
        return {"oc": oc, "fault_bus": bus, "error": r.info.get("error", "failed")}
    S = np.full(2**ctx.n_c, np.nan)
    S[combo_codes(r.combos)] = r.S
    y0 = np.concatenate([r.y01, r.y02])
    row = {"oc": oc, "fault_bus": bus, "S_none": float(S[0]),
           "S_fixed": float(S[ctx.fixed_code]), "best": int(np.nanargmin(S)),
           "S_best": float(np.nanmin(S)), "models": {}}
    for name, co in coords.items():
        d = co.decide(y0)
        Sh = models[name].predict_S(y0, all_combos(ctx.n_c))[0]
        row["models"][name] = {
            "spearman": spearman(Sh, S), "pick": d.code, "S_pick": float(S[d.code]),
            "regret_pct": float(100 * (S[d.code] / np.nanmin(S) - 1)),
            "red_pct": float(100 * (1 - S[d.code] / S[0])),
            "vs_fixed_pct": float(100 * (1 - S[d.code] / S[ctx.fixed_code])),
            "mape_pct": float(100 * np.nanmean(np.abs(Sh - S) / S)),
        }
    return row


def _spectra(ctx: Context, oc: str, plant, trained: list[int], gen: list[int]) -> list[dict]:
    """No-DC spectra of every trained and unseen fault at this OC."""
    from tac.grid.batch import run_events

    buses = [b for b in trained if b in plant.model.fault_buses] + list(gen)
    sr = run_events(plant, buses, np.zeros((1, ctx.n_c), np.uint8), keep_speeds=True,
                    raise_pre=False)
    H = np.asarray(plant.model.H, float)
    out = []
    for bus, r in zip(buses, sr, strict=True):
        if "speed" not in r.info:
            continue
        f, a = coi_spectrum(r.info["t_speed"], r.info["speed"][0], H, ctx.case.spec.t_clear)
        out.append({"oc": oc, "fault_bus": bus, "unseen": bus in gen,
                    "f": f.tolist(), "amp": a.tolist()})
    return out


def _summary(rows: list[dict], name: str) -> dict:
    ok = [r for r in rows if "models" in r]
    return {
        "mean_spearman": float(np.nanmean([r["models"][name]["spearman"] for r in ok] or [np.nan])),
        "mean_regret_pct": float(np.nanmean([r["models"][name]["regret_pct"] for r in ok]
                                            or [np.nan])),
        "top1": int(sum(r["models"][name]["pick"] == r["best"] for r in ok)),
        "n": len(ok)}


def run(ctx: Context) -> dict:
    from tqdm import tqdm

    from tac.coordinate import Coordinator
    from tac.grid.batch import run_events

    cfg = ctx.cfg
    gen = _gen_faults(ctx)
    trained = sorted(ctx.faults())
    models, corridor_info = _models(ctx, trained)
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
        rows += [_event_row(ctx, oc, bus, r, models, coords)
                 for bus, r in zip(gen, res, strict=True)]
        spectra += _spectra(ctx, oc, plant, trained, gen)
    add_similarity(spectra)
    res = {"gen_faults": gen, "rows": rows, "spectra": spectra, "corridor": corridor_info,
           "models": list(models), "figures": [FIGURE]}
    res["summary"] = {name: _summary(rows, name) for name in models}
    _plot(ctx, res)
    return res


def _plot(ctx: Context, res: dict) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2))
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
    if paper_case(ctx.case.case_id):
        ax[1].axhline(PAPER["corridor_spearman_pct"], color="k", ls="--", lw=1,
                      label=f"paper mean {PAPER['corridor_spearman_pct']} %")
    plots.label_bars(ax[1], [f"{r['oc']} f{r['fault_bus']}" for r in rows],
                     "Spearman predicted vs simulated TA (%)",
                     "unseen faults: ranking of every combination")
    plots.save(fig, ctx.out / FIGURE)


def _corridor_line(c: dict, wecc: bool) -> str:
    other = c["mean_spearman_other_dataset_faults"]
    as_paper = wecc and sorted(c["train_faults"]) == sorted(PAPER["corridor"]["train"])
    return (f"Corridor model: the shipped model's configuration retrained for {c['epochs']} "
            f"epochs on faults {c['train_faults']} only ({c['n_train_events']} events)"
            + (", as in the paper" if as_paper else "") + "; its mean Spearman on the dataset's "
            f"other faults: {'n/a' if other is None else f'{100 * other:.1f} %'}.")


def render(res: dict, info: dict) -> list[str]:
    L = [f"Unseen fault buses {res['gen_faults']} simulated with the batch engine (every "
         "combination); each model ranks the combinations from the simulated y01/y02.", ""]
    if res.get("corridor"):
        L += [_corridor_line(res["corridor"], paper_case(info["case"])), ""]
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
    paper_test = ", ".join(map(str, PAPER["corridor"]["test"]))
    for name, s in res["summary"].items():
        L.append(f"- {name}: mean Spearman **{100 * s['mean_spearman']:.1f} %** over {s['n']} "
                 f"unseen events (paper: {PAPER['corridor_spearman_pct']} % on {paper_test}), "
                 f"picks the best in {s['top1']}, mean regret {s['mean_regret_pct']:.1f} %.")
    un = [s for s in res["spectra"] if s["unseen"]]
    if un:
        L.append("- Spectra (no DC, COI-referenced speeds): " + "; ".join(
            f"fault {s['fault_bus']} peak {s['f_peak']:.2f} Hz, closest trained fault "
            f"{s['closest_trained']} (cosine {s['cosine']:.2f})" for s in un) + ".")
        tr = [s["f_peak"] for s in res["spectra"] if not s["unseen"]]
        if tr:
            L.append(f"- Trained faults' peaks: {min(tr):.2f}–{max(tr):.2f} Hz.")
    L += ["", f"![generalisation]({FIGURE})"]
    return L
