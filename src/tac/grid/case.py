"""Case definition: a validated YAML file describing the plant (network, IBRs, DCs, PMUs, faults, OCs).

``load_case("kundur")`` reads ``config/cases/kundur.yaml``; a path is accepted too. The DCs' tuning may
live in a *DC design* overlay, ``config/cases/dc_designs/<case_id>/<design>.yaml``, named by the
case's ``dc_design`` key; ``load_case("wecc179@frequency-gain")`` selects another design of the same
sites (the plant's hash follows the tuning it gets, not the design's name). The schema is
checked with pydantic (unknown keys refused), then cross-checked against the ANDES network
(buses, lines, generators exist; DCs sit on IBRs; fault buses exist). Every error names the file,
the key and the reason.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cached_property
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from tac.errors import ConfigError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class IBRSpec(_Strict):
    """A converter-interfaced wind plant (REGCA1 + REECA1 on a new PV at ``bus``)."""

    id: str
    bus: int
    p_mw: float = Field(gt=0, description="output at wind_scale = 1 (MW)")
    sn_mva: float | None = Field(default=None, gt=0, description="rating; default 1.25 * p_mw")

    @property
    def rating(self) -> float:
        return self.sn_mva or 1.25 * self.p_mw


class DCSpec(_Strict):
    """A damping controller on an IBR (ANDES device IBRDC)."""

    id: str
    ibr: str
    input: Literal["local", "diff"] = "local"
    bus1: int | None = None  # input bus; default: the IBR's bus
    bus2: int | None = None  # remote bus for input = f(bus1) - f(bus2)
    K: float = Field(description="gain, pu power (system base) per pu frequency; > 0 damps a "
                     "local frequency without compensation, < 0 is a 180 degree rotation")
    Tw: float = Field(default=5.0, gt=0)
    T1: float = Field(default=0.0, ge=0)
    T2: float = Field(default=0.0, ge=0)
    T3: float = Field(default=0.0, ge=0)
    T4: float = Field(default=0.0, ge=0)
    p_max_mw: float = Field(gt=0, description="|P_osc| limit (MW)")
    why: str = ""

    @model_validator(mode="after")
    def _diff_needs_bus2(self) -> DCSpec:
        if self.input == "diff" and self.bus2 is None:
            raise ValueError(f"DC {self.id}: input 'diff' needs bus2")
        if self.K == 0:
            raise ValueError(f"DC {self.id}: K must not be 0")
        return self


class PMUSpec(_Strict):
    id: str
    bus: int
    lines: list[str] = []


class OCSpec(_Strict):
    """A named operating condition: scalings relative to the case's base dispatch."""

    name: str
    load_scale: float = Field(default=1.0, gt=0)
    wind_scale: float = Field(default=1.0, ge=0)
    description: str = ""


class SamplerSpec(_Strict):
    load_scale: tuple[float, float] = (0.7, 1.1)
    wind_scale: tuple[float, float] = (0.0, 1.3)


class CaseSpec(_Strict):
    case_id: str
    description: str = ""
    andes_case: str  # relative to andes' cases dir, or absolute
    f_nominal: float = 60.0
    reference_bus: int
    gen_buses: list[int] | None = None  # default: all synchronous-generator buses, sorted
    tie_lines: list[str]  # "a-b": all circuits between buses a and b, P measured from a to b
    metered_lines: list[str] = []
    fault_buses: list[int]
    generalisation_fault_buses: list[int] = []
    fault_xf: float = 1e-4
    fault_xf_by_bus: dict[int, float] = {}
    pss_keep_buses: list[int] | None = None  # None: keep every PSS in the data
    disable: dict[str, list[str | int]] = {}  # ANDES model -> idx list to put out of service
    ibrs: list[IBRSpec]
    dcs: list[DCSpec]
    pmus: list[PMUSpec] | Literal["auto"] = "auto"
    operating_conditions: list[OCSpec]
    base_oc: str
    sampler: SamplerSpec = SamplerSpec()
    t_fault: float = 2.0
    t_clear: float = 2.05
    t_switch: float = 2.55
    t_end: float = 20.0
    dt: float = 1.0 / 30.0
    v_limits: tuple[float, float] = (0.85, 1.15)  # PF feasibility
    ibr_q_limit: float | None = None  # IBR |Q| limit in the PF, fraction of rating (None: off)
    ibr_params: dict[str, float] = {}  # extra "REGCA1.<param>" / "REECA1.<param>" for every IBR
    init_ignore: list[str] = []  # residual names (prefixes) tolerated at t=0, e.g. "sig IEEEST"
    fixed_set: list[str] = []  # the conventional, always-on DC set schemes are compared with
    dc_design: str | None = None  # the DC tuning overlay in use (config/cases/dc_designs/<id>/)

    @model_validator(mode="after")
    def _consistency(self) -> CaseSpec:
        errs = []
        ibr_ids = [i.id for i in self.ibrs]
        dc_ids = [d.id for d in self.dcs]
        oc_names = [o.name for o in self.operating_conditions]
        for what, ids in (("ibrs", ibr_ids), ("dcs", dc_ids), ("operating_conditions", oc_names)):
            dup = {i for i in ids if ids.count(i) > 1}
            if dup:
                errs.append(f"{what}: duplicate ids {sorted(dup)}")
        bad = [d for d in self.fixed_set if d not in dc_ids]
        if bad:
            errs.append(f"fixed_set: {bad} are not DCs of this case ({dc_ids})")
        for d in self.dcs:
            if d.ibr not in ibr_ids:
                errs.append(f"dcs[{d.id}].ibr: {d.ibr!r} is not an IBR of this case ({ibr_ids})")
        if self.base_oc not in oc_names:
            errs.append(f"base_oc: {self.base_oc!r} not in operating_conditions")
        for tl in self.tie_lines + self.metered_lines:
            if not _parse_line(tl):
                errs.append(f"tie_lines: {tl!r} is not 'bus-bus'")
        if not self.t_fault < self.t_clear <= self.t_switch < self.t_end:
            errs.append("timing: need t_fault < t_clear <= t_switch < t_end")
        if errs:
            raise ValueError("; ".join(errs))
        return self


