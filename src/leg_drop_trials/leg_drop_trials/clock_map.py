"""Map a message's wall-clock DDS timestamp to the simulation time of that moment.

Under ``use_sim_time`` the recorder stamps each message with the sim time of its moment (like
``ros2 bag record --use-sim-time``). The callback may run late (the recorder is not in the control loop),
so "now" at callback time would be wrong; instead every message keeps its DDS source timestamp and is
mapped through the history of /clock messages keyed the same way: sim time = the last /clock sent at or
before it. All nodes of a sim trial share the machine's clock, so the order is causal.
"""
from __future__ import annotations

import bisect


class SimClockMap:
    def __init__(self):
        self._wall: list[int] = []
        self._sim: list[int] = []

    def add(self, wall_received_ns: int, sim_ns: int) -> None:
        """One /clock message (arrives in order on its own subscription)."""
        if self._wall and wall_received_ns < self._wall[-1]:
            wall_received_ns = self._wall[-1]
        self._wall.append(wall_received_ns)
        self._sim.append(sim_ns)

    @property
    def latest_wall(self) -> int | None:
        return self._wall[-1] if self._wall else None

    def covers(self, wall_ns: int) -> bool:
        """True once a /clock later than ``wall_ns`` has arrived, so the mapping can no longer change."""
        return bool(self._wall) and self._wall[-1] > wall_ns

    def sim_time(self, wall_ns: int) -> int | None:
        """Sim time at wall time ``wall_ns``; None before the first /clock."""
        index = bisect.bisect_right(self._wall, wall_ns) - 1
        return self._sim[index] if index >= 0 else None

    def trim(self, keep: int = 64) -> None:
        """Forget old entries (messages are mapped soon after they arrive)."""
        if len(self._wall) > 4 * keep:
            del self._wall[:-keep], self._sim[:-keep]
