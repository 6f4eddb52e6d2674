"""Is a sample's stamp usable as the next point of a stream's time base? Pure, no rclpy.

A stream's samples must come with strictly increasing stamps. Three things break that, and each
needs a different answer:

- a duplicated or swapped delivery (a stamp equal to or a little older than the last one): reject
  that one sample, keep the time base;
- the source restarted (a sim bridge started again from sim time 0, a driver's clock reset): every
  following stamp is older than the last accepted one. Rejecting them all would blind the consumer
  for as long as the old run had lasted, so the time base is resynchronised to the new stamps;
- one sample stamped far in the future (a bad clock, a stray publisher): adopting it as the time
  base would make every true sample after it look old. It is rejected, and the time base kept.

A receiver that has a clock of the same time base (the node clock under ``use_sim_time``, the
system clock on the robot) passes it as ``now``: then a stamp more than ``max_lead`` ahead of
``now`` is from the future whatever the stream did, and a stream whose last stamp is more than
``max_lead`` ahead of ``now`` while the new stamp agrees with ``now`` has restarted. Without a clock
(``now=None``, or a clock that reads 0: sim time before the first /clock) the same decisions are
made from the stream alone: a jump (back, or forward by more than ``max_lead``) becomes the new
time base only once ``confirm_samples`` consecutive samples continue it (increasing, no gap over
``max_lead``); until then each is rejected.
"""
from __future__ import annotations

from dataclasses import dataclass

ACCEPTED = 'accepted'
DUPLICATE = 'duplicate'            # the last accepted stamp again
OUT_OF_ORDER = 'out_of_order'      # older than the last accepted stamp (not a restart)
FUTURE = 'future'                  # too far ahead of the clock, or an unconfirmed jump forward
RESYNC_BACK = 'resync_back'        # accepted: the source restarted, time base moved back
RESYNC_FORWARD = 'resync_forward'  # accepted: a confirmed jump forward (no clock to judge it by)

REJECTED = (DUPLICATE, OUT_OF_ORDER, FUTURE)


@dataclass(frozen=True)
class Resync:
    """One resynchronisation of the time base: what happened, for an ERROR log and diagnostics."""
    kind: str                # RESYNC_BACK | RESYNC_FORWARD
    previous: float          # s, the last stamp of the old time base
    stamp: float             # s, the first stamp of the new one

    def describe(self, stream: str) -> str:
        if self.kind == RESYNC_BACK:
            return (f'{stream} stamps went back {self.previous - self.stamp:.3f} s (from {self.previous:.3f} '
                    f'to {self.stamp:.3f} s): the source restarted; time base resynchronised')
        return (f'{stream} stamps jumped forward {self.stamp - self.previous:.3f} s (from '
                f'{self.previous:.3f} to {self.stamp:.3f} s) and continued; time base resynchronised')


class StampGuard:
    def __init__(self, max_lead: float = 1.0, confirm_samples: int = 3):
        if not max_lead > 0.0:
            raise ValueError('max_lead must be positive')
        if confirm_samples < 1:
            raise ValueError('confirm_samples must be at least 1')
        self.max_lead = float(max_lead)
        self.confirm_samples = int(confirm_samples)
        self.counts = {DUPLICATE: 0, OUT_OF_ORDER: 0, FUTURE: 0, RESYNC_BACK: 0, RESYNC_FORWARD: 0}
        self.last_resync: Resync | None = None
        self.last_future: float | None = None     # s, the last stamp rejected as from the future
        self.reset()

    def reset(self) -> None:
        """Forget the time base (the next sample starts a new one); the counters stay."""
        self.last: float | None = None
        self._candidate: list[float] = []      # a jump's samples, waiting for confirmation

    def check(self, t: float, now: float | None = None) -> str:
        """The verdict on stamp ``t`` (s); accepted verdicts move the time base to ``t``."""
        if now is not None and not now > 0.0:
            now = None                       # a clock that has not started says nothing
        if now is not None and t > now + self.max_lead:
            return self._reject(FUTURE, t)
        last = self.last
        if last is None:
            return self._accept(t)
        if last < t <= last + self.max_lead:
            return self._accept(t)
        if t == last:
            return self._reject(DUPLICATE, t)
        if t < last:
            if now is not None and last > now + self.max_lead:
                # The receiver's clock went back with the stream: the source (and /clock) restarted.
                return self._resync(RESYNC_BACK, t)
            return self._confirm(RESYNC_BACK, t, OUT_OF_ORDER)
        # t > last + max_lead: a long gap the clock vouches for, or a jump to confirm.
        if now is not None:
            return self._accept(t)
        return self._confirm(RESYNC_FORWARD, t, FUTURE)

    def _confirm(self, kind: str, t: float, rejected_as: str) -> str:
        candidate = self._candidate
        if candidate and candidate[-1] < t <= candidate[-1] + self.max_lead:
            candidate.append(t)
        else:
            candidate[:] = [t]
        if len(candidate) > self.confirm_samples:
            return self._resync(kind, t)
        return self._reject(rejected_as, t)

    def _resync(self, kind: str, t: float) -> str:
        self.counts[kind] += 1
        self.last_resync = Resync(kind, self.last, t)
        self.last = t
        self._candidate = []
        return kind

    def _accept(self, t: float) -> str:
        self.last = t
        self._candidate = []
        return ACCEPTED

    def _reject(self, verdict: str, t: float) -> str:
        self.counts[verdict] += 1
        if verdict == FUTURE:
            self.last_future = t
        return verdict
