"""QoS profiles of a run's topics (docs/architecture.md, "Topics and QoS")."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# QoS. Reliable + volatile everywhere in the data plane: the lock-step guarantees at most ~2 messages per topic
# in flight (step k and an early step k+1), so keep-last 10 never drops; volatile because a late subscriber
# must not get stale steps (the start-up handshake guarantees every endpoint is matched before step 0).
QOS_STEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# Shared control topics: one message per participant per step (acks) or per resend (register): one step's burst.
QOS_CONTROL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# /clock: published reliable keep-last 1; rclpy's/rclcpp's time source subscribes best-effort keep-last 1,
# which a reliable writer serves (reliable offered >= best-effort requested).
QOS_CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# Subscriptions keep more: the topic may also carry another run's messages (a shared domain: run identity drops
# them only once taken), and a keep-last reader drops its oldest unread sample whichever writer sent it -- with
# depth 10 a run stalled (descheduled) for ten steps of the other run lost one of its own and deadlocked.
# (Depth does not take part in QoS matching; the writers keep their depth.)
SUBSCRIPTION_DEPTH = 1000
QOS_STEP_IN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
QOS_CONTROL_IN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Run status: the latest value for late joiners and tools.
QOS_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
