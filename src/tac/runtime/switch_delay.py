"""The switching delay a delay-aware surrogate is asked for: tau = t_switch - t_clear, the time
from fault clearing to the DCs running the decided combination.

tau = the time already gone when the decision is made (clearing to now) + the command latency
expected from the decision to the DCs switching. That latency is configured (a known
communication delay) or ``measured``: the largest command latency the agents of the in-service
DCs last confirmed (``DcStatus.command_latency_s``: command stamp to application, as each agent
measures it); a DC not heard applying a command yet counts 0."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from tac.errors import ConfigError

MEASURED = "measured"


@dataclass
class SwitchDelay:
    fixed: float | None = None  #: the configured command latency (s); None = measured
    latency: dict[str, float] = field(default_factory=dict)  #: last confirmed latency per DC

    @classmethod
    def parse(cls, text: str | float) -> SwitchDelay:
        """``measured`` or a command latency in seconds (>= 0)."""
        if isinstance(text, str) and text.strip().lower() == MEASURED:
            return cls()
        try:
            v = float(text)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"expected_latency {text!r}: use {MEASURED!r} or a number of "
                              "seconds") from exc
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"expected_latency {text!r}: must be a finite latency >= 0 s")
        return cls(fixed=v)

    def heard(self, dc_id: str, command_latency_s: float) -> None:
        """A DC's confirmed latency (ignored unless finite and >= 0)."""
        if math.isfinite(command_latency_s) and command_latency_s >= 0:
            self.latency[dc_id] = float(command_latency_s)

    def command_latency(self, dc_ids: Iterable[str]) -> float:
        """The latency expected for commands to ``dc_ids``."""
        if self.fixed is not None:
            return self.fixed
        return max((self.latency.get(d, 0.0) for d in dc_ids), default=0.0)

    def measured_any(self, dc_ids: Iterable[str]) -> bool:
        """Whether a configured latency or one confirmed by any of ``dc_ids`` is known."""
        return self.fixed is not None or any(d in self.latency for d in dc_ids)

    def expected(self, elapsed_s: float, dc_ids: Iterable[str]) -> float:
        """tau for a decision made ``elapsed_s`` after clearing, switching ``dc_ids``."""
        return max(0.0, elapsed_s) + self.command_latency(dc_ids)

    def describe(self) -> str:
        if self.fixed is not None:
            return f"decision time + {self.fixed:g} s configured latency"
        return "decision time + the agents' measured latency"
