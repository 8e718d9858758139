"""Total Action of one (fault, combination) on the ANDES engine, as Algorithm 1 runs it:
reset, fault at t_fault, cleared at t_clear, combination switched at t_switch, S = int E dt
from t_clear to t_end (the same steps as tac.grid.algorithm1.total_action_batch, written out
here so the study does not depend on that module while it is being edited)."""
import numpy as np
from tac.energy import oscillation_energy, total_action
from tac.errors import SimulationError


def andes_ta(case, eng, fault, combo, t_end=None):
    sp = case.spec
    t_end = sp.t_end if t_end is None else t_end
    fault = fault.resolved(case)
    eng.reset()
    eng.schedule_fault(fault)
    stage = "pre-switch"
    try:
        eng.advance_to(sp.t_switch)
        stage = "post-switch"
        for dc, q in zip(case.dc_ids, combo, strict=True):
            eng.set_q(dc, int(q))
        eng.advance_to(t_end)
    except SimulationError as exc:
        return False, float("nan"), f"{stage}: {exc}"
    t, w = eng.speed_trace()
    E = oscillation_energy(w, eng.machine_H, 2 * np.pi * sp.f_nominal)
    return True, float(total_action(t, E, t0=fault.t_clear, t_end=t_end)), ""
