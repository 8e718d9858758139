"""Node parameters: one pydantic model per node is the single source of names, defaults,
types and descriptions. Nodes declare ROS parameters from it; ``config/nodes/*.yaml`` files are
ros__parameters instances of it, validated by the same model."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from tac.config import read_yaml
from tac.errors import ConfigError


class NodeParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SignedNodeParams(NodeParams):
    """The keys of a node that signs what it sends and checks what it takes (tac.runtime.auth):
    its own private key, the folder of the graph's public keys (`tac keys init --graph FILE`
    makes both; `tac launch` gives them from the graph file's keys)."""

    signing_key: str = Field("", description="this node's Ed25519 private key (PEM, mode 0600: "
                             "<keys>/<its name>.key, the name being coordinator, plant, "
                             "supervisor or the agent's DC); empty: refused unless insecure")
    trusted_keys: str = Field("", description="folder of the graph's public keys (<name>.pub): "
                              "a message this node takes must be signed by its sender's; "
                              "empty: refused unless insecure")
    insecure: bool = Field(False, description="start without keys: what this node sends goes "
                           "unsigned and what it takes is not checked (WARN at start and on "
                           "/diagnostics)")


class VerifyingNodeParams(SignedNodeParams):
    """A node that checks signed statuses, events, frames or batches (an agent checks commands
    only: its command_window_s)."""

    auth_window_s: float = Field(5.0, gt=0, description="a signed status, event, frame or batch "
                                 "stamped more than this many s (sim time) off this node's clock "
                                 "is refused as stale / future")


KEYS = ("signing_key", "trusted_keys", "insecure")  #: per node, never in a shared params file

TUNABLE = {"tunable": True}  #: json_schema_extra of a field that may be set while the node runs


class GridSimParams(VerifyingNodeParams):
    case: str = Field("kundur", description="case name or path (config/cases/<name>.yaml)")
    operating_condition: str = Field("", description="named OC of the case; empty = base")
    engine: Literal["andes", "batch"] = Field(
        "andes", description="simulation engine: andes (reference) | batch (tac.grid.batch, the "
        "engine the WECC-179 data set and model come from)")
    step_s: float = Field(0.0, ge=0, description="plant step, sim s; 0 = the case integration step "
                          "(keeps online y0 identical to the data set's)")
    real_time_factor: float = Field(1.0, ge=0, description="1 = wall-clock pace, >1 faster, 0 = max")
    horizon_s: float = Field(20.0, gt=0, description="stop stepping at this sim time")
    pmu_config: str = Field("", description="PMU placement/impairment YAML; empty = case default")
    fault_bus: int = Field(0, ge=0, description="scheduled fault bus; 0 = none scheduled")
    fault_time_s: float = Field(2.0, ge=0, description="scheduled fault time, sim s")
    fault_duration_s: float = Field(0.05, gt=0, description="fault duration (3 cycles at 60 Hz)")
    result_path: str = Field("", description="at the horizon, write the run (E(t), S, q log) here")
    wait_for_graph_s: float = Field(0.0, ge=0, description="before stepping, wait up to this many "
                                    "wall s for every agent's status and a subscriber on "
                                    "grid/events and on grid/pmu_batch (or on every PMU "
                                    "topic); 0 = start at once")
    lockstep: bool = Field(False, description="deterministic closed loop (tac.runtime.lockstep): "
                           "after each step wait for the supervisor's, coordinator's and agents' "
                           "acks, so a DC command lands at exactly its due step; the real-time "
                           "factor stays an upper bound on pace")
    lockstep_timeout_s: float = Field(30.0, gt=0, description="lockstep: a peer still missing "
                                      "after this many wall s without progress is dropped from "
                                      "the barrier (ERROR naming what it lacked; the run is then "
                                      "not guaranteed deterministic)")


class SupervisorParams(VerifyingNodeParams):
    case: str = Field("kundur", description="case whose PMU placement sets the channels")
    pmu_config: str = Field("", description="the PMU YAML the plant uses (reporting rate)")
    pmu_intake: Literal["batch", "per_pmu"] = Field(
        "batch", description="where samples come from: batch (grid/pmu_batch, one message per "
        "plant step: the concentrator's stream) | per_pmu (grid/pmu/<id>, one message per sample: "
        "PMUs streaming on their own, a bag of them replayed)")
    lag_time_s: float = Field(0.1, ge=0, description="wait deadline before a frame is published",
                              json_schema_extra=TUNABLE)
    repair_method: str = Field("minimal-error",
                               description="statistical | minimal-error | dnn | none")
    poll_period_s: float = Field(0.005, gt=0, description="how often due frames are emitted, sim s")
    diagnostics_period_s: float = Field(1.0, gt=0, description="/diagnostics period, sim s")
    lockstep: bool = Field(False, description="deterministic closed loop (tac.runtime.lockstep): "
                           "samples are taken at the plant's tick time and frames emitted per tick, not by the poll timer; same value on every node of the graph")


