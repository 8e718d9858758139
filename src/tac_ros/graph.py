"""Graph files (config/graph/*.yaml): which nodes to start, with which parameters.

    case: kundur                       # one IBR agent per DC of this case (ibr_agent entries
    nodes:                             # with for_each_dc: true are expanded)
      - {package: tac_grid_sim, executable: grid_sim, params: config/nodes/grid_sim.yaml,
         overrides: {case: kundur, real_time_factor: 0.0}}
      - {package: tac_ibr_agents, executable: ibr_agent, for_each_dc: true,
         overrides: {command_latency: "0.149"}}

Relative paths are relative to the repository root. Overrides win over the params file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field

from tac.config import parse_config, read_yaml
from tac.errors import ConfigError
from tac_ros.launch import NodeProcess
from tac_ros.params import PARAMS_BY_EXECUTABLE, load_params_file, validate
from tac_ros.workspace import repo_root


class GraphNode(BaseModel):
    model_config = ConfigDict(extra="forbid")
    package: str
    executable: str
    name: str = ""
    params: str = ""
    overrides: dict[str, Any] = Field(default_factory=dict)
    for_each_dc: bool = False


class GraphSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    case: str = "kundur"
    nodes: list[GraphNode]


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
    for n in spec.nodes:
        model = PARAMS_BY_EXECUTABLE.get(n.executable)
        if model is None:
            raise ConfigError(f"{source}: unknown executable {n.executable!r}")
        base = load_params_file(_path(n.params), model).model_dump() if n.params else {}
        common = {**n.overrides, **(extra or {}).get(n.executable, {})}
        targets = [common]
        if n.for_each_dc:
            if dc_ids is None:
                dc_ids = load_case(spec.case).dc_ids
            targets = [{**common, "dc_id": d} for d in dc_ids]
        for over in targets:
            values = validate(model, {**base, **over}, f"{source}: {n.executable}").model_dump()
            name = n.name or (f"ibr_agent_{over['dc_id']}" if n.for_each_dc else n.executable)
            out.append((n.model_copy(update={"name": name}), over, values))
    modes = {n.name: v["lockstep"] for n, _, v in out if "lockstep" in v}
    if len(set(modes.values())) > 1:
        on = sorted(k for k, v in modes.items() if v)
        off = sorted(k for k, v in modes.items() if not v)
        raise ConfigError(f"{source}: lockstep must be the same on every node "
                          f"(on: {on}; off: {off})")
    return out


def processes(spec: GraphSpec, source: str = "graph", extra=None) -> list[NodeProcess]:
    """One `tac run` process per node: the params file, then -p for each override."""
    procs = []
    for n, over, _ in expand(spec, source, extra):
        args = ["--params-file", str(_path(n.params))] if n.params else []
        for k, v in over.items():
            args += ["-p", _param_arg(k, v)]
        procs.append(NodeProcess(n.package, n.executable, args, name=n.name))
    return procs


def use_sim_time(n: GraphNode) -> bool:
    if not n.params:
        return False
    doc = yaml.safe_load(_path(n.params).read_text()) or {}
    section = next(iter(doc.values()), {}) or {}
    return bool((section.get("ros__parameters") or {}).get("use_sim_time", False))
