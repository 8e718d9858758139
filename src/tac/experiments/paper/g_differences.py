"""g. Where we differ from the paper and why: bullets generated from the other sections' results.

Unlike the others this section runs on the stored results, not on the context: `report` calls
``run(results, info)`` whenever the README is rebuilt (DERIVED)."""

from __future__ import annotations

from .e_delay import AWARE, BEST, is_delay
from .reference import PAPER, paper_case
from .schemes import worse

TITLE = "Where we differ from the paper and why"
DERIVED = True


def _system(info: dict) -> str:
    src = f" (ANDES case `{info['andes_case']}`)" if info.get("andes_case") else ""
    return (f"**System and data.** Ours: {info['case']}{src} simulated by the {info['engine']} "
            f"engine (dataset: {info['n_events']} events, {info['n_combos']} combinations each, S "
            f"integrated to t_end = {info['t_end']} s, switching at t_a = {info['t_switch']} s); "
            f"the paper: {PAPER['system']}. Absolute TA values are not comparable (different "
            "machine data, inertia base, horizon and step size); reductions in % and orderings "
            "are.")


def _training(cfg: dict | None) -> str:
    """Loss and optimiser of the model's recorded training config ('' where none is recorded)."""
    if not cfg:
        return ""
    loss = "log-TA target + listwise ranking loss" if cfg.get("rank_weight", 0) > 0 else \
        "log-TA target, MSE"
    opt = {"adam": "AdamW", "sgd": "SGD"}.get(cfg.get("optimizer"), cfg.get("optimizer"))
    return f", {loss}, {opt}"


def _approximator(info: dict) -> str:
    st = info["model_structure"]
    members = st.get("members")
    if isinstance(members, list) and members:  # an ensemble: its size and one member's shape
        st = {"kind": f"ensemble of {len(members)}", **{k: v for k, v in members[0].items()
                                                       if k != "kind"}}
    net = ", ".join(f"{k} {v}" for k, v in st.items() if k not in ("n_features", "n_c"))
    return (f"**Approximator.** Ours: {net} ({info['model_params']} parameters"
            f"{_training(info.get('model_config'))}); the paper: {PAPER['approximator']}.")


def _a(a: dict, wecc: bool) -> list[str]:
    B = []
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
    s = a["summary_all"]
    n = s["n"]
    B.append(f"Over every event ({n}): DIC is no worse than the fixed set in "
             f"{s['dic_beats_fixed']}/{n} and picks the best in {s['dic_top1']}/{n} (mean "
             f"regret {s['dic_mean_regret_pct']:.1f} %, max {s['dic_max_regret_pct']:.1f} %)"
             f"; the fixed set is worse than no DC in {s['fixed_worse_than_none']}/{n} events"
             f" and DIC in {s['dic_worse_than_none']}/{n}.")
    lose = [r for r in a["rows_base"] if worse(r, "DIC", "fixed set")]
    if lose:
        B.append("DIC loses to the fixed set at the base OC for faults "
                 + ", ".join(str(r["fault_bus"]) for r in lose) + ".")
    sm = a.get("summary_mbc_events") or {}
    if "n_mbc" in sm:
        B.append(f"MBC (eq. 3 on the linearised plant, TAS switching law) picks the best in "
                 f"{sm['mbc_top1']}/{sm['n_mbc']} events (mean regret "
                 f"{sm['mbc_mean_regret_pct']:.1f} % against DIC's "
                 f"{sm['dic_mean_regret_pct']:.1f} %); DIC is no worse than MBC in "
                 f"{sm['dic_beats_mbc']}/{sm['n_mbc']}.")
    if a.get("model_split") == "none":
        B.append("The shipped model saw every dataset event in training, so section a "
                 "measures fit and the optimiser, not generalisation (see c, d).")
    return B


def _b(b: dict) -> list[str]:
    B = []
    for c in b["cases"]:
        t = (f"{c['label']} ({c['oc']}, fault {c['fault_bus']}): DIC's pick ranks "
             f"{c['rank_dic']} of {c['n_valid']} (regret {c['row']['dic_regret_pct']:.1f} %)")
        if c.get("paper"):
            t += f"; paper: {c['paper']}"
        B.append(t + ".")
    return B


def _c(c: dict) -> list[str]:
    ref = PAPER["corridor_spearman_pct"]
    return [f"Unseen faults, {name}: mean Spearman {100 * s['mean_spearman']:.1f} % "
            f"(paper {ref} %), mean regret {s['mean_regret_pct']:.1f} %."
            + (" Below the paper's ranking quality." if 100 * s["mean_spearman"] < ref else "")
            for name, s in c["summary"].items()]


def _epochs_vs_model(epochs: int, model_epochs: int | None) -> str:
    if model_epochs is None:
        return ""
    if epochs == model_epochs:
        return ", as many as the shipped model"
    return ", fewer than the shipped model" if epochs < model_epochs else \
        ", more than the shipped model"


