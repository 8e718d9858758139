"""The plant as numbers: every device's parameters, services and initial values, read from an
initialised ANDES system (the same case data and the same device instances the ANDES engine uses).

ANDES stays the single source of the model data: the batch engine never re-derives a parameter,
a per-unit conversion or an initial value; it reads ``.v`` of ANDES's own parameters, services and
variables after ``TDS.init()``. What it cannot reproduce is refused here, by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tac.errors import ConfigError

# device models the batch engine implements (tac.grid.batch.model); anything else with in-service
# devices in a time-domain simulation is refused up front
DYNAMIC_MODELS = (
    "GENROU", "TGOV1", "IEEEG1", "EXDC2", "ESDC2A", "EXST1", "ESST3A", "ST2CUT",
    "REGCA1", "REECA1", "BusFreq", "IBRDC",
)
# network / static models: the admittance matrix, the power-flow sources replaced at TDS init,
# the fault shunt, the (disabled) line-trip timers
STATIC_MODELS = ("Bus", "Line", "Shunt", "PQ", "PV", "Slack", "Fault", "Toggle", "Area")
EXCITERS = ("EXDC2", "ESDC2A", "EXST1", "ESST3A")
GOVERNORS = ("TGOV1", "IEEEG1")

# model -> {parameter: required value}: options of a supported model the engine does not implement
REQUIRED = {
    "REECA1": {"PFFLAG": 0, "VFLAG": 0, "QFLAG": 0, "PFLAG": 0, "PQFLAG": 0, "Thld": 0, "Thld2": 0},
    "REGCA1": {"Lvplsw": 0},
    "ST2CUT": {"MODE2": 0},
    "IEEEG1": {"Sg2": 0},
    "GENROU": {"ra": 0},
}


@dataclass
class Device:
    """One ANDES model's in-service devices: values by name (``[n]`` arrays) and links."""

    name: str
    n: int
    v: dict[str, np.ndarray] = field(default_factory=dict)
    link: dict[str, np.ndarray] = field(default_factory=dict)  # uid indices into other tables


@dataclass
class PlantData:
    nb: int
    bus_idx: list[int]
    Y: np.ndarray  # [nb, nb] complex: lines + shunts + constant-impedance loads (no generators)
    V0: np.ndarray  # [nb] complex: the initial solution
    dev: dict[str, Device]
    fault_y: dict[int, complex]  # fault bus -> fault admittance (pu)
    f_nominal: float
    sb: float

    def bus_uid(self, bus: int) -> int:
        try:
            return self.bus_idx.index(int(bus))
        except ValueError:
            raise ConfigError(f"bus {bus} is not in the network") from None


def _vals(mdl, on: np.ndarray, names) -> dict[str, np.ndarray]:
    out = {}
    for nm in names:
        obj = getattr(mdl, nm, None)
        if obj is None or not hasattr(obj, "v"):
            raise ConfigError(f"{mdl.class_name}: no attribute {nm!r} (andes version?)")
        v = np.broadcast_to(np.asarray(obj.v, dtype=float), (mdl.n,))
        out[nm] = np.array(v[on], dtype=float)
    return out


# what the torch model reads from each ANDES model (parameters, services and variables alike)
READ = {
    "GENROU": "u M D ra xl xd xq xd1 xq1 xd2 xq2 Td10 Tq10 Td20 Tq20 gd1 gq1 gd2 gq2 gqd SAT_A "
    "SAT_B fn tm0 vf0 delta omega e1q e1d e2d e2q",
    "TGOV1": "R VMAX VMIN T1 T2 T3 Dt wref pref paux gain LAG_y LL_x",
    "IEEEG1": "K T1 T2 T3 UO UC PMAX PMIN T4 T5 T6 T7 K1n K3n K5n K7n wref paux tm012 LL_x IAW_y "
    "L4_y L5_y L6_y L7_y",
    "EXDC2": "TR TA TB TC TE TF1 KF1 KA KE VRMAX VRMIN SAT_A SAT_B vref vp LS_y LL_x LA_y W_x",
    "ESDC2A": "TR TA TB TC TE TF1 KF KA KE VRMAXc VRMIN SAT_A SAT_B vref LG_y LL_x LA_y INT_y WF_x",
    "EXST1": "TR TA TB TC TF KF KA KC VIMAX VIMIN VRMAX VRMIN vref LG_y LL_x LR_y WF_x",
    "ESST3A": "TR TA TB TC TM KA KM KC KG KI XL VIMAX VIMIN VRMAX VRMIN VMMAX VMMIN VBMAX VGMAX "
    "THETAP KP UEL vref LG_y LL_x LAW1_y LAW2_y",
    "ST2CUT": "MODE K1 K2 T1 T2 T3 T4 T5 T6 T7 T8 T9 T10 LSMAX LSMIN VOU VOL SnSb tm0 L1_y L2_y "
    "WO_x LL1_x LL2_x LL3_x",
    "REGCA1": "Tg Rrpwr Iqrmax Iqrmin q0 Lvpnt0 Lvpnt1 kLVG Khv Volim Iolim S0_y S1_y",
    "REECA1": "Vdip Vup Trv Tiq Tpord PMIN PMAX dPmax dPmin Kqv dbd1 dbd2 Vref0r qref0 Pref0 Imax "
    "Imaxr zVDL1 Iq1 Iq2 Iq3 Iq4 Vq1 Vq2 Vq3 Vq4 kVq12 kVq23 kVq34 s0_y s4_y pfilt_y s5_y",
    "BusFreq": "Tf Tw iwn a0 L_y WO_x",
    "IBRDC": "kr K Tw T1 T2 T3 T4 Vmax Vmin u WO_x LL1_x LL2_x",
}


