"""The PMU impairment scenarios, one list for the closed-loop fault campaign (`tac experiment
faults`, tac_tools.experiment_faults) and the offline evaluation (`tac validate impairments`,
tac.experiments.impairments).

A scenario is a list of impairments, each of one kind on a set of PMUs:

* ``loss``: random loss, ``rate`` = probability per sample;
* ``bursts``: Gilbert-Elliott loss bursts (``rate`` = P(good -> bad) per sample, mean burst
  ``burst_len`` samples, every sample of a burst lost);
* ``skew``: clock skew of ``rate`` s, random sign per PMU;
* ``nan``: NaN on ``rate`` of the values;
* ``dead``: the PMU delivers nothing (the whole event);
* ``stuck``: the PMU repeats the values it measured at ``from_s`` (s) from then on.

PMUs: ``all``, ``third`` (a third of them, drawn), ``one_gen`` (one PMU on a generator bus of
y02, drawn), ``one_tie`` (one PMU that meters a tie-line of y01, drawn), or a list of PMU ids of
the case. Draws come from ``numpy.random.default_rng(seed)`` in impairment order (the campaign
passes ``seed + fault bus``), so a scenario picks the same PMUs for an event everywhere.

A scenario file (YAML or JSON) is ``{scenarios: [{name, what, impairments: [...]}, ...]}``;
it is validated at load (:func:`load_scenarios`): an unknown impairment, a negative rate, a PMU
id that is not the case's is refused, named, before anything runs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from tac.config import parse_config, read_yaml
from tac.errors import ConfigError

__all__ = ["KINDS", "SELECTIONS", "Impairment", "PmuScenario", "ScenarioFile", "SCENARIOS",
           "load_scenarios", "check_case"]

KINDS = ("loss", "bursts", "skew", "nan", "dead", "stuck")
SELECTIONS = ("all", "third", "one_gen", "one_tie")


class Impairment(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: str
    rate: float = Field(0.0, description="loss / NaN probability, burst entry probability, "
                                         "skew (s)")
    pmus: str | list[str] = "all"
    burst_len: float = Field(10.0, ge=1.0, description="bursts: mean length, samples")
    from_s: float = Field(1.0, ge=0.0, description="stuck: from this sim time on")

    @field_validator("kind")
    @classmethod
    def _kind(cls, v: str) -> str:
        if v not in KINDS:
            raise ValueError(f"unknown impairment {v!r}; known: {', '.join(KINDS)}")
        return v

    @field_validator("rate")
    @classmethod
    def _rate(cls, v: float) -> float:
        if not v >= 0.0:
            raise ValueError(f"rate {v!r} is negative (or not a number): rates are >= 0")
        return v

    @field_validator("pmus")
    @classmethod
    def _pmus(cls, v: str | list[str]) -> str | list[str]:
        if isinstance(v, str) and v not in SELECTIONS:
            raise ValueError(f"pmus {v!r}: one of {', '.join(SELECTIONS)} or a list of PMU ids")
        if isinstance(v, list) and not v:
            raise ValueError("pmus: an empty list")
        return v

    def check(self) -> None:
        if self.kind in ("loss", "nan") and self.rate > 1.0:
            raise ValueError(f"{self.kind}: rate {self.rate} is a probability (<= 1)")
        if self.kind == "bursts" and self.rate > 1.0:
            raise ValueError(f"bursts: rate {self.rate} is a probability (<= 1)")


class PmuScenario(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    what: str = ""
    impairments: list[Impairment] = Field(default_factory=list)

    @field_validator("impairments")
    @classmethod
    def _each(cls, v: list[Impairment]) -> list[Impairment]:
        for imp in v:
            imp.check()
        return v

    def fleet(self, case, seed: int) -> dict:
        """The plant's PMU impairment config (tac.runtime.plant.fleet_configs) for one event."""
        check_case(self, case)
        rng = np.random.default_rng(seed)
        ids = [p.id for p in case.pmus]
        defaults: dict[str, Any] = {}
        per: dict[str, dict[str, Any]] = {}
        for imp in self.impairments:
            over = _settings(imp)
            if imp.pmus == "all" and imp.kind != "skew":
                defaults.update(over)
                continue
            for p in _select(imp.pmus, case, ids, rng):
                if imp.kind == "skew":
                    over = {"skew": float(rng.choice([-imp.rate, imp.rate]))}
                per.setdefault(p, {}).update(over)
        out: dict[str, Any] = {"seed": seed}
        if defaults:
            out["defaults"] = defaults
        if per:
            out["pmus"] = [{"pmu_id": p, **v} for p, v in per.items()]
        return out

    def victims(self, case, seed: int) -> list[str]:
        """The PMUs this scenario impairs by name or draw for one event (all: every PMU)."""
        cfg = self.fleet(case, seed)
        if cfg.get("defaults"):
            return [p.id for p in case.pmus]
        return [p["pmu_id"] for p in cfg.get("pmus", [])]


