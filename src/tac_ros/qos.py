"""QoS profiles of the graph's topics (one place)."""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: PMU samples: best effort, like a UDP C37.118 stream; the supervisor repairs what is lost.
#: Depth 20 (sensor data's 5, deeper): a plant making up a late tick sends two steps' samples
#: at once, and a busy subscriber must not lose them in its own queue.
PMU = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT,
                 history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: frames, events, commands, statuses: reliable, modest depth.
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
#: decisions: late joiners (a recorder, a dashboard) still get the last one.
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
#: the live view's subscriptions (tac_tools.view): best effort, so a busy viewer loses messages
#: instead of holding up a reliable publisher (a keep-all one, under lockstep, would wait for it)
VIEW = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT,
                  history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: /clock
CLOCK = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: lockstep tick and acks (tac_ros.lockstep): reliable, keep all (a barrier message is never
#: overwritten in a queue), volatile: a late joiner gets the current tick from the plant's retransmission (every
#: tac.runtime.lockstep.RETRANSMIT_S while it waits), so no writer keeps a history for it
LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: PMU samples under lockstep: the barrier counts every sample the plant sent, so the transport
#: must not lose one (a loss stalls the barrier); the PMU config's impairments still drop samples
#: before they are sent. Best-effort subscribers (recorders) still match.
PMU_LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def pmu(lockstep: bool) -> QoSProfile:
    """The PMU topics' profile: best effort, or reliable under lockstep."""
    return PMU_LOCKSTEP if lockstep else PMU
