"""The user tools on top of the nodes: `tac launch` and graph files, bags, the demo, the scripted
experiments, the benches, the topic / param / fault tools, the live view, and the test harness
with its pytest plugin. The nodes' own glue is tac_ros; nothing there imports this package."""
