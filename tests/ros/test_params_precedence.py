"""The shipped per-case params files behave as a user expects under rcl's rules: the node's own
section applies wherever the node runs, the case comes from /**, and a command-line -p wins."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("extra", [[], ["-p", "horizon_s:=7.5", "-p", "dc_id:=dc9"]])
def test_case_file_sections_and_command_line_overrides(repo, extra):
    import rclpy

    from tac_ros.params import params_file_values

    path = repo / "config" / "nodes" / "kundur.yaml"
    ctx = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path), *extra], context=ctx)
    try:
        plant = rclpy.create_node("grid_sim", namespace="/area_a", context=ctx)
        agent = rclpy.create_node("ibr_agent", namespace="/area_a/ibr/dc9", context=ctx)
        want = params_file_values(path, "/area_a/grid_sim")
        assert plant.declare_parameter("case", "").value == "kundur"
        assert plant.declare_parameter("horizon_s", 0.0).value == (
            7.5 if extra else want["horizon_s"])
        assert agent.get_parameter("use_sim_time").value is True
        assert agent.declare_parameter("dc_id", "").value == ("dc9" if extra else "")
        assert plant.get_parameter("use_sim_time").value is False
    finally:
        rclpy.try_shutdown(context=ctx)
