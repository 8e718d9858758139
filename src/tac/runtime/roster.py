"""Which DCs may take part in a decision: in service and heard from recently."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.runtime.effects import Level


@dataclass
class DcState:
    last_heard: float | None = None
    in_service: bool = False
    applied_q: float = 0.0
    decision_id: int = 0


class DcRoster:
    def __init__(self, dc_ids: list[str], timeout_s: float) -> None:
        self.dc_ids = list(dc_ids)
        self.timeout_s = timeout_s
        self.state = {d: DcState() for d in self.dc_ids}

    def heard(self, dc_id: str, t: float, in_service: bool, applied_q: float = 0.0,
              decision_id: int = 0) -> bool:
        """Record a heartbeat; False for a DC this roster does not know."""
        s = self.state.get(dc_id)
        if s is None:
            return False
        s.last_heard, s.in_service, s.applied_q, s.decision_id = t, in_service, applied_q, decision_id
        return True

    def available(self, now: float) -> np.ndarray:
        """[n_c] bool: in service and heard within the timeout."""
        return np.array([
            s.in_service and s.last_heard is not None and now - s.last_heard <= self.timeout_s
            for s in (self.state[d] for d in self.dc_ids)
        ], bool)

    def excluded(self, now: float) -> list[str]:
        return [d for d, ok in zip(self.dc_ids, self.available(now), strict=True) if not ok]


OK, WARN, ERROR = Level.OK, Level.WARN, Level.ERROR  #: /diagnostics levels, by name
LOST_AFTER = 5.0  #: silent for this many heartbeat timeouts: out of service (ERROR)


@dataclass(frozen=True)
class DcHealth:
    dc_id: str
    level: int
    message: str


def health(roster: DcRoster, now: float) -> list[DcHealth]:
    """One status per DC: OK (in service, heard), WARN (silent since t, or not heard yet: left
    out of decisions), ERROR (out of service: the agent says so, or silent LOST_AFTER timeouts)."""
    out = []
    for d in roster.dc_ids:
        s = roster.state[d]
        if s.last_heard is None:
            out.append(DcHealth(d, WARN, "not heard yet: left out of decisions"))
            continue
        silent = now - s.last_heard
        if silent > LOST_AFTER * roster.timeout_s:
            out.append(DcHealth(d, ERROR, f"out of service: agent silent since "
                                          f"t={s.last_heard:.3f}s"))
        elif silent > roster.timeout_s:
            out.append(DcHealth(d, WARN, f"silent since t={s.last_heard:.3f}s: left out of "
                                         "decisions"))
        elif not s.in_service:
            out.append(DcHealth(d, ERROR, "out of service (the agent reports in_service false)"))
        else:
            out.append(DcHealth(d, OK, f"in service, q={s.applied_q:g} (decision "
                                       f"{s.decision_id})"))
    return out
