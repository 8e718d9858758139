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
Per node, as in ros2 launch (tac_ros.launch): ``required`` (its exit stops the graph; default
true for the plant, grid_sim, false otherwise), ``respawn`` and ``respawn_delay`` (seconds).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

from tac.config import parse_config, read_yaml
from tac.errors import ConfigError
from tac_ros import topics
from tac_ros.launch import NodeProcess
from tac_ros.params import PARAMS_BY_EXECUTABLE, load_params_file, params_file_values, validate
from tac_ros.topics import join
from tac_ros.workspace import repo_root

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


class GraphSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    case: str = "kundur"
    namespace: str = ""  # the whole graph's (``tac launch --namespace`` overrides); "" = root
    nodes: list[GraphNode]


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
    return parse_config(GraphSpec, read_yaml(path, "graph file"), source=str(path))


def _param_arg(key: str, value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    text = text.removesuffix("\n...").removesuffix("...").strip()
    return f"{key}:={text}"


def expand(spec: GraphSpec, source: str = "graph", extra: dict[str, dict] | None = None
           ) -> list[tuple[GraphNode, dict[str, Any], dict[str, Any]]]:
    """(node, overrides, final parameter values) per node; agents expanded per DC of the case.

    `extra` {executable: {param: value}} adds overrides on top of the file's (experiments)."""
    from tac.grid import load_case

    dc_ids = None
    out = []
    gns = join(spec.namespace, "")
    for n in spec.nodes:
        model = PARAMS_BY_EXECUTABLE.get(n.executable)
        if model is None:
            raise ConfigError(f"{source}: unknown executable {n.executable!r}")
        shared = {"case": spec.case} if "case" in model.model_fields else {}  # the graph's case
        common = {**shared, **n.overrides, **(extra or {}).get(n.executable, {})}
        targets = [common]
        if n.for_each_dc:
            if dc_ids is None:
                dc_ids = load_case(spec.case, check_network=False).dc_ids
            targets = [{**common, "dc_id": d} for d in dc_ids]
        for over in targets:
            dc = over.get("dc_id") if "dc_id" in model.model_fields else None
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
