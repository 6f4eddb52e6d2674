"""Map a message's wall-clock DDS timestamp to the simulation time of that moment.

Under ``use_sim_time`` the recorder stamps each message with the sim time of its moment (like
``ros2 bag record --use-sim-time``). The callback may run late (the recorder is not in the control loop),
so "now" at callback time would be wrong; instead every message keeps its DDS source timestamp and is
mapped through the history of /clock messages keyed the same way: sim time = the last /clock sent at or
before it. All nodes of a sim trial share the machine's clock, so the order is causal.
"""
from __future__ import annotations

import bisect


KEEP_NS = 30 * 10**9    # [ns wall] /clock history kept: 30 s (30,000 entries at 1 kHz)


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

    def trim(self, keep_ns: int = KEEP_NS) -> None:
        """Forget entries older than ``keep_ns`` before the newest. A span, not a count: a recorder that
        takes one topic later than /clock (a loaded realtime trial: 60 ms and more) still maps it to its
        own step; with the last 64 entries kept such a message fell before the history and was stamped
        with the newest /clock instead (seconds off)."""
        if not self._wall or self._wall[-1] - self._wall[0] <= 2 * keep_ns:
            return
        first = bisect.bisect_left(self._wall, self._wall[-1] - keep_ns)
        del self._wall[:first], self._sim[:first]

    @property
    def oldest_sim(self) -> int | None:
        """The sim time of the oldest /clock kept (the start of sim time until trim has cut it)."""
        return self._sim[0] if self._sim else None