def extract(ss, f_nominal: float) -> PlantData:
    """Read everything the batch model needs from an ANDES system after ``TDS.init()``."""
    unsupported = []
    for name, mdl in ss.models.items():
        if mdl.n == 0 or name in STATIC_MODELS or name in DYNAMIC_MODELS:
            continue
        on = np.asarray(mdl.u.v, float) > 0 if hasattr(mdl, "u") else np.ones(mdl.n, bool)
        if mdl.flags.tds and on.any():
            unsupported.append(f"{name} ({int(on.sum())} in service)")
    if unsupported:
        raise ConfigError(
            "batch engine: device models not implemented: " + ", ".join(unsupported)
            + f" (implemented: {', '.join(DYNAMIC_MODELS)})"
        )
    nb = ss.Bus.n
    bus_idx = [int(b) for b in ss.Bus.idx.v]
    bus_of = {b: i for i, b in enumerate(bus_idx)}
    dev: dict[str, Device] = {}
    uid_of: dict[str, dict] = {}
    for name in DYNAMIC_MODELS:
        mdl = getattr(ss, name, None)
        if mdl is None or mdl.n == 0:
            continue
        on = np.asarray(mdl.u.v, float) > 0
        if not on.any():
            continue
        for par, want in REQUIRED.get(name, {}).items():
            got = np.asarray(getattr(mdl, par).v, float)[on]
            if np.any(got != want):
                raise ConfigError(
                    f"batch engine: {name}.{par} = {sorted(set(got.tolist()))} not implemented "
                    f"(only {par} = {want})"
                )
        d = Device(name, int(on.sum()), _vals(mdl, on, READ[name].split()))
        if name == "REECA1":
            d.v["tpfilt"] = np.full(d.n, float(mdl.config.tpfilt))
        idxs = [i for i, o in zip(mdl.idx.v, on, strict=True) if o]
        uid_of[name] = {i: k for k, i in enumerate(idxs)}
        d.link["_idx"] = np.array(idxs, dtype=object)
        d.link["_on"] = on
        dev[name] = d

    def link(name: str, attr: str, target: str | tuple[str, ...]) -> None:
        mdl, d = getattr(ss, name), dev[name]
        vals = [v for v, o in zip(getattr(mdl, attr).v, d.link["_on"], strict=True) if o]
        targets = (target,) if isinstance(target, str) else target
        if target == "Bus":
            d.link[attr] = np.array([bus_of[int(v)] for v in vals], int)
            return
        model_of, uid = [], []
        for v in vals:
            for t in targets:
                if t in uid_of and v in uid_of[t]:
                    model_of.append(t)
                    uid.append(uid_of[t][v])
                    break
            else:
                raise ConfigError(f"batch engine: {name}.{attr} = {v!r} links to a device "
                                  f"that is out of service or not implemented")
        d.link[attr] = np.array(uid, int)
        d.link[attr + "_model"] = np.array(model_of, dtype=object)

    if "GENROU" not in dev:
        raise ConfigError("batch engine: the case has no GENROU in service")
    link("GENROU", "bus", "Bus")
    for m in EXCITERS + GOVERNORS:
        if m in dev:
            link(m, "syn", "GENROU")
    if "ST2CUT" in dev:
        link("ST2CUT", "syn", "GENROU")
        link("ST2CUT", "avr", EXCITERS)
        link("ST2CUT", "buss", "Bus")
        link("ST2CUT", "busfreq", "BusFreq")
        bad = set(dev["ST2CUT"].v["MODE"].astype(int).tolist()) - {1, 2, 3, 4, 5}
        if bad:
            raise ConfigError(f"batch engine: ST2CUT.MODE {sorted(bad)} not implemented")
    link("BusFreq", "bus", "Bus")
    if "REGCA1" in dev:
        link("REGCA1", "bus", "Bus")
        link("REECA1", "reg", "REGCA1")
        if sorted(dev["REECA1"].link["reg"].tolist()) != list(range(dev["REGCA1"].n)):
            raise ConfigError("batch engine: every REGCA1 needs exactly one REECA1")
    if "IBRDC" in dev:
        link("IBRDC", "ree", "REECA1")
        link("IBRDC", "busf1", "BusFreq")
        link("IBRDC", "busf2", "BusFreq")
    # --- network: lines + shunts + constant-impedance loads ---
    Y = _dense(ss.Line.build_ybus(), nb)
    if ss.Shunt.n:
        on = np.asarray(ss.Shunt.u.v, float)
        for k in range(ss.Shunt.n):
            i = bus_of[int(ss.Shunt.bus.v[k])]
            Y[i, i] += on[k] * (ss.Shunt.g.v[k] + 1j * ss.Shunt.b.v[k])
    cfg = ss.PQ.config
    if (cfg.p2z, cfg.q2z) != (1.0, 1.0):
        raise ConfigError("batch engine: PQ loads must be constant impedance in TDS "
                          f"(p2z = q2z = 1; got p2z={cfg.p2z}, q2z={cfg.q2z})")
    pq_on = np.asarray(ss.PQ.u.v, float)
    for k in range(ss.PQ.n):
        i = bus_of[int(ss.PQ.bus.v[k])]
        Y[i, i] += pq_on[k] * (ss.PQ.Req.v[k] - 1j * ss.PQ.Xeq.v[k])
    V0 = np.asarray(ss.Bus.v.v, float) * np.exp(1j * np.asarray(ss.Bus.a.v, float))
    fault_y = {}
    for k in range(ss.Fault.n):
        fault_y[int(ss.Fault.bus.v[k])] = complex(ss.Fault.gf.v[k] + 1j * ss.Fault.bf.v[k])
    return PlantData(nb, bus_idx, Y, V0, dev, fault_y, f_nominal, float(ss.config.mva))


