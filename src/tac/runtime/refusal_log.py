"""Refusals reported without a log flood: a forged-message flood must not become a flood of
ERROR lines. Per topic and kind of reason (unsigned, wrong key id, bad signature, stale,
future, replayed, conflicting: a bounded set, whatever an attacker varies), the first refusal
is reported at once (ERROR in the log and on /diagnostics, naming the topic and the reason);
those of that kind that follow within ``period_s`` are only counted, and the next one after the
period is reported with how many there were since (``... (40 more since the last report)``). Every refusal is counted; none
changes anything. ROS-free: the node's diagnostics (tac_ros.diagnostics) feed it wall time."""

from __future__ import annotations

from dataclasses import dataclass, field

REPORT_PERIOD_S = 5.0  #: wall s between two reports of refusals on one topic


KINDS = ("unsigned", "wrong key id", "bad signature", "stale", "future", "replayed",
         "conflicting")  #: how tac.runtime.auth's reasons begin


def reason_kind(reason: str) -> str:
    """The kind of a refusal's reason (one of KINDS, else "other")."""
    return next((k for k in KINDS if reason.startswith(k)), "other")


@dataclass
class _Held:
    reported_at: float
    count: int = 0


@dataclass
class RefusalLog:
    period_s: float = REPORT_PERIOD_S
    total: int = 0
    by_kind: dict[tuple[str, str], _Held] = field(default_factory=dict)

    def offer(self, topic: str, reason: str, now: float) -> str | None:
        """Count a refusal; the text to report now, or None (held for the next report)."""
        self.total += 1
        key = (topic, reason_kind(reason))
        h = self.by_kind.get(key)
        if h is not None and now - h.reported_at < self.period_s:
            h.count += 1
            return None
        text = f"refused message on {topic}: {reason}"
        if h is not None and h.count:
            text += f" ({h.count} more {key[1]} since the last report)"
        self.by_kind[key] = _Held(now)
        return text

    def held(self, topic: str) -> int:
        """Refusals on ``topic`` counted but not yet reported."""
        return sum(h.count for (t, _), h in self.by_kind.items() if t == topic)