def _d(d: dict, info: dict) -> list[str]:
    cv = d["curve"]
    first, last = cv[0], cv[-1]
    six = [x for x in cv if x["n_ocs"] <= 6]
    txt = (f"MAPE {100 * first['mean_mape']:.1f} % with {first['n_ocs']} OCs -> "
           f"{100 * last['mean_mape']:.1f} % with {last['n_ocs']}")
    if six and six[-1] is not last:
        txt += (f" ({100 * six[-1]['mean_mape']:.1f} % at {six[-1]['n_ocs']}; paper: "
                f"{PAPER['mape_vs_ocs']})")
    model_epochs = (info.get("model_config") or {}).get("epochs")
    return [txt + f"; curve runs use {d['epochs']} epochs"
            + _epochs_vs_model(d["epochs"], model_epochs) + "."]


def _tau(tau: float) -> str:
    return f"{1000 * tau:g} ms" if tau < 1 else f"{tau:g} s"


def _e(e: dict, wecc: bool) -> list[str]:
    s = e["summary"]
    parts = [f"tau {k} s {v['mean_vs_fixed_pct']:+.1f} %" for k, v in s.items() if is_delay(k)]
    paper = ", ".join(f"{v} % at {_tau(t)}" for t, v in PAPER["delay_vs_fc_pct"].items())
    B = ["Delay (mean TA reduction vs the fixed set): " + ", ".join(parts)
         + f"; communication loss {s['loss']['mean_vs_fixed_pct']:+.1f} %"
         + (f" (paper: {paper})." if wecc else ".")]
    worst = [k for k, v in s.items() if is_delay(k) and v["worse_than_fixed"]]
    if worst:
        B.append("With delay, DIC is worse than the fixed set in some events at tau = "
                 + ", ".join(f"{k} s ({s[k]['worse_than_fixed']}/{s[k]['n']})" for k in worst)
                 + f": DIC's pick is the model's argmin of S for switching at t_a = "
                 f"{e['t_switch']} s.")
    pre = s.get("fixed_pre")
    if pre:  # the baseline as deployed: the fixed set on from before the fault
        late = [k for k, v in s.items() if is_delay(k) and v["mean_vs_fixed_pre_pct"] < 0]
        B.append(f"The fixed set as deployed (on before the fault) reduces TA by "
                 f"{pre['mean_vs_none_pct']:+.1f} % vs no DC ({pre['mean_vs_fixed_pct']:+.1f} % "
                 "vs the paper's baseline, the fixed set switched at t_a); against it DIC "
                 + ("loses on the mean from tau = " + ", ".join(f"{k} s" for k in late)
                    if late else "wins on the mean at every delay") + ".")
    aware = {k[len(AWARE):]: v for k, v in s.items() if k.startswith(AWARE)}
    if aware and pre:
        gain = [f"tau {k} s {v['mean_vs_fixed_pre_pct']:+.1f} % (blind "
                f"{s[k]['mean_vs_fixed_pre_pct']:+.1f} %)" for k, v in aware.items() if k in s]
        lose = [k for k, v in aware.items() if v["mean_vs_fixed_pre_pct"] < 0]
        B.append("Delay-aware DIC (the switching delay as an input) against the fixed set on "
                 "before the fault: " + ", ".join(gain) + "; it "
                 + ("still loses on the mean at tau = " + ", ".join(f"{k} s" for k in lose)
                    if lose else "wins on the mean at every delay") + ".")
    best = {k[len(BEST):]: v for k, v in s.items() if k.startswith(BEST)}
    beaten = [k for k, v in best.items() if pre and v["mean_vs_fixed_pre_pct"] < 0]
    if beaten:
        B.append("Even the best combination for the delay (the oracle, every combination "
                 "simulated at that tau) loses on the mean to the fixed set on before the fault "
                 "at tau = " + ", ".join(f"{k} s ({best[k]['mean_vs_fixed_pre_pct']:+.1f} %)"
                                         for k in beaten)
                 + ": there, switching late costs more than any choice of DCs can win back.")
    return B


def _f(f: dict) -> list[str]:
    threads = f"{f['threads']} CPU thread" + ("s" if f["threads"] != 1 else "")
    return [f"Decision time p99 {f['p99_ms']:.2f} ms on {threads} against the paper's "
            f"{PAPER['decision_ms']:.0f} ms mean on a GPU ({f['params']} parameters, method "
            f"{f['method']})."]


def run(results: dict, info: dict) -> dict:
    """The bullets from the results of sections a-f present (keyed by section)."""
    wecc = paper_case(info["case"])
    B = [_system(info), _approximator(info)]
    if results.get("a"):
        B += _a(results["a"], wecc)
    if results.get("b"):
        B += _b(results["b"])
    if results.get("c"):
        B += _c(results["c"])
    d = results.get("d")
    if d and d["curve"]:
        B += _d(d, info)
    if results.get("e"):
        B += _e(results["e"], wecc)
    if results.get("f"):
        B += _f(results["f"])
    return {"bullets": B, "figures": []}


def render(res: dict, info: dict) -> list[str]:
    return [f"- {b}" for b in res["bullets"]]
