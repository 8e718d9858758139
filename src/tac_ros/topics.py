"""Topic and service names of the graph (docs/DESIGN.md, data flow), in one place."""

CLOCK = "/clock"
EVENTS = "/grid/events"
FRAMES = "/supervisor/frames"
DECISION = "/coordinator/decision"
DIAGNOSTICS = "/diagnostics"
INJECT_FAULT = "/grid/inject_fault"
#: lockstep (tac.runtime.lockstep): the plant's tick after each step, and the peers' acks
LOCKSTEP_TICK = "/grid/lockstep/tick"
LOCKSTEP_ACK = "/grid/lockstep/ack"


def pmu(pmu_id: str) -> str:
    return f"/grid/pmu/{pmu_id}"


def q_cmd(dc_id: str) -> str:
    return f"/ibr/{dc_id}/q_cmd"


def dc_status(dc_id: str) -> str:
    return f"/ibr/{dc_id}/status"


def set_in_service(dc_id: str) -> str:
    return f"/ibr/{dc_id}/set_in_service"