class CoordinatorParams(VerifyingNodeParams):
    case: str = Field("kundur", description="case name or path; must match the model's case hash")
    model: str = Field("", description="trained surrogate folder; empty = models/<case>/default")
    steady_state_window_s: float = Field(1.0, gt=0, description="pre-fault p_tl averaging window")
    y0_capture: str = Field(
        "measured+stuck+proxy+extend+fill+deskew", description="how y0 is formed from the "
        "frames (tac.runtime.capture.capture_for; reports/impairments: `tac validate "
        "impairments`): frames = every value, repaired ones included; or measured = each "
        "channel from its measured values only, then any of +stuck = a frequency repeating "
        "one value through the fault is no measurement, +proxy = a frequency with no measured "
        "report in y02's span is read at the nearest other PMU bus, +extend = a generator "
        "with none in the span waits for its next measured reports, +fill = a channel with no "
        "value at all takes the model's training mean, +deskew = each frequency read at its "
        "PMU clock's offset (found from the voltage jumps at the fault); a decision on y0 not "
        "wholly measured says so")

    @field_validator("y0_capture")
    @classmethod
    def _capture(cls, v: str) -> str:
        from tac.runtime.capture import capture_steps

        try:
            capture_steps(v)
        except ConfigError as e:
            raise ValueError(str(e)) from None
        return v

    heartbeat_timeout_s: float = Field(1.0, gt=0, description="agent silent -> left out")
    search: str = Field("auto", description="auto | exhaustive | sequential | local")
    compute_latency: str = Field("0.0", description="injected compute latency (sim s), Latency YAML",
                                 json_schema_extra=TUNABLE)
    lockstep: bool = Field(False, description="deterministic closed loop (tac.runtime.lockstep): "
                           "events and frames are handled per plant tick, now = the tick time; same value on every node of the graph")
    expected_latency: str = Field("measured", description="a delay-aware model is asked for "
                                  "switching at (time to the decision + this command latency) "
                                  "after clearing: 'measured' (the agents' confirmed latency; "
                                  "tac.runtime.switch_delay) or a number of s; a delay-blind "
                                  "model ignores it", json_schema_extra=TUNABLE)


class IbrAgentParams(SignedNodeParams):
    case: str = Field("kundur", description="the graph's case: dc_id must be one of its DCs")
    dc_id: str = Field("", description="damping controller this agent drives (a DC of the case)")
    in_service: bool = Field(True, description="in service (False: commands are ignored and the "
                             "coordinator leaves this DC out)", json_schema_extra=TUNABLE)
    command_latency: str = Field("0.0", description="injected command latency (sim s), Latency YAML,"
                                 " e.g. 0.149 or {kind: uniform, low: 0.1, high: 0.2, loss: 0.1}",
                                 json_schema_extra=TUNABLE)
    heartbeat_period_s: float = Field(0.1, gt=0, description="DcStatus heartbeat period, sim s")
    seed: int = Field(0, description="random seed of the injected impairments")
    lockstep: bool = Field(False, description="deterministic closed loop (tac.runtime.lockstep): "
                           "commands are applied on the plant's ticks, at stamp + latency; same value on every node of the graph")
    command_window_s: float = Field(2.0, gt=0, description="a signed command stamped more than "
                                    "this many s (node clock: sim time) before or after the "
                                    "agent's clock is refused as stale / future")


class ViewParams(NodeParams):
    host: str = Field("127.0.0.1", description="address the Foxglove WebSocket server binds; "
                      "a non-loopback one is refused unless allow_remote")
    port: int = Field(8765, ge=0, le=65535, description="its TCP port; 0 = any free one (logged)")
    allow_remote: bool = Field(False, description="serve on a non-loopback host: the protocol "
                               "has no authentication, anyone who reaches the port sees every "
                               "topic")
    backlog: int = Field(1024, ge=16, description="messages queued per client; a slow client "
                         "loses the oldest ones, the graph never waits for it")
    discover_period_s: float = Field(1.0, gt=0, description="look for new topics this often "
                                     "(wall s)")
    diagnostics_period_s: float = Field(5.0, gt=0, description="/diagnostics period: clients, "
                                        "messages forwarded (wall s)")


