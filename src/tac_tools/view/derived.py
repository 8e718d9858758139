"""The live view's derived channels (ROS-free): the decision as a readable summary, and each DC's
on/off. Each function takes a decoded message and returns (JSON value, None) or (None, reason to
drop it): a malformed message is reported, never raised."""

from __future__ import annotations

import math
from typing import Any

from tac.runtime import message_checks as validate

DECISION_SCHEMA = {
    "type": "object", "title": "tac_view/DecisionSummary",
    "properties": {
        "text": {"type": "string", "description": "the decision in one line"},
        "decision_id": {"type": "integer"}, "event_id": {"type": "integer"},
        "on": {"type": "array", "items": {"type": "string"}},
        "off": {"type": "array", "items": {"type": "string"}},
        "excluded": {"type": "array", "items": {"type": "string"}},
        "ta_chosen": {"type": "number"}, "ta_all_off": {"type": "number"},
        "reduction_pct": {"type": "number", "description": "estimated S vs all off, %"},
        "inference_ms": {"type": "number"}, "model_id": {"type": "string"},
    },
}
DC_SCHEMA = {
    "type": "object", "title": "tac_view/DcOnOff",
    "properties": {
        "dc": {"type": "string"},
        "on": {"type": "integer", "description": "1 = damping controller switched on"},
        "in_service": {"type": "boolean"}, "decision_id": {"type": "integer"},
    },
}


def decision_summary(msg) -> tuple[dict[str, Any] | None, str | None]:
    """A CoordinationDecision as a summary (one line of text and its parts)."""
    dcs, q = list(msg.dc_ids), [float(v) for v in msg.q]
    if len(dcs) != len(q):
        return None, f"{len(dcs)} dc_ids but {len(q)} q values"
    if any(v not in (0.0, 1.0) for v in q):
        return None, f"q must be 0 or 1, got {q}"
    why = validate.finite([("ta_chosen", msg.ta_chosen), ("ta_all_off", msg.ta_all_off),
                           ("inference_time_s", msg.inference_time_s)])
    if why is not None:
        return None, why
    on = [d for d, v in zip(dcs, q, strict=True) if v == 1.0]
    off = [d for d, v in zip(dcs, q, strict=True) if v == 0.0]
    red = 100.0 * (1.0 - msg.ta_chosen / msg.ta_all_off) if msg.ta_all_off > 0 else math.nan
    excluded = list(msg.excluded_dc_ids)
    text = (f"decision {msg.decision_id} (event {msg.event_id}): on {', '.join(on) or 'none'}; "
            f"off {', '.join(off) or 'none'}"
            + (f"; excluded {', '.join(excluded)}" if excluded else "")
            + f"; estimated S {msg.ta_chosen:.4g} vs {msg.ta_all_off:.4g} all off"
            + (f" ({red:.1f} % less)" if math.isfinite(red) else "")
            + f"; {msg.inference_time_s * 1e3:.2f} ms")
    return {"text": text, "decision_id": int(msg.decision_id), "event_id": int(msg.event_id),
            "on": on, "off": off, "excluded": excluded, "ta_chosen": float(msg.ta_chosen),
            "ta_all_off": float(msg.ta_all_off),
            "reduction_pct": red if math.isfinite(red) else None,
            "inference_ms": float(msg.inference_time_s) * 1e3, "model_id": msg.model_id}, None


def dc_on_off(msg, dc_id: str) -> tuple[dict[str, Any] | None, str | None]:
    """A DcStatus as the DC's on/off (on: in service and q = 1)."""
    why = validate.dc_status(msg, dc_id, [dc_id], None)
    if why is not None:
        return None, why
    on = int(bool(msg.in_service) and msg.applied_q == 1.0)
    return {"dc": dc_id, "on": on, "in_service": bool(msg.in_service),
            "decision_id": int(msg.decision_id)}, None
