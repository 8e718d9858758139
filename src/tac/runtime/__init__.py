"""Online, ROS-free pieces of the node graph: feature capture on the protection signal, the DC
roster (heartbeats, in-service), and the IBR agent's command pipeline. Nodes wrap these."""

from tac.runtime.agent import AgentCore, Applied, Command
from tac.runtime.capture import (
    CapturedY0,
    FeatureCapture,
    channel_flow,
    channel_freq,
    parse_feature_names,
)
from tac.runtime.roster import DcRoster

__all__ = ["AgentCore", "Applied", "CapturedY0", "Command", "DcRoster", "FeatureCapture",
           "channel_flow", "parse_feature_names",
           "channel_freq"]
