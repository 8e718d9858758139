"""The record of a plant run, in one place: what grid_sim writes at its horizon (``result_path``)
and what `tac demo`, `tac bench graph` and `tac bench view` read back. E(t) goes to
``<path>.npz``, the rest to ``<path>.json``, each written atomically."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError

APPLIED, CLEARED = 0, 1  #: PlantEvent kinds (FaultEvent.KIND_*)


@dataclass(frozen=True)
class RunEvent:
    event_id: int
    kind: int  #: APPLIED or CLEARED
    bus: int
    t: float


@dataclass(frozen=True)
class QChange:
    t: float  #: sim time the q acts from
    dc_id: str
    q: float


@dataclass
class RunResult:
    case: str
    S: float  #: Total Action from t0 to the end of the run
    t0: float  #: the last clearing (or the run's start)
    q_log: list[QChange]
    events: list[RunEvent]
    real_time_factor: float
    failed: str = ""  #: why the simulation stopped early ('' when it reached the horizon)
    lockstep: dict | None = None  #: the barrier's summary under lockstep
    t: np.ndarray | None = field(default=None, repr=False)  #: E(t)'s times (the .npz)
    E: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def of_plant(cls, res: dict, case: str, rtf: float, failed: str = "",
                 lockstep: dict | None = None) -> RunResult:
        """From tac.runtime.plant.PlantRunner.result()."""
        return cls(case=case, S=float(res["S"]), t0=float(res["t0"]),
                   q_log=[QChange(float(t), dc, float(q)) for t, dc, q in res["q_log"]],
                   events=[RunEvent(int(i), int(k), int(b), float(t))
                           for i, k, b, t in res["events"]],
                   real_time_factor=float(rtf), failed=failed, lockstep=lockstep,
                   t=np.asarray(res["t"]), E=np.asarray(res["E"]))

    def clearings(self) -> list[float]:
        return [e.t for e in self.events if e.kind == CLEARED]

    def write(self, path: str | Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if self.t is not None:
            tmp = path.with_suffix(".tmp.npz")
            np.savez_compressed(tmp, t=self.t, E=self.E)
            tmp.replace(path.with_suffix(".npz"))
        summary = {k: v for k, v in asdict(self).items() if k not in ("t", "E")}
        summary["q_log"] = [[c.t, c.dc_id, c.q] for c in self.q_log]
        summary["events"] = [[e.event_id, e.kind, e.bus, e.t] for e in self.events]
        tmp = path.with_suffix(".tmp.json")
        tmp.write_text(json.dumps(summary, indent=2))
        tmp.replace(path.with_suffix(".json"))

    @classmethod
    def read(cls, path: str | Path, with_trace: bool = False) -> RunResult:
        """The run written at ``path`` (its .json; with ``with_trace`` its .npz too)."""
        path = Path(path)
        js = path.with_suffix(".json")
        try:
            d = json.loads(js.read_text())
            out = cls(case=str(d["case"]), S=float(d["S"]), t0=float(d["t0"]),
                      q_log=[QChange(float(t), str(dc), float(q)) for t, dc, q in d["q_log"]],
                      events=[RunEvent(int(i), int(k), int(b), float(t))
                              for i, k, b, t in d["events"]],
                      real_time_factor=float(d["real_time_factor"]),
                      failed=str(d.get("failed", "")), lockstep=d.get("lockstep"))
        except OSError as exc:
            raise ArtifactError(f"{js}: cannot read the plant's run result: {exc}") from exc
        except (ValueError, KeyError, TypeError) as exc:
            raise ArtifactError(f"{js}: not a plant run result ({type(exc).__name__}: {exc})"
                                ) from exc
        if not math.isfinite(out.S) and not out.failed:
            raise ArtifactError(f"{js}: S is {out.S} but the run did not fail")
        if with_trace:
            with np.load(path.with_suffix(".npz")) as z:
                out.t, out.E = z["t"], z["E"]
        return out