def _parse_line(s: str) -> tuple[int, int] | None:
    try:
        a, b = s.split("-")
        return int(a), int(b)
    except ValueError:
        return None


def config_dir() -> Path:
    """The repository's ``config/`` (env TAC_CONFIG_DIR overrides)."""
    env = os.environ.get("TAC_CONFIG_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "cases").is_dir():
            return parent / "config"
    cwd = Path.cwd() / "config"
    return cwd


def andes_case_path(name: str) -> Path:
    """An ANDES case file: an absolute path, or one relative to ANDES's stock ``cases`` folder
    (found without importing ANDES, 0.4 s: every node of a graph resolves it at start)."""
    p = Path(name)
    if p.is_absolute():
        return p
    from importlib.util import find_spec

    spec = find_spec("andes")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError(f"andes_case {name!r}: the andes package is not installed")
    return Path(spec.submodule_search_locations[0]) / "cases" / name


class Case:
    """A loaded, validated case. Use :func:`load_case`."""

    def __init__(self, spec: CaseSpec, path: Path | None, network: dict | None = None) -> None:
        self.spec = spec
        self.path = path
        self._network = network

    # -- identity ---------------------------------------------------------------------------
    @property
    def case_id(self) -> str:
        return self.spec.case_id

    @cached_property
    def hash(self) -> str:
        # defaults excluded: a new optional schema field does not change existing cases' hashes
        # fixed_set names a comparison scheme, not the plant: it does not change the hash
        # dc_design names the tuning; the tuning itself is in dcs (so a design's name is not the plant)
        canon = json.dumps(self.spec.model_dump(mode="json", exclude_defaults=True,
                                                exclude={"fixed_set", "dc_design"}),
                           sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canon.encode()).hexdigest()

    @property
    def design(self) -> str | None:
        """The DC design overlay in use (None: the tuning is written in the case file)."""
        return self.spec.dc_design

    @property
    def name(self) -> str:
        """``case_id`` or ``case_id@design``: what :func:`load_case` takes to load this case."""
        return self.case_id if not self.design else f"{self.case_id}@{self.design}"

    @property
    def ref(self) -> str:
        """The case file (and design) as :func:`load_case` takes it in another process."""
        return str(self.path) if not self.design else f"{self.path}@{self.design}"

    # -- convenient views -------------------------------------------------------------------
    @property
    def dc_ids(self) -> list[str]:
        return [d.id for d in self.spec.dcs]

    @property
    def dcs(self) -> list[DCSpec]:
        return list(self.spec.dcs)

    @property
    def ibrs(self) -> list[IBRSpec]:
        return list(self.spec.ibrs)

    @property
    def tie_lines(self) -> list[str]:
        return list(self.spec.tie_lines)

    @property
    def reference_bus(self) -> int:
        return self.spec.reference_bus

    @property
    def fault_buses(self) -> list[int]:
        return list(self.spec.fault_buses)

    @property
    def all_fault_buses(self) -> list[int]:
        return list(dict.fromkeys(self.spec.fault_buses + self.spec.generalisation_fault_buses))

    @property
    def gen_buses(self) -> list[int]:
        if self.spec.gen_buses is not None:
            return list(self.spec.gen_buses)
        return list(self.network["gen_buses"])

    @property
    def pmus(self) -> list[PMUSpec]:
        if self.spec.pmus != "auto":
            return list(self.spec.pmus)
        buses = list(
            dict.fromkeys(
                self.gen_buses
                + [i.bus for i in self.spec.ibrs]
                + [b for tl in self.tie_lines for b in _parse_line(tl)]
                + [self.reference_bus]
            )
        )
        out = []
        for b in buses:
            lines = [tl for tl in self.tie_lines if _parse_line(tl)[0] == b]
            out.append(PMUSpec(id=f"pmu{b}", bus=b, lines=lines))
        return out

    def xf(self, bus: int) -> float:
        return float(self.spec.fault_xf_by_bus.get(bus, self.spec.fault_xf))

    def operating_conditions(self):
        from tac.grid.oc import OperatingCondition

        return [
            OperatingCondition(
                name=o.name,
                load_scale=o.load_scale,
                wind_scale=o.wind_scale,
                description=o.description,
            )
            for o in self.spec.operating_conditions
        ]

    def oc(self, name: str):
        for o in self.operating_conditions():
            if o.name == name:
                return o
        raise ConfigError(
            f"{self.path}: operating condition {name!r} not in case "
            f"{self.case_id} ({[o.name for o in self.spec.operating_conditions]})"
        )

    @property
    def base_oc(self):
        return self.oc(self.spec.base_oc)

    # -- the network, read from the ANDES data (no setup) -------------------------------------
    @property
    def network(self) -> dict:
        if self._network is None:
            self._network = read_network(self.spec.andes_case)
        return self._network

    def check_network(self) -> None:
        """Cross-check every bus / line id of the spec against the network; ConfigError if not."""
        net = self.network
        buses = set(net["buses"])
        src = self.path or self.case_id
        errs = []

        def bus_ok(key: str, b: int) -> None:
            if b not in buses:
                errs.append(f"{key}: bus {b} is not in the network ({self.spec.andes_case})")

        bus_ok("reference_bus", self.spec.reference_bus)
        for b in self.spec.fault_buses + self.spec.generalisation_fault_buses:
            bus_ok("fault_buses", b)
        for b in self.spec.fault_xf_by_bus:
            bus_ok("fault_xf_by_bus", b)
        for i in self.spec.ibrs:
            bus_ok(f"ibrs[{i.id}].bus", i.bus)
        for d in self.spec.dcs:
            for k in ("bus1", "bus2"):
                if getattr(d, k) is not None:
                    bus_ok(f"dcs[{d.id}].{k}", getattr(d, k))
        for b in self.spec.pss_keep_buses or []:
            if b not in net["gen_buses"]:
                errs.append(f"pss_keep_buses: bus {b} has no synchronous generator")
        for b in self.spec.gen_buses or []:
            if b not in net["gen_buses"]:
                errs.append(f"gen_buses: bus {b} has no synchronous generator")
        pairs = {frozenset(p) for p in net["line_pairs"]}
        for tl in self.spec.tie_lines + self.spec.metered_lines:
            a, b = _parse_line(tl)
            if frozenset((a, b)) not in pairs:
                errs.append(f"tie_lines: no line between buses {a} and {b}")
        if self.spec.pmus != "auto":
            for p in self.spec.pmus:
                bus_ok(f"pmus[{p.id}].bus", p.bus)
        if errs:
            raise ConfigError(f"{src}: " + "; ".join(errs))


def read_network(andes_case: str) -> dict:
    """Bus ids, generator buses and line end pairs of an ANDES case (parsed, not set up).

    Parsing takes ANDES (2.5 s on WECC-179, its import included) and every node of a graph
    needs the network at start, so the result is kept beside ANDES's generated code, keyed by
    the case file's bytes and the ANDES version (:func:`_network_cache`): a graph's ten
    processes then start without parsing it ten times."""
    from tac.grid import andes_codegen

    path = andes_case_path(andes_case)
    if not path.is_file():
        raise ConfigError(f"andes_case: {andes_case!r} not found ({path})")
    cache = _network_cache(path)
    try:
        net = json.loads(cache.read_text())
        if set(net) == {"buses", "gen_buses", "line_pairs"}:
            net["line_pairs"] = [tuple(p) for p in net["line_pairs"]]
            return net
    except (OSError, ValueError):
        pass  # not there yet, or unreadable: parsed again, and written anew
    ss = andes_codegen.load(path, setup=False)
    buses = [int(b) for b in ss.Bus.idx.v]
    gens = sorted({int(b) for b in ss.GENROU.bus.v}) if ss.GENROU.n else []
    lines = [(int(a), int(b)) for a, b in zip(ss.Line.bus1.v, ss.Line.bus2.v, strict=True)]
    net = {"buses": buses, "gen_buses": gens, "line_pairs": lines}
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(net))
        tmp.replace(cache)  # atomic: a node starting beside this one reads all or nothing
    except OSError:
        pass  # a read-only venv: parsed each time, as before
    return net


