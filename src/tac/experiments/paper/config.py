"""PaperConfig (one field per CLI flag), the section registry and the flag parsers."""

from __future__ import annotations

import shlex
from dataclasses import dataclass, fields

from tac.errors import ConfigError

# section key -> module of this package, in report order (see the package docstring)
SECTION_MODULES = {"a": "a_schemes", "b": "b_cases", "c": "c_generalisation",
                   "d": "d_learning_curve", "e": "e_delay", "f": "f_decision_time",
                   "g": "g_differences", "h": "h_designs",
                   "i": "i_interaction"}
SECTIONS = tuple(SECTION_MODULES)
# per-case defaults: the paper's faults / cases exist only on WECC-179
CASE_DEFAULTS = {
    "wecc179": {"faults_a": [157, 69], "cases_b": [("OC2", 107), ("OC10", 154), ("OC6", 85)],
                "gen_train_faults": [13, 7],
                "heldout_model": "models/wecc179/eval/ocs-OC6-OC10/structured-ens5",
                "delay_model": "models/wecc179/delay-aware"},
}
DELAYS = (0.149, 0.5, 1.0, 2.0)


@dataclass
class PaperConfig:
    case: str
    data: str
    model: str
    out: str
    sections: str = ",".join(SECTIONS)
    mbc: bool = True
    mbc_ocs: str = "all"  # base | all | OC1,OC2 (events whose MBC pick is computed)
    mbc_linearisation: str = "batch"  # batch | andes (tac.mbc.linear)
    faults_a: str = ""  # comma list; default: the paper's (157, 69) on WECC, else 2 dataset faults
    cases_b: str = ""  # OC:bus,...; default: the paper's 3 cases on WECC, else 3 picked events
    gen_faults: str = ""  # default case.spec.generalisation_fault_buses
    gen_ocs: str = "base"
    gen_train_faults: str = ""  # corridor model trained on these faults ("none" = skip)
    lc_epochs: int = 60
    lc_counts: str = ""  # default 2, 4, ..., all training OCs
    lc_test_ocs: str = ""  # names, or a count of seeded picks; default a seeded quarter of the OCs
    lc_data: str = ""  # default --data; e.g. a data set of sampled OCs (tac data generate --random-ocs)
    delays: str = ",".join(f"{d:g}" for d in DELAYS)
    delay_ocs: str = "base"
    delay_faults: str = ""  # section e: fault buses (default every fault of those OCs)
    delay_model: str = ""  # section e: a delay-aware model (default per case, if it exists)
    n_decide: int = 1000
    heldout_model: str = ""  # section h: a model trained without some OCs (default per case)
    compare: str = ""  # sections h, i: other reports (of other DC designs), comma separated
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


def ints(text: str, what: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ConfigError(f"{what} {text!r}: expected comma-separated bus numbers") from exc


def floats(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ConfigError(f"{what} {text!r}: expected comma-separated numbers") from exc


def cases(text: str) -> list[tuple[str, int]]:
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