def _settings(imp: Impairment) -> dict[str, Any]:
    if imp.kind == "loss":
        return {"drop_prob": imp.rate}
    if imp.kind == "nan":
        return {"nan_prob": imp.rate}
    if imp.kind == "dead":
        return {"drop_prob": 1.0}
    if imp.kind == "stuck":
        return {"stuck_from": imp.from_s}
    if imp.kind == "bursts":
        return {"burst": {"p_enter": imp.rate, "p_exit": 1.0 / imp.burst_len, "loss_bad": 1.0}}
    return {"skew": imp.rate}  # skew on all PMUs: the sign is drawn per PMU in fleet()


def _select(sel: str | list[str], case, ids: list[str], rng: np.random.Generator) -> list[str]:
    if isinstance(sel, list):
        return list(sel)
    if sel == "all":
        return ids
    if sel == "third":
        return sorted(str(p) for p in rng.choice(ids, size=max(1, len(ids) // 3), replace=False))
    if sel == "one_gen":
        gens = set(case.gen_buses)
        pool = [p.id for p in case.pmus if p.bus in gens]
    else:  # one_tie
        tie = set(case.tie_lines)
        pool = [p.id for p in case.pmus if tie & set(p.lines)]
    if not pool:
        raise ConfigError(f"pmus {sel!r}: case {case.case_id!r} has no such PMU")
    return [str(rng.choice(pool))]


def check_case(sc: PmuScenario, case) -> None:
    """Every PMU id a scenario names is one of the case's (ConfigError naming the others)."""
    known = {p.id for p in case.pmus}
    for i, imp in enumerate(sc.impairments):
        if isinstance(imp.pmus, list):
            bad = [p for p in imp.pmus if p not in known]
            if bad:
                raise ConfigError(f"scenario {sc.name!r}: impairments[{i}].pmus: {bad} are not "
                                  f"PMUs of case {case.case_id!r} (its PMUs: "
                                  f"{', '.join(sorted(known)[:8])}, ...)")


def _sc(name: str, what: str, *imps: dict) -> PmuScenario:
    return PmuScenario(name=name, what=what, impairments=[Impairment(**i) for i in imps])


#: every PMU scenario, by name: the campaign's four of issue 13, then the harsher ones (issue 27)
SCENARIOS: dict[str, PmuScenario] = {s.name: s for s in (
    _sc("pmu_loss_20", "20 % random loss on every PMU", {"kind": "loss", "rate": 0.2}),
    _sc("bursts_third", "10-frame loss bursts (Gilbert-Elliott, mean 10 samples) on a third of "
        "the PMUs", {"kind": "bursts", "rate": 0.02, "burst_len": 10, "pmus": "third"}),
    _sc("skew_50ms", "+-50 ms clock skew (random sign) on every PMU",
        {"kind": "skew", "rate": 0.05}),
    _sc("nan_storm_10", "NaN on 10 % of the values of every PMU", {"kind": "nan", "rate": 0.1}),
    _sc("pmu_loss_40", "40 % random loss on every PMU", {"kind": "loss", "rate": 0.4}),
    _sc("gen_pmu_dead", "one PMU on a generator bus of y02 dead for the whole event",
        {"kind": "dead", "pmus": "one_gen"}),
    _sc("tie_pmu_dead", "one PMU metering a tie-line of y01 dead for the whole event (a y01 "
        "channel missing)", {"kind": "dead", "pmus": "one_tie"}),
    _sc("skew_100ms_third", "+-100 ms clock skew (random sign) on a third of the PMUs",
        {"kind": "skew", "rate": 0.1, "pmus": "third"}),
    _sc("gen_pmu_stuck", "one PMU on a generator bus of y02 stuck from t = 1 s (before the "
        "fault), repeating its last value", {"kind": "stuck", "pmus": "one_gen", "from_s": 1.0}),
)}


class ScenarioFile(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scenarios: list[PmuScenario] = Field(min_length=1)

    @field_validator("scenarios")
    @classmethod
    def _unique(cls, v: list[PmuScenario]) -> list[PmuScenario]:
        names = [s.name for s in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"scenario names twice: {dup}")
        return v


def load_scenarios(path: str | Path, case) -> list[PmuScenario]:
    """The scenarios of a YAML or JSON file, validated (and their PMU ids against ``case``)."""
    path = Path(path)
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path}: cannot read the scenarios: {exc}") from None
    else:
        data = read_yaml(path, "scenarios")
    scs = parse_config(ScenarioFile, data, str(path)).scenarios
    for sc in scs:
        try:
            check_case(sc, case)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    return scs
