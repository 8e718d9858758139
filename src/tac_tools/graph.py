"""Graph files (config/graph/*.yaml): which nodes to start, with which parameters.

    case: kundur                       # the case of every node (given to each, once, here)
    namespace: ""                      # the graph's (tac launch --namespace); "" = root
    nodes:                             # ibr_agent entries with for_each_dc: true are expanded
      - {package: tac_grid_sim, executable: grid_sim, params: config/nodes/kundur.yaml,
         overrides: {real_time_factor: 0.0}}
      - {package: tac_ibr_agents, executable: ibr_agent, for_each_dc: true,
         params: config/nodes/kundur.yaml, overrides: {command_latency: "0.149"}}

Relative paths are relative to the repository root. Overrides win over the params file, whose
sections are resolved for each node's full name (an agent: ``<ns>/ibr/<dc>/ibr_agent``) as rcl
does. A node whose case differs from the graph's is refused.
Per node, as in ros2 launch (tac_tools.launch): ``required`` (its exit stops the graph; default
true for the plant, grid_sim, false otherwise), ``respawn`` and ``respawn_delay`` (seconds).

Authenticated messages (tac.runtime.auth): a graph names its keys, a key pair per node (the
coordinator, the plant, the supervisor, each agent by its DC), and each node is given its own
private key as ``signing_key`` and the folder as ``trusted_keys``:

    keys: auto                         # a fresh key ring per run, in a private temp folder
    keys: {dir: keys/wecc179}          # a lasting one: <name>.key (0600) and <name>.pub
    insecure: true                     # no keys: nothing signed, nothing checked (WARN)

(`tac keys init --graph FILE` makes the second kind). A graph that names none of them refuses
to start; one that names both too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from tac.config import parse_config, read_yaml
from tac.errors import ConfigError
from tac.runtime import auth as auth_names
from tac.runtime import topics
from tac.runtime.topics import join
from tac_ros.params import PARAMS_BY_EXECUTABLE, load_params_file, params_file_values, validate
from tac_ros.workspace import repo_root
from tac_tools.launch import NodeProcess

PLANT_EXECUTABLES = {"grid_sim"}  #: required unless the graph says otherwise


class GraphNode(BaseModel):
    model_config = ConfigDict(extra="forbid")
    package: str
    executable: str
    name: str = ""  # node name; default the executable's (agents: ibr_agent in ibr/<dc>)
    namespace: str = ""  # relative to the graph's; default "" (agents: ibr/<dc_id>)
    params: str = ""
    overrides: dict[str, Any] = Field(default_factory=dict)
    for_each_dc: bool = False
    required: bool | None = None  # None: PLANT_EXECUTABLES are required, other nodes are not
    respawn: bool = False
    respawn_delay: float = Field(0.0, ge=0.0)

    def is_required(self) -> bool:
        return self.executable in PLANT_EXECUTABLES if self.required is None else self.required

    @model_validator(mode="after")
    def _respawn_or_required(self) -> GraphNode:
        if self.respawn and self.is_required():
            raise ValueError(f"{self.executable}: respawn needs required: false (a required "
                             "node's exit stops the graph)")
        return self


class GraphKeys(BaseModel):
    model_config = ConfigDict(extra="forbid")
    dir: str  #: the key ring's folder (relative: to the repository root)

    @model_validator(mode="before")
    @classmethod
    def _old_form(cls, data):
        if isinstance(data, dict) and {"private", "public"} & set(data):
            raise ValueError("keys: {private, public} named the coordinator's pair only; every "
                             "node now has a key pair of its own: run `tac keys init --graph "
                             "FILE` and write the `keys: {dir: ...}` line it prints")
        return data


class GraphSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    case: str = "kundur"
    namespace: str = ""  # the whole graph's (``tac launch --namespace`` overrides); "" = root
    keys: Literal["auto"] | GraphKeys | None = None  # see the module docstring
    insecure: bool = False
    nodes: list[GraphNode]
    _source: str = PrivateAttr("")  # the file it was read from (error messages)


@dataclass(frozen=True)
class Placed:
    """A node of an expanded graph: where it runs and what it is called in logs."""

    node: GraphNode
    namespace: str  #: absolute
    tag: str

    @property
    def fqn(self) -> str:
        return join(self.namespace, self.node.name or self.node.executable)


def _path(p: str) -> Path:
    path = Path(p)
    return path if path.is_absolute() else repo_root() / path


def load_graph(path: str | Path) -> GraphSpec:
    spec = parse_config(GraphSpec, read_yaml(path, "graph file"), source=str(path))
    spec._source = str(path)
    return spec


KEY_NAME_OF = {"grid_sim": auth_names.KEY_PLANT, "supervisor": auth_names.KEY_SUPERVISOR,
               "coordinator": auth_names.KEY_COORDINATOR, "c37_client": auth_names.KEY_PLANT,
               "c37_server": auth_names.KEY_PLANT}  #: executable -> its key (agents: the DC)


def key_ring(spec: GraphSpec, source: str, needed: bool):
    """The graph's key ring (tac.runtime.auth.KeyRing; ``needed``: some node takes keys), or
    None when it says ``insecure``. ``keys: auto`` makes one for this run (tac.runtime.auth.
    ephemeral_keyring); a named folder is checked here, so a bad key is refused before any node
    starts, naming the graph file."""
    from tac.grid import load_case
    from tac.runtime import auth

    if not needed:
        return None
    if spec.insecure and spec.keys is not None:
        raise ConfigError(f"{source}: names keys and says insecure: true; keep one")
    if spec.insecure:
        return None
    if spec.keys is None:
        raise ConfigError(
            f"{source}: no keys for its nodes: add `keys: auto` (a key pair per node, per run), "
            f"or `keys: {{dir: ...}}` (made by `tac keys init --graph {source}`), or `insecure: "
            f"true` to run without authenticated messages")
    names = auth.ring_names(load_case(spec.case, check_network=False).dc_ids)
    if spec.keys == "auto":
        return auth.ephemeral_keyring(names)
    try:
        return auth.check_keyring(_path(spec.keys.dir), names)
    except ConfigError as exc:
        raise ConfigError(f"{source}: keys: {exc}") from None


def key_params(ring, executable: str, dc: str | None) -> dict[str, Any]:
    """A node's key parameters from the graph's ring (``insecure`` when there is none): those
    its model has (c37_server only checks: trusted_keys, no signing_key)."""
    if ring is None:
        return {"insecure": True}
    fields = PARAMS_BY_EXECUTABLE[executable].model_fields
    given = ring.params(dc if executable == "ibr_agent" else KEY_NAME_OF[executable])
    return {k: v for k, v in given.items() if k in fields}


def _param_arg(key: str, value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    text = text.removesuffix("\n...").removesuffix("...").strip()
    return f"{key}:={text}"


def expand(spec: GraphSpec, source: str = "graph", extra: dict[str, dict] | None = None
           ) -> list[tuple[GraphNode, dict[str, Any], dict[str, Any]]]:
    """(node, overrides, final parameter values) per node; agents expanded per DC of the case.

    `extra` {executable: {param: value}} adds overrides on top of the file's (experiments)."""
    from tac.grid import load_case

    if source == "graph" and spec._source:
        source = spec._source
    dc_ids = None
    out = []
    gns = join(spec.namespace, "")
    for n in spec.nodes:
        if n.executable not in PARAMS_BY_EXECUTABLE:
            raise ConfigError(f"{source}: unknown executable {n.executable!r}")
    keyed = {n.executable for n in spec.nodes
             if "trusted_keys" in PARAMS_BY_EXECUTABLE[n.executable].model_fields}
    ring = key_ring(spec, source, bool(keyed))
    for n in spec.nodes:
        model = PARAMS_BY_EXECUTABLE[n.executable]
        shared = {"case": spec.case} if "case" in model.model_fields else {}  # the graph's case
        common = {**shared, **n.overrides, **(extra or {}).get(n.executable, {})}
        targets = [common]
        if n.for_each_dc:
            if dc_ids is None:
                dc_ids = load_case(spec.case, check_network=False).dc_ids
            targets = [{**common, "dc_id": d} for d in dc_ids]
        for over in targets:
            dc = over.get("dc_id") if "dc_id" in model.model_fields else None
            if n.executable in keyed:  # its own key, unless the file gives it one
                over = {**key_params(ring, n.executable, dc), **over}
            ns = join(gns, n.namespace or (topics.agent_namespace("", dc) if dc else ""))
            tag = n.name or (f"{n.executable}_{dc}" if dc else n.executable)
            place = Placed(n, ns, tag)
            base = load_params_file(_path(n.params), model, place.fqn).model_dump() \
                if n.params else {}
            values = validate(model, {**base, **over}, f"{source}: {tag}").model_dump()
            if values.get("case") != spec.case and "case" in values:
                raise ConfigError(f"{source}: {tag} would run case {values['case']!r} in a graph "
                                  f"of case {spec.case!r}: set the case once, in the graph")
            out.append((place, over, values))
    modes = {p.tag: v["lockstep"] for p, _, v in out if "lockstep" in v}
    if len(set(modes.values())) > 1:
        on = sorted(k for k, v in modes.items() if v)
        off = sorted(k for k, v in modes.items() if not v)
        raise ConfigError(f"{source}: lockstep must be the same on every node "
                          f"(on: {on}; off: {off})")
    return out


def processes(spec: GraphSpec, source: str = "graph", extra=None) -> list[NodeProcess]:
    """One `tac run` process per node: the params file, then -p for each override."""
    procs = []
    for place, over, _ in expand(spec, source, extra):
        n = place.node
        args = ["--params-file", str(_path(n.params))] if n.params else []
        for k, v in over.items():
            args += ["-p", _param_arg(k, v)]
        args += clock_remap(spec.namespace)
        procs.append(NodeProcess(n.package, n.executable, args, name=n.name,
                                 required=n.is_required(), respawn=n.respawn,
                                 respawn_delay=n.respawn_delay, namespace=place.namespace,
                                 tag=place.tag))
    return procs


def clock_remap(graph_ns: str) -> list[str]:
    """A namespaced graph keeps its sim time to itself: /clock -> <ns>/clock."""
    ns = join(graph_ns, "")
    return [] if ns == "/" else ["-r", f"{topics.CLOCK}:={join(ns, topics.CLOCK)}"]


def use_sim_time(place: Placed) -> bool:
    if not place.node.params:
        return False
    values = params_file_values(_path(place.node.params), place.fqn)
    return bool(values.get("use_sim_time", False))
