"""The plant: cases, operating conditions, faults and simulation engines (ANDES reference).

    case = load_case("kundur")                      # or "wecc179", or a path to a YAML file
    case.dc_ids, case.tie_lines, case.gen_buses, case.reference_bus, case.fault_buses, case.pmus
    oc = case.oc("OC2")                             # case.operating_conditions(); sample_oc(case, seed)
    eng = make_engine("andes", case, oc)            # Engine: t, advance(dt), advance_to(t),
    eng.schedule_fault(Fault.for_case(case, 8))     #   apply_fault(bus)/clear_fault(), set_q(dc, q),
    eng.advance_to(2.55); eng.set_q("dc7", 1)       #   q(), measure() -> Measurements, reset(),
    eng.advance_to(20.0); t, w = eng.speed_trace()  #   speed_trace(), machine_H
    res = total_action_batch(case, oc, 8)           # BatchResult: combos, S, ok, reasons, y01, y02

Units: frequencies Hz, speeds pu, voltages pu / rad, line flows MW ("a-b" = all circuits a->b),
H in s on the system base (100 MVA), S in pu*s on the system base (tac.energy).
"""

from tac.grid.case import Case, load_case
from tac.grid.combination_runs import total_action_batch
from tac.grid.engine import BatchResult, Engine, Measurements
from tac.grid.factory import make_engine, sample_oc
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition

__all__ = [
    "BatchResult",
    "Case",
    "Engine",
    "Fault",
    "Measurements",
    "OperatingCondition",
    "load_case",
    "make_engine",
    "sample_oc",
    "total_action_batch",
]
