"""Issue 29's closed loop: plant -> c37_server -> IEEE C37.118.2 over loopback TCP -> c37_client
-> supervisor -> coordinator -> agents -> plant, the Kundur graph in one process (real time,
`keys: auto`). The plant's batches are remapped off grid/pmu_batch (plant/pmu_batch, the
server's input); the client publishes grid/pmu_batch, signed as the plant, which the supervisor
reads as it would the plant's. It decides the same as the graph over ROS alone."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.andes]

PLANT = {"real_time_factor": 1.0, "horizon_s": 5.5, "fault_bus": 8, "fault_time_s": 3.0,
         "wait_for_graph_s": 60.0}
EXTRA = {"grid_sim": PLANT, "supervisor": {"lag_time_s": 0.3}}  # (C37 adds a hop: headroom)
HW = "plant/pmu_batch"  #: the plant's batches, the C37 server's input


def _decide(h, nodes, timeout=90.0):
    sim, coord = nodes["grid_sim"], nodes["coordinator"]
    assert h.spin_until(lambda: sim.done, timeout), f"plant stuck at t={sim.plant.t:.2f}"
    assert coord.last_decision is not None, "no decision"
    return coord.last_decision


def test_the_graph_through_c37_decides_as_over_ros_alone(repo, tac_graph):
    from tac_c37.c37_client_node import C37ClientNode
    from tac_c37.c37_server_node import C37ServerNode

    from tac.runtime import topics
    from tac_grid_sim.grid_sim_node import GridSimNode
    from tac_tools.graph import load_graph
    from tac_tools.inprocess import build_nodes
    from tac_tools.testing import RosHarness

    reference = _decide((g := tac_graph("kundur", extra=EXTRA)).harness,
                        {"grid_sim": g.grid_sim, "coordinator": g.coordinator})

    spec = load_graph(repo / "config" / "graph" / "kundur.yaml")
    spec.nodes = [n for n in spec.nodes if n.executable != "grid_sim"]
    h = RosHarness()
    try:
        nodes = {n.get_fully_qualified_name().lstrip("/"): h.add(n)
                 for n in build_nodes(spec, h.context, extra=EXTRA)}
        ring = nodes["coordinator"].params.trusted_keys  # the run's ring (keys: auto)
        keys = {"signing_key": f"{ring}/plant.key", "trusted_keys": ring}
        plant_file = repo / "config" / "nodes" / "kundur.yaml"
        sim = h.add(GridSimNode(context=h.context, cli_args=[
            "--ros-args", "--params-file", str(plant_file), "-r", f"{topics.PMU_BATCH}:={HW}"],
            parameter_overrides=[Parameter(k, value=v) for k, v in {**PLANT, **keys}.items()]))
        server = h.add(C37ServerNode(context=h.context, cli_args=[
            "--ros-args", "-r", f"{topics.PMU_BATCH}:={HW}"], parameter_overrides=[
            Parameter("case", value="kundur"), Parameter("port", value=0),
            Parameter("trusted_keys", value=ring), Parameter("use_sim_time", value=True)]))
        client = h.add(C37ClientNode(context=h.context, parameter_overrides=[
            Parameter("case", value="kundur"), Parameter("port", value=server.port),
            Parameter("backoff_s", value=0.1), Parameter("use_sim_time", value=True),
            *[Parameter(k, value=v) for k, v in keys.items()]]))
        nodes["grid_sim"] = sim
        d = _decide(h, nodes)
        sup = nodes["supervisor"]
        assert sup.app.batch_auth.rejected == 0 and sup.app.batch_auth.accepted > 100
        assert client.diag.dropped == 0
    finally:
        h.close()
    assert list(d.q) == list(reference.q), (list(d.q), list(reference.q))
    assert d.ta_chosen == pytest.approx(reference.ta_chosen, rel=1e-3)
    assert list(d.excluded_dc_ids) == [] and list(d.partial_channels) == []
