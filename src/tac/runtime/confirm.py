"""Confirmed commands: every DC's reported state (applied q, decision id) against what the
coordinator commanded. A command not confirmed in time is resent (bounded); a DC whose applied q
differs from the commanded one (another sender, a lost or stale command) is an error, and the
commanded q is sent again."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Commanded:
    decision_id: int
    q: float
    sent_at: float
    tries: int = 1
    confirmed: bool = False
    reported: str = ""  #: the last problem reported, so that each is said once


@dataclass(frozen=True)
class Action:
    dc_id: str
    resend: bool  #: send the commanded q again (same decision id)
    problem: str  #: '' when only a resend; else the ERROR to report


@dataclass
class CommandTracker:
    timeout_s: float = 1.0  #: a command unconfirmed this long (sim s) after sending is resent
    max_tries: int = 3  #: sends in all, the first included
    commanded: dict[str, Commanded] = field(default_factory=dict)

    def sent(self, dc_id: str, decision_id: int, q: float, t: float) -> None:
        self.commanded[dc_id] = Commanded(decision_id, float(q), t)

    def status(self, dc_id: str, applied_q: float, decision_id: int, t: float) -> Action | None:
        """A DcStatus: confirms the command, or says how the DC differs from it."""
        c = self.commanded.get(dc_id)
        if c is None:
            return None
        if decision_id == c.decision_id and applied_q == c.q:
            c.confirmed, c.reported = True, ""
            return None
        if decision_id < c.decision_id and not c.confirmed:
            return None  # the command is still on its way (latency)
        problem = (f"{dc_id} applied q={applied_q:g} (decision {decision_id}) but the coordinator "
                   f"commanded q={c.q:g} (decision {c.decision_id})")
        if problem == c.reported:
            return None
        c.reported, c.confirmed = problem, False
        resend = c.tries < self.max_tries
        if resend:
            c.tries, c.sent_at = c.tries + 1, t
        return Action(dc_id, resend, problem)

    def due(self, t: float) -> list[Action]:
        """Commands unconfirmed for ``timeout_s``: resend, or ERROR once the tries are spent."""
        out = []
        for dc, c in self.commanded.items():
            if c.confirmed or t - c.sent_at < self.timeout_s:
                continue
            if c.tries < self.max_tries:
                c.tries, c.sent_at = c.tries + 1, t
                out.append(Action(dc, True, ""))
            elif not c.reported:
                c.reported = (f"{dc}: command of decision {c.decision_id} (q={c.q:g}) not "
                              f"confirmed after {c.tries} sends")
                out.append(Action(dc, False, c.reported))
        return out
