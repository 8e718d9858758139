"""The model-based coordinator (MBC) for one (case, OC): x0 -> eq. 3 per status -> TAS -> q.

    mbc = ModelBasedCoordinator("kundur", "OC2")
    d = mbc.decide(8)          # MbcDecision: q (switching law), tas, S_status (eq. 3, every combo)

S is the finite-horizon Total Action from fault clearing to the case's t_end by default (what the
simulations measure, :func:`tac.grid.engine.total_action_batch`), or S_inf (``horizon=None``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tac.combos import all_combos, combo_codes
from tac.errors import ConfigError
from tac.grid.case import Case, load_case
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition, resolve_oc
from tac.mbc.action import total_action_eig
from tac.mbc.initial import InitialCondition, batch_initial_conditions, initial_condition
from tac.mbc.linear import check_q, make_linearizer
from tac.mbc.tas import discrete_sensitivities, sensitivities, switching_law

TAS_METHODS = ("relaxed", "discrete")


def _fault_key(fault: Fault | int):
    return fault if isinstance(fault, int) else (fault.bus, fault.t_fault, fault.t_clear,
                                                 fault.xf, fault.rf)


@dataclass
class MbcDecision:
    case_id: str
    oc: str
    fault_bus: int
    dc_ids: list[str]
    q: np.ndarray  # [n_c] uint8, the switching law's combination
    tas: np.ndarray  # [n_c] dS/dq_k at q0
    q0: np.ndarray  # [n_c] status the TAS are taken at
    S_q0: float  # eq. 3 S at q0
    S_q: float  # eq. 3 S at the chosen q
    S_status: np.ndarray | None  # [2^n_c] eq. 3 S of every combination (tac.combos order)
    t0: float
    horizon: float | None
    y01: np.ndarray
    y02: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def code(self) -> int:
        return int(combo_codes(self.q[None, :])[0])

    def to_dict(self) -> dict:
        return {
            "case": self.case_id, "oc": self.oc, "fault_bus": self.fault_bus,
            "dc_ids": self.dc_ids, "q": self.q.tolist(), "code": self.code,
            "tas": self.tas.tolist(), "q0": self.q0.tolist(), "S_q0": self.S_q0,
            "S_q": self.S_q,
            "S_status": None if self.S_status is None else self.S_status.tolist(),
            "t0": self.t0, "horizon": self.horizon, "y01": self.y01.tolist(),
            "y02": self.y02.tolist(), "info": self.info,
        }


class ModelBasedCoordinator:
    """MBC on the plant of one (case, OC): ``linearisation`` ``"andes"`` (A(q) from ANDES EIG, x0
    from an ANDES run) or ``"batch"`` (both from the batch engine, :mod:`tac.mbc.linear`)."""

    def __init__(
        self,
        case: Case | str,
        oc: OperatingCondition | str | None = None,
        t0: str = "clear",
        horizon: float | str | None = "case",
        h: float = 0.02,
        tas: str = "relaxed",
        cache_dir=None,
        engine=None,
        linearisation: str = "andes",
    ) -> None:
        self.case = case if isinstance(case, Case) else load_case(case)
        self.oc = resolve_oc(self.case, oc)
        if tas not in TAS_METHODS:
            raise ConfigError(f"MBC: tas method {tas!r} must be one of {TAS_METHODS}")
        if not 0 < h <= 0.5:
            raise ConfigError(f"MBC: finite-difference step h={h} must be in (0, 0.5]")
        if isinstance(horizon, str) and horizon != "case":
            raise ConfigError(f"MBC: horizon {horizon!r} must be 'case', a number or None")
        self.t0_mode, self.horizon_opt, self.h, self.tas_method = t0, horizon, h, tas
        self.lin = make_linearizer(self.case, self.oc, linearisation, engine=engine,
                                   cache_dir=cache_dir)
        self.linearisation = linearisation
        self._ics: dict = {}  # prefetched initial conditions (batch), by fault
        self.w_s = 2 * np.pi * self.case.spec.f_nominal

    @property
    def engine(self):
        """The ANDES engine (``andes``) or the batch plant (``batch``) the model comes from."""
        return self.lin.engine if self.linearisation == "andes" else self.lin.plant

    def initial(self, fault: Fault | int) -> InitialCondition:
        if self.linearisation == "batch":
            ic = self._ics.pop(_fault_key(fault), None) or self.prefetch([fault])[0]
            self._ics.pop(_fault_key(fault), None)
            if isinstance(ic, Exception):
                raise ic
            return ic
        return initial_condition(self.engine, self.case, fault, self.t0_mode)

    def prefetch(self, faults) -> list:
        """The batch linearisation's x0 of several faults (one batch; sharing t_fault/t_clear),
        kept for the next :meth:`initial` of each; a no-op list of None for ``andes``."""
        if self.linearisation != "batch":
            return [None] * len(faults)
        ics = batch_initial_conditions(self.lin.plant, self.case, faults, self.t0_mode)
        self._ics.update({_fault_key(f): ic for f, ic in zip(faults, ics, strict=True)})
        return ics

    def horizon(self, ic: InitialCondition) -> float | None:
        if self.horizon_opt == "case":
            return self.case.spec.t_end - ic.t0
        return None if self.horizon_opt is None else float(self.horizon_opt)

    def action(self, ic: InitialCondition, q) -> float:
        """Eq. 3 S of status ``q`` (plus the common pre-switch action when t0 = 'switch')."""
        lm = self.lin.model(q)
        r = total_action_eig(lm, lm.project(ic.x0), self.lin.machine_H, self.w_s,
                             self.horizon(ic))
        return ic.S_pre + r.S

    def decide(self, fault: Fault | int, q0=None, statuses: bool = True) -> MbcDecision:
        """TAS at ``q0`` (default all off) and the switching law; eq. 3 S of every combination
        too when ``statuses`` (2^n_c linearisations)."""
        t_start = time.time()
        n_c = len(self.case.dc_ids)
        q0 = np.zeros(n_c) if q0 is None else np.asarray(check_q(self.case, q0))
        ic = self.initial(fault)

        def S_of(q):
            return self.action(ic, q)

        S0 = S_of(q0)
        if self.tas_method == "relaxed":
            tas = sensitivities(S_of, q0, self.h, S0)
        else:
            tas = discrete_sensitivities(S_of, q0, S0)
        q = switching_law(tas, q0)
        S_status = np.array([S_of(c) for c in all_combos(n_c)]) if statuses else None
        return MbcDecision(
            case_id=self.case.case_id, oc=self.oc.name, fault_bus=ic.fault.bus,
            dc_ids=list(self.case.dc_ids), q=q, tas=tas, q0=q0, S_q0=float(S0),
            S_q=float(S_of(q)), S_status=S_status, t0=ic.t0, horizon=self.horizon(ic),
            y01=ic.y01, y02=ic.y02,
            info={"t0_mode": self.t0_mode, "tas_method": self.tas_method, "h": self.h,
                  "linearisation": self.linearisation,
                  "S_pre": ic.S_pre, "n_eig": self.lin.n_eig,
                  "wall_s": time.time() - t_start},
        )
