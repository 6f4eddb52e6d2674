"""QoS profiles of the interface contract (docs/interfaces.md)."""
from __future__ import annotations

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

# A reliable writer can resend only what its history still holds: at 1 kHz depth 10 is 10 ms, less
# than a reader (the recorder) can be descheduled on a loaded 2-core machine (a 6-sample gap in a bag,
# measured); 100 (0.1 s) costs a little memory and nothing in latency.
RELIABLE_DEPTH = 100


def stream_qos(sensor_data: bool = False) -> QoSProfile:
    """Reliable keep-last 100 by default; the sensor-data profile (best effort, keep-last 5) on request.

    A best-effort publisher does not match a reliable subscriber, so switch a stream on both ends
    (``/**: sensor_data_qos: true`` in a params file does it for every node).
    """
    if sensor_data:
        return qos_profile_sensor_data
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RELIABLE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


# For state that late joiners must see (the controller's phase, trial metadata).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