def _network_cache(path: Path) -> Path:
    """Where :func:`read_network` keeps the network of the ANDES case file ``path``."""
    from importlib.metadata import version

    from tac.grid.andes_codegen import code_dir

    key = hashlib.sha256(path.read_bytes() + f"andes={version('andes')}".encode()).hexdigest()
    return code_dir().parent / "networks" / f"{path.stem}-{key[:16]}.json"


def resolve_case_path(path_or_name: str | Path) -> Path:
    path_or_name = str(path_or_name).partition("@")[0]
    p = Path(path_or_name)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ConfigError(f"{p}: case file not found")
        return p
    cand = config_dir() / "cases" / f"{path_or_name}.yaml"
    if not cand.is_file():
        avail = sorted(q.stem for q in (config_dir() / "cases").glob("*.yaml"))
        raise ConfigError(f"case {str(path_or_name)!r}: no {cand} (available: {avail})")
    return cand


def _fmt_validation(path, exc: ValidationError) -> str:
    parts = []
    for e in exc.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "<root>"
        parts.append(f"{loc}: {e['msg']}")
    return f"{path}: invalid case: " + "; ".join(parts)


_CACHE: dict[tuple, Case] = {}
DESIGN_FIELDS = ("input", "bus1", "bus2", "K", "Tw", "T1", "T2", "T3", "T4", "p_max_mw", "why")