class C37ServerParams(NodeParams):
    """`c37_server` (tac_c37): grid/pmu_batch served as IEEE C37.118.2 over TCP (tac.c37). It
    signs nothing: it checks the plant's signature on the batches (trusted_keys)."""

    trusted_keys: str = Field("", description="folder of the graph's public keys: a batch must "
                              "be signed by plant.pub; empty: refused unless insecure")
    insecure: bool = Field(False, description="serve batches unchecked (WARN at start and on "
                           "/diagnostics)")
    auth_window_s: float = Field(5.0, gt=0, description="a batch stamped more than this many s "
                                 "off this node's clock is refused as stale / future")

    case: str = Field("kundur", description="the graph's case: its PMU placement makes the CFG-2")
    pmu_config: str = Field("", description="the PMU YAML the plant uses (reporting rate)")
    host: str = Field("127.0.0.1", description="address the C37 servers bind (a PDC connects)")
    port: int = Field(4712, ge=0, le=65535, description="TCP port of the concentrated stream "
                      "(every PMU's block in one frame, ID code pdc_idcode); 0 = any free one "
                      "(logged)")
    per_pmu_base_port: int = Field(0, ge=0, le=65535, description="> 0: PMU i (the case's order) "
                                   "also has its own stream on this port + i (ID code = its "
                                   "bus); 0 = none")
    pdc_idcode: int = Field(65000, ge=1, le=65534, description="ID code of the concentrated stream")
    format: Literal["float", "int16"] = Field("float", description="number format of phasors, "
                                              "analogs and FREQ/DFREQ (int16: 16-bit integers "
                                              "with the CFG's scales)")
    freq_format: Literal["", "float", "int16"] = Field("", description="FREQ/DFREQ's own format; "
                                                       "empty = format")
    wait_s: float = Field(0.1, ge=0, description="concentrated stream: a slot is sent once every "
                          "PMU is in or this many s (sim) after its time; a PMU missing then is "
                          "sent absent (STAT bits 15-14 = 10)")
    soc_offset_s: float = Field(0.0, ge=0, description="SOC = sample stamp + this (s): 0 sends "
                                "sim time as is (1970); e.g. the run's start in Unix time")
    time_quality: int = Field(0, ge=0, le=7, description="STAT bits 8-6 of a PMU in sync")
    diagnostics_period_s: float = Field(1.0, gt=0, description="/diagnostics period (wall s)")


class C37ClientParams(SignedNodeParams):
    """`c37_client` (tac_c37): a C37.118.2 server (a PMU, a PDC) read into signed
    grid/pmu_batch (signing_key: the plant's key)."""

    case: str = Field("kundur", description="the graph's case: the PMU ids the batches carry")
    pmu_config: str = Field("", description="the PMU YAML of the graph (reporting rate: a CFG "
                            "at another data rate is refused)")
    host: str = Field("127.0.0.1", description="the C37 server to read")
    port: int = Field(4712, ge=1, le=65535, description="its TCP port")
    mapping: str = Field("", description="YAML (tac.c37.mapping.StreamMap) tying the stream's ID "
                         "codes and channel names to the case's PMU ids; empty = the map "
                         "c37_server serves for the case (ID code = bus)")
    soc_offset_s: float = Field(0.0, ge=0, description="sample stamp = SOC + FRACSEC - this (s)")
    per_pmu_topics: bool = Field(False, description="also publish grid/pmu/<id> (unsigned "
                                 "PmuSamples)")
    backoff_s: float = Field(0.5, gt=0, description="reconnect after this many s, doubling")
    backoff_max_s: float = Field(10.0, gt=0, description="the longest wait between reconnects")
    diagnostics_period_s: float = Field(1.0, gt=0, description="/diagnostics period (wall s)")


def latency(spec: str, name: str):
    """A `tac.latency.Latency` from its YAML text (a number = fixed seconds)."""
    from tac.latency import Latency, parse_config

    try:
        data = yaml.safe_load(spec) if spec.strip() else 0.0
    except yaml.YAMLError as exc:
        raise ConfigError(f"parameter {name}: not YAML: {exc}") from exc
    return parse_config(Latency, data, source=f"parameter {name}")


PARAMS_BY_EXECUTABLE: dict[str, type[NodeParams]] = {
    "grid_sim": GridSimParams,
    "supervisor": SupervisorParams,
    "coordinator": CoordinatorParams,
    "ibr_agent": IbrAgentParams,
    "view": ViewParams,
    "c37_server": C37ServerParams,
    "c37_client": C37ClientParams,
}
EXECUTABLE_BY_PARAMS = {m: e for e, m in PARAMS_BY_EXECUTABLE.items()}


