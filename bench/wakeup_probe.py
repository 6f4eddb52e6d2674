"""A cyclictest-like probe: how late a SCHED_FIFO thread wakes from a 1 ms sleep, and the hypervisor's
steal meanwhile. Run it beside whatever is to be judged (a realtime drop trial, busy loops):

    python bench/wakeup_probe.py DURATION_S [PRIORITY]      # priority 0 = normal scheduling

Prints p50/p99/max lateness, the wake-ups more than 2 and 10 ms late, and the steal jiffies per CPU from
/proc/stat (docs/architecture.md, "Realtime trials": what stalls even a FIFO 90 thread).
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np


def steal_jiffies() -> dict:
    out = {}
    with open('/proc/stat', encoding='ascii') as stream:
        for line in stream:
            if line.startswith('cpu'):
                fields = line.split()
                out[fields[0]] = int(fields[8])
    return out


def main() -> None:
    duration = float(sys.argv[1])
    priority = int(sys.argv[2]) if len(sys.argv) > 2 else 90
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    before = steal_jiffies()
    lateness = []
    end = time.monotonic() + duration
    deadline = time.monotonic()
    while True:
        deadline += 0.001
        now = time.monotonic()
        if now > end:
            break
        if deadline > now:
            time.sleep(deadline - now)
        lateness.append(time.monotonic() - deadline)
        if lateness[-1] > 0.05:          # a long stall: start again from now, not a burst of catch-ups
            deadline = time.monotonic()
    after = steal_jiffies()
    late = np.array(lateness) * 1e3
    print(f'priority {priority}: {len(late)} wake-ups, p50 {np.percentile(late, 50):.3f} ms, p99 '
          f'{np.percentile(late, 99):.3f} ms, max {late.max():.2f} ms; > 2 ms: {int((late > 2).sum())}, '
          f'> 10 ms: {int((late > 10).sum())}; steal jiffies', {k: after[k] - before[k] for k in after})


if __name__ == '__main__':
    main()
