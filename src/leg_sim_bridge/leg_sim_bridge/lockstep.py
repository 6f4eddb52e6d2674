"""The lockstep hand-shake between the bridge and the controller loop (no rclpy, wall time passed in).

The bridge publishes step k's sensors, then waits for ONE command message (either command topic,
accepted or rejected) received after that before it takes step k+1: the controller publishes exactly
one command per force sample and the driver one force per voltage sample, so a trial does not depend
on how fast the machine is. Without commands for ``timeout`` seconds (no controller), the bridge
free-runs paced to the wall clock; when commands come back it pauses until none has arrived for
``resync_quiet`` seconds (answers to free-run samples still in flight would otherwise be taken as
answers to later samples), then re-enters lockstep. ``resync`` starts that pause on request (a new
``resync_quiet`` set at run time): whatever the loop still had in flight is answered and dropped, and
lockstep resumes with exactly one sample in flight.
"""
from __future__ import annotations

LOCKSTEP, FREE_RUN, RESYNC = 'lockstep', 'free_run', 'resync'

# Free-run catch-up: never take more than this many steps in one tick (after a stall, re-anchor).
MAX_CATCH_UP_STEPS = 20


class Pacer:
    """Steps due on the wall clock: step k is due at ``origin + k * period``."""

    def __init__(self, period: float):
        self.period = period
        self.origin: float | None = None
        self.taken = 0

    def start(self, now: float) -> None:
        self.origin = now
        self.taken = 0

    def due(self, now: float) -> int:
        if self.origin is None:
            self.start(now)
        due = int((now - self.origin) / self.period) + 1 - self.taken
        if due > MAX_CATCH_UP_STEPS:          # stalled (machine busy): re-anchor, do not burst
            self.start(now)
            return 1
        return max(due, 0)

    def scheduled(self) -> float:
        """Wall time at which the next step is due; -inf before ``start`` (nothing scheduled yet:
        a pacing loop woken to shut down must not wait for, nor fail on, a step never planned)."""
        if self.origin is None:
            return float('-inf')
        return self.origin + self.taken * self.period

    def took(self) -> None:
        self.taken += 1


class Handshake:
    """Decides when the bridge steps in lockstep mode."""

    def __init__(self, timeout: float, resync_quiet: float):
        self.timeout = timeout
        self.resync_quiet = resync_quiet
        self.state = LOCKSTEP
        self.published_at = 0.0        # wall time the last sample went out (lockstep)
        self.last_command_at = 0.0     # wall time of the last command (resync)
        self.free_run_entries = 0

    def published(self, now: float) -> None:
        self.published_at = now

    def on_command(self, now: float) -> bool:
        """A command arrived; True if the bridge should take the next step now."""
        self.last_command_at = now
        if self.state == LOCKSTEP:
            return True
        if self.state == FREE_RUN:
            self.state = RESYNC
        return False

    def resync(self, now: float, resync_quiet: float) -> None:
        """Stop stepping until no command has come for ``resync_quiet``, then re-enter lockstep."""
        self.resync_quiet = resync_quiet
        self.state = RESYNC
        self.last_command_at = now

    def on_tick(self, now: float) -> str | None:
        """Periodic check; returns a transition ('free_run' or 'lockstep') when one happens."""
        if self.state == LOCKSTEP and now - self.published_at > self.timeout:
            self.state = FREE_RUN
            self.free_run_entries += 1
            return FREE_RUN
        if self.state == RESYNC and now - self.last_command_at >= self.resync_quiet:
            self.state = LOCKSTEP
            return LOCKSTEP
        return None