@dataclass(frozen=True)
class ParamInfo:
    default: Any
    description: str
    tunable: bool  #: may be set while the node runs; the others are read-only
    low: float | None = None  #: inclusive bounds from the schema (gt/lt count as ge/le)
    high: float | None = None


def describe(model: type[NodeParams]) -> dict[str, ParamInfo]:
    """{name: ParamInfo} for declaring ROS parameters."""
    out = {}
    for name, field in model.model_fields.items():
        bounds = {a: getattr(m, a) for m in field.metadata for a in ("ge", "gt", "le", "lt")
                  if getattr(m, a, None) is not None}
        low = bounds.get("ge", bounds.get("gt"))
        high = bounds.get("le", bounds.get("lt"))
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        out[name] = ParamInfo(field.get_default(call_default_factory=True),
                              field.description or "", bool(extra.get("tunable")), low, high)
    return out


def validate(model: type[NodeParams], values: dict[str, Any], source: str) -> NodeParams:
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        errs = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
        raise ConfigError(f"{source}: invalid parameters for {model.__name__}: {errs}") from exc


def _key_pattern(key: str) -> re.Pattern:
    """rcl's node-name wildcards in a params file: ``**`` any namespaces, ``*`` one token."""
    parts = []
    for tok in key.strip("/").split("/"):
        parts.append("(/[^/]+)*" if tok == "**" else "/[^/]+" if tok == "*" else "/" + re.escape(tok))
    return re.compile("^" + "".join(parts) + "$")


def _read_params_doc(path: Path) -> dict:
    doc = read_yaml(path, "parameters file")
    if not isinstance(doc, dict) or not doc:
        raise ConfigError(f"{path}: expected '<node>: {{ros__parameters: {{...}}}}'")
    return doc


def params_file_values(path: str | Path, node: str, doc: dict | None = None) -> dict[str, Any]:
    """The ros__parameters a params file gives the node ``node`` (fully qualified, e.g.
    ``/ibr/dc63/ibr_agent``), merged over every matching section in file order, as rcl does."""
    path = Path(path)
    doc = _read_params_doc(path) if doc is None else doc
    values: dict[str, Any] = {}
    for key, section in doc.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError(f"{path}: missing 'ros__parameters' under {key!r}")
        if _key_pattern(str(key)).match(node if node.startswith("/") else "/" + node):
            values.update(section["ros__parameters"] or {})
    return values


def load_params_file(path: str | Path, model: type[NodeParams], node: str | None = None
                     ) -> NodeParams:
    """Validate what a ros__parameters YAML gives ``node`` (default ``/<executable>``) against
    `model`. Keys of a catch-all ``/**`` section that are no field of `model` are left to the
    nodes they belong to; a key that is no node's parameter at all is an error."""
    path = Path(path)
    node = node or "/" + EXECUTABLE_BY_PARAMS[model]
    doc = _read_params_doc(path)
    values = params_file_values(path, node, doc)
    values.pop("use_sim_time", None)  # rclpy's own parameter, allowed in every file
    shared = {k for key, sec in doc.items() if str(key).strip("/") == "**"
              for k in (sec.get("ros__parameters") or {})}
    others = {f for m in PARAMS_BY_EXECUTABLE.values() for f in m.model_fields}
    for k in (shared & others) - set(model.model_fields):
        values.pop(k, None)  # another node's parameter; unknown ones stay and are reported
    if not values and not any(_key_pattern(str(k)).match(node) for k in doc):
        raise ConfigError(f"{path}: no section for node {node}")
    return validate(model, values, f"{path} ({node})")


#: node -> its parameter model, in the graph's order (docs/DESIGN.md "Node parameters")
NODE_PARAMS: dict[str, type[NodeParams]] = {
    "grid_sim": GridSimParams, "supervisor": SupervisorParams, "coordinator": CoordinatorParams,
    "ibr_agent": IbrAgentParams, "view": ViewParams, "c37_server": C37ServerParams,
    "c37_client": C37ClientParams}


def markdown_tables() -> str:
    """The parameter tables of docs/DESIGN.md, from the models (``python -m tac_ros.params``
    prints them; tests/unit/test_design_doc.py checks the document holds exactly these)."""
    out = []
    for node, model in NODE_PARAMS.items():
        out += [f"**{node}**", "", "| parameter | default | set while running | meaning |",
                "|---|---|---|---|"]
        for name, f in model.model_fields.items():
            default = json.dumps(f.default)
            tunable = "yes" if (f.json_schema_extra or {}).get("tunable") else ""
            text = (f.description or "").replace("|", "\\|")
            out.append(f"| `{name}` | `{default}` | {tunable} | {text} |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    print(markdown_tables(), end="")
