"""The launcher's failure summary lists nodes in the graph's order, whatever order two nodes
killed at once exited in (each node's own exits in the order they came)."""

from tac_ros.launch import NodeProcess, ProcessGroup


def test_failures_are_in_graph_order():
    nodes = [NodeProcess("tac_grid_sim", "grid_sim"),
             *(NodeProcess("tac_ibr_agents", "ibr_agent", tag=f"ibr_agent_{dc}")
               for dc in ("dc6", "dc7", "dc9"))]
    group = ProcessGroup(nodes, env={})
    group.failures = [("ibr_agent_dc7", -9), ("ibr_agent_dc6", -9), ("ibr_agent_dc6", 1)]
    assert group.failed([]) == [("ibr_agent_dc6", -9), ("ibr_agent_dc6", 1), ("ibr_agent_dc7", -9)]