def design_path(case_path: Path, case_id: str, design: str) -> Path:
    """Where the DC design ``design`` of a case file lives."""
    return case_path.parent / "dc_designs" / case_id / f"{design}.yaml"


def _read_yaml(path: Path, what: str) -> dict:
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: {what}: top level must be a mapping")
    return raw


def apply_design(raw: dict, path: Path, design: str) -> tuple[dict, Path]:
    """``raw`` (a case mapping) with the DC tuning of overlay ``design`` merged into its ``dcs``."""
    case_id = str(raw.get("case_id", path.stem))
    opath = design_path(path, case_id, design)
    if not opath.is_file():
        folder = opath.parent
        avail = sorted(q.stem for q in folder.glob("*.yaml")) if folder.is_dir() else []
        raise ConfigError(f"{path}: dc_design {design!r}: no {opath} (designs: {avail})")
    over = _read_yaml(opath, "DC design")
    tuned = over.get("dcs")
    sites = {d.get("id"): d for d in raw.get("dcs", []) if isinstance(d, dict)}
    if not isinstance(tuned, dict) or set(tuned) != set(sites):
        got = sorted(tuned) if isinstance(tuned, dict) else tuned
        raise ConfigError(f"{opath}: dcs must map every DC of the case {sorted(sites)} to its "
                          f"tuning (got {got})")
    dcs = []
    for dc_id, site in sites.items():
        t = tuned[dc_id]
        bad = sorted(set(t or {}) - set(DESIGN_FIELDS)) if isinstance(t, dict) else ["<not a map>"]
        if bad:
            raise ConfigError(f"{opath}: dcs.{dc_id}: {bad} are not DC tuning fields "
                              f"{list(DESIGN_FIELDS)}")
        dcs.append({**site, **t})
    return {**raw, "dcs": dcs, "dc_design": design}, opath


def load_case(path_or_name: str | Path, check_network: bool = True) -> Case:
    """Load and validate a case by name (``config/cases/<name>.yaml``) or path, optionally with
    ``@<design>`` to select a DC design overlay other than the case's ``dc_design``."""
    ref, _, design = str(path_or_name).partition("@")
    path = resolve_case_path(ref).resolve()
    raw = _read_yaml(path, "case")
    design = design or raw.get("dc_design")
    opath = None
    if design:
        raw, opath = apply_design(raw, path, str(design))
    key = (str(path), path.stat().st_mtime, design, opath.stat().st_mtime if opath else None)
    if key in _CACHE and (not check_network or _CACHE[key]._network is not None):
        return _CACHE[key]
    try:
        spec = CaseSpec.model_validate(raw)
    except ValidationError as exc:
        where = path if opath is None else f"{path} with DC design {opath}"
        raise ConfigError(_fmt_validation(where, exc)) from exc
    case = Case(spec, path)
    if check_network:
        case.check_network()
    _CACHE[key] = case
    return case