def _dense(sp, n: int) -> np.ndarray:
    """kvxopt / scipy sparse -> dense complex [n, n]."""
    try:
        import kvxopt

        if isinstance(sp, kvxopt.spmatrix):
            return np.array(kvxopt.matrix(sp), dtype=complex).reshape(n, n)
    except ImportError:  # pragma: no cover
        pass
    if hasattr(sp, "toarray"):
        return np.asarray(sp.toarray(), dtype=complex)
    return np.array(sp, dtype=complex).reshape(n, n)


def prune_bus_freq(pd: PlantData, keep_buses) -> PlantData:
    """A copy of ``pd`` with only the frequency measurements (BusFreq) that something reads: those
    at ``keep_buses`` (bus numbers) and those feeding a DC or a PSS. Batched Total-Action runs need
    no PMU-only measurement, and each one costs a network row and an angle per sample."""
    import copy

    bf = pd.dev["BusFreq"]
    keep = {pd.bus_uid(b) for b in keep_buses}
    used = set()
    for m, attrs in (("IBRDC", ("busf1", "busf2")), ("ST2CUT", ("busfreq",))):
        if m in pd.dev:
            for a in attrs:
                used |= set(pd.dev[m].link[a].tolist())
    sel = [k for k in range(bf.n) if bf.link["bus"][k] in keep or k in used]
    new_of = {old: new for new, old in enumerate(sel)}
    out = copy.copy(pd)
    out.dev = dict(pd.dev)
    nb = Device("BusFreq", len(sel), {k: v[sel] for k, v in bf.v.items()},
                {k: v[sel] for k, v in bf.link.items() if k != "_on"})
    nb.link["_on"] = bf.link["_on"]
    out.dev["BusFreq"] = nb
    for m, attrs in (("IBRDC", ("busf1", "busf2")), ("ST2CUT", ("busfreq",))):
        if m in pd.dev:
            d = copy.copy(pd.dev[m])
            d.link = dict(d.link)
            for a in attrs:
                d.link[a] = np.array([new_of[int(i)] for i in d.link[a]], int)
            out.dev[m] = d
    return out
