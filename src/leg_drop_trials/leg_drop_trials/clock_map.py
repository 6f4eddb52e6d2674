"""Map a message's wall-clock DDS timestamp to the simulation time of that moment.

Under ``use_sim_time`` the recorder stamps each message with the sim time of its moment (like
``ros2 bag record --use-sim-time``). The callback may run late (the recorder is not in the control loop),
so "now" at callback time would be wrong; instead every message keeps its DDS source timestamp and is
mapped through the history of /clock messages keyed the same way: sim time = the last /clock sent at or
before it. All nodes of a sim trial share the machine's clock, so the order is causal.

A reader that falls behind a reliable keep-last writer loses samples: ticks of /clock can be missing from
the history (a realtime trial on a loaded machine). "The last /clock before" would then stamp everything
sent in the gap with the tick before it — up to the whole gap early, which made a late controller's
BUFFERING look like a trigger before the contact (docs/architecture.md). Within a gap the map therefore
places a message on the lost tick its send time falls on, interpolated between the ticks around the gap
(sim and wall run together there), and counts the ticks lost (``lost_ticks``, ``max_gap_ns``) so the bag
can say its header-less messages were timed that way.
"""
from __future__ import annotations

import bisect


KEEP_NS = 30 * 10**9    # [ns wall] /clock history kept: 30 s (30,000 entries at 1 kHz)


class SimClockMap:
    def __init__(self):
        self._wall: list[int] = []
        self._sim: list[int] = []
        self.step_ns: int | None = None     # the clock's tick: the smallest advance seen
        self.lost_ticks = 0                 # ticks missing between consecutive /clock messages
        self.max_gap_ns = 0                 # the longest advance of sim time between two of them

    def add(self, wall_received_ns: int, sim_ns: int) -> None:
        """One /clock message (arrives in order on its own subscription)."""
        if self._wall and wall_received_ns < self._wall[-1]:
            wall_received_ns = self._wall[-1]
        if self._sim and sim_ns > self._sim[-1]:
            advance = sim_ns - self._sim[-1]
            if self.step_ns is None or advance < self.step_ns:
                self.step_ns = advance
            self.max_gap_ns = max(self.max_gap_ns, advance)
            self.lost_ticks += advance // self.step_ns - 1
        self._wall.append(wall_received_ns)
        self._sim.append(sim_ns)

    @property
    def latest_wall(self) -> int | None:
        return self._wall[-1] if self._wall else None

    def covers(self, wall_ns: int) -> bool:
        """True once a /clock later than ``wall_ns`` has arrived, so the mapping can no longer change."""
        return bool(self._wall) and self._wall[-1] > wall_ns

    def sim_time(self, wall_ns: int) -> int | None:
        """Sim time at wall time ``wall_ns``; None before the first /clock. In a gap of lost ticks, the
        lost tick whose (interpolated) send time is the last at or before ``wall_ns``."""
        index = bisect.bisect_right(self._wall, wall_ns) - 1
        if index < 0:
            return None
        sim = self._sim[index]
        step = self.step_ns
        if step and index + 1 < len(self._sim):
            ticks = (self._sim[index + 1] - sim) // step
            span = self._wall[index + 1] - self._wall[index]
            if ticks > 1 and span > 0:
                sim += min(ticks - 1, (wall_ns - self._wall[index]) * ticks // span) * step
        return sim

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
