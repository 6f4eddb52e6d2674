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

Until the loop has answered once, the wait is ``first_answer_timeout`` (when shorter): the bridge's
first sample goes out as it starts, and a loop whose subscription matched a moment later never sees it
(a reliable volatile writer does not resend to a late reader), so waiting ``timeout`` for its answer was
that long lost at every such start — 5 s (drop_trial's ``timeout``) in 1 of 5 trials of a default run,
2026-12-22. Free-running from then on, the first answers resync the hand-shake as after any free run.
"""
from __future__ import annotations

import numpy as np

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

    def __init__(self, timeout: float, resync_quiet: float, first_answer_timeout: float | None = None):
        self.timeout = timeout
        self.resync_quiet = resync_quiet
        self.first_answer_timeout = timeout if first_answer_timeout is None else first_answer_timeout
        self.answered = False          # any command since the start (the loop is matched and alive)
        self.state = LOCKSTEP
        self.published_at = 0.0        # wall time the last sample went out (lockstep)
        self.last_command_at = 0.0     # wall time of the last command (resync)
        self.free_run_entries = 0

    def published(self, now: float) -> None:
        self.published_at = now

    def on_command(self, now: float) -> bool:
        """A command arrived; True if the bridge should take the next step now."""
        self.last_command_at = now
        self.answered = True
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

    def waiting_limit(self) -> float:
        """[s wall] how long lockstep waits for an answer before free-running."""
        return self.timeout if self.answered else min(self.timeout, self.first_answer_timeout)

    def on_tick(self, now: float) -> str | None:
        """Periodic check; returns a transition ('free_run' or 'lockstep') when one happens."""
        if self.state == LOCKSTEP and now - self.published_at > self.waiting_limit():
            self.state = FREE_RUN
            self.free_run_entries += 1
            return FREE_RUN
        if self.state == RESYNC and now - self.last_command_at >= self.resync_quiet:
            self.state = LOCKSTEP
            return LOCKSTEP
        return None


CONTACT_FORCE = 1.0     # [N] ground-truth normal force that counts as contact (the analysis' touchdown)


class StepAnswers:
    """Realtime: did the loop's answer to each published sample reach the bridge before the next step
    took its command? A command *received* (its DDS receive stamp) after the sample went out answers
    it; a step that finds none steps on with the older command, and that sample's answer acts a step
    late. The bag cannot show this (a command's bag time is the step during which it was sent), so the
    bridge counts it, from the release on; the answer time is the receive stamp less the moment the
    sample's publish returned (system clock, ns)."""

    WINDOW = 4096

    def __init__(self):
        self.sample_out_ns: int | None = None
        self.answered = False
        self.in_time = 0
        self.missed = 0
        self.latencies_ms = np.zeros(self.WINDOW)
        self.count = 0
        self.airborne = False
        self.touchdown_time: float | None = None        # [s sim] first sample in contact after airborne ones
        self.touchdown_out_ns: int | None = None        # when that sample went out
        self.answered_touchdown = False                 # a command received since then
        self.first_applied_steps: int | None = None     # steps from it to the first step run on a buffer command

    def sample_out(self, now_ns: int, sim_time: float, in_contact: bool) -> None:
        self.sample_out_ns, self.answered = now_ns, False
        if not in_contact:
            self.airborne = True
        elif self.airborne and self.touchdown_time is None:
            self.touchdown_time, self.touchdown_out_ns = sim_time, now_ns

    def command_received(self, received_ns: int) -> None:
        if self.touchdown_out_ns is not None and received_ns >= self.touchdown_out_ns:
            self.answered_touchdown = True
        if self.sample_out_ns is None or received_ns < self.sample_out_ns:
            return                  # sent before the sample went out: the answer to an older one
        if not self.answered:
            self.latencies_ms[self.count % self.WINDOW] = (received_ns - self.sample_out_ns) / 1e6
            self.count += 1
        self.answered = True

    def step_taken(self, sim_time: float, time_step: float, commanding: bool) -> None:
        """The step from ``sim_time`` starts; ``commanding``: with a non-zero command."""
        if self.sample_out_ns is None:
            return
        if self.answered:
            self.in_time += 1
        else:
            self.missed += 1
        # The step runs on the newest command; a non-zero one received after the touchdown sample went
        # out is the buffer's (an answer missing its step leaves the previous one running).
        if (commanding and self.answered_touchdown and self.first_applied_steps is None
                and sim_time >= self.touchdown_time - 1e-9):
            # Its effect shows in the sample at sim_time + time_step: 1 when the touchdown sample's own
            # answer drives the next step (what lockstep does), more when answers missed their step.
            self.first_applied_steps = int(round((sim_time + time_step - self.touchdown_time) / time_step))

    def figures(self) -> dict:
        values = self.latencies_ms[:min(self.count, self.WINDOW)]
        figures = {'answers_in_step_since_release': self.in_time,
                   'answers_missed_step_since_release': self.missed}
        if self.first_applied_steps is not None:
            figures['touchdown_to_buffer_applied_steps'] = self.first_applied_steps
        if values.size:
            figures.update(answer_ms_p50=float(np.percentile(values, 50)),
                           answer_ms_p99=float(np.percentile(values, 99)))
        return figures
