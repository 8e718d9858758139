"""Topic and service names of the graph (docs/DESIGN.md, data flow), in one place.

Names are relative, so ``--ros-args -r __ns:=/area_a`` moves a node, and a graph started in a
namespace (``tac launch GRAPH --namespace /area_a``) is isolated from another in the same domain.
Two names stay absolute, as ROS users expect: ``/clock`` (rclpy's time source listens there: a
namespaced graph remaps it, ``-r /clock:=/area_a/clock``) and ``/diagnostics`` (one aggregator per
domain; each status carries its node's full name). An agent lives in ``<graph ns>/ibr/<dc>``;
its topics are ``<graph ns>/ibr/<dc>/...`` (:func:`agent_graph_namespace`).
"""

from __future__ import annotations

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
EVENTS = "grid/events"
ENERGY = "grid/energy"  #: the plant's E(t) and E(t)/E(t0) after each step (tac_msgs/PlantEnergy)
#: every PMU sample of a plant step in one message (tac_msgs/PmuBatch; tac.runtime.pmu_batch)
PMU_BATCH = "grid/pmu_batch"
FRAMES = "supervisor/frames"
DECISION = "coordinator/decision"
INJECT_FAULT = "grid/inject_fault"
#: lockstep (tac.runtime.lockstep): the plant's tick after each step, and the peers' acks
LOCKSTEP_TICK = "grid/lockstep/tick"
LOCKSTEP_ACK = "grid/lockstep/ack"
AGENTS = "ibr"  #: agents' namespace (relative to the graph's)
#: the live view's derived channels (Foxglove only, not ROS topics: tac_tools.view)
VIEW_DECISION = "/tac_view/decision"


def pmu(pmu_id: str) -> str:
    return f"grid/pmu/{pmu_id}"


def q_cmd(dc_id: str) -> str:
    return f"{AGENTS}/{dc_id}/q_cmd"


def dc_status(dc_id: str) -> str:
    return f"{AGENTS}/{dc_id}/status"


def view_dc(dc_id: str) -> str:
    """The live view's derived on/off channel of a DC (Foxglove only)."""
    return f"/tac_view/dc/{dc_id}"


def set_in_service(dc_id: str) -> str:
    return f"{AGENTS}/{dc_id}/set_in_service"


def agent_namespace(graph_ns: str, dc_id: str) -> str:
    """Where the agent of ``dc_id`` runs: ``<graph ns>/ibr/<dc>``."""
    return join(graph_ns, f"{AGENTS}/{dc_id}")


def agent_graph_namespace(node_ns: str, dc_id: str) -> str:
    """The graph's namespace seen from an agent's node namespace: ``/a/ibr/dc6`` -> ``/a``
    (an agent started without its ``/ibr/<dc>`` namespace is taken to sit in the graph's)."""
    suffix = f"/{AGENTS}/{dc_id}"
    ns = node_ns.rstrip("/")
    return (ns[: -len(suffix)] or "/") if ns.endswith(suffix) else (ns or "/")


def join(ns: str, rel: str) -> str:
    """``ns`` + ``rel`` as one absolute name."""
    return "/" + "/".join(p for p in (ns.strip("/"), rel.strip("/")) if p)


def resolved(ns: str, name: str) -> str:
    """The absolute name a node in namespace ``ns`` gives ``name`` (absolute names stay)."""
    return name if name.startswith("/") else join(ns, name)
