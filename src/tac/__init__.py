"""TAC: Total-Action Coordination of damping controllers (ROS-free core)."""

__version__ = "0.1.0"
