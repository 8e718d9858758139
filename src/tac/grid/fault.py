"""Disturbances: a three-phase fault to ground at a bus, applied and cleared at given times."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Fault:
    bus: int
    t_fault: float = 2.0
    t_clear: float = 2.05  # 3 cycles at 60 Hz
    xf: float | None = None  # fault reactance (pu, system base); None: the case's value for the bus
    rf: float = 0.0

    def __post_init__(self) -> None:
        if not self.t_clear > self.t_fault:
            raise ValueError(
                f"fault at bus {self.bus}: t_clear {self.t_clear} <= t_fault {self.t_fault}"
            )

    def resolved(self, case) -> Fault:
        """This fault with ``xf`` filled in from the case."""
        if self.xf is not None:
            return self
        return Fault(self.bus, self.t_fault, self.t_clear, case.xf(self.bus), self.rf)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def for_case(cls, case, bus: int) -> Fault:
        s = case.spec
        return cls(bus=bus, t_fault=s.t_fault, t_clear=s.t_clear, xf=case.xf(bus))
