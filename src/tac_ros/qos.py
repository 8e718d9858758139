"""QoS profiles of the graph's topics (one place)."""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: PMU samples: best effort, like a UDP C37.118 stream; the supervisor repairs what is lost.
PMU = qos_profile_sensor_data
#: frames, events, commands, statuses: reliable, modest depth.
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
#: decisions: late joiners (a recorder, a dashboard) still get the last one.
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
#: /clock
CLOCK = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: lockstep tick: late joiners get the current one (the plant republishes it while it waits)
TICK = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
#: lockstep acks: every peer's, in order
ACK = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                 history=HistoryPolicy.KEEP_LAST)
