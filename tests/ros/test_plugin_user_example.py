"""The README's pytest example, as a user would write it: the `tac_tools` plugin's fixtures on the
Kundur graph, a fault injected by hand, the coordinator's decision asserted."""

from tac_tools.testing import inject_fault, wait_for_decision


def test_a_fault_at_bus_8_gets_a_decision(tac_graph):
    g = tac_graph("kundur", extra={"grid_sim": {"real_time_factor": 0.0, "horizon_s": 4.0,
                                                "fault_bus": 0}})  # no scheduled fault
    res = inject_fault(g.harness, bus=8, at=1.5)  # the plant's grid/inject_fault service
    assert res.accepted, res.message
    d = wait_for_decision(g.harness, g["/coordinator"], timeout=45.0)
    assert d is not None, "no decision after the fault"
    assert set(d.q) <= {0.0, 1.0}
    assert list(d.excluded_dc_ids) == []
