"""The in-process trial path: a rig reused for several trials (a sweep's scenario) gives the same
trials, sample for sample, as a rig of their own."""
from __future__ import annotations

import numpy as np

from leg_drop_trials.inprocess import TrialBench, run_trial


def same(a, b) -> bool:
    return all(np.array_equal(getattr(a, name).t, getattr(b, name).t)
               and np.array_equal(getattr(a, name).v, getattr(b, name).v)
               for name in ('contact_force', 'axial_force', 'joint_position', 'joint_velocity', 'joint_effort',
                            'hip_height', 'commands')) and a.phases == b.phases


def test_a_reused_rig_gives_the_same_trials_as_fresh_ones():
    strategies = ('min_peak_force', 'none', 'velocity_planning')
    with TrialBench(0.1) as bench:
        reused = [bench.run(s, 0.4) for s in strategies]
    fresh = [run_trial(s, 0.1, duration=0.4) for s in strategies]
    for a, b in zip(reused, fresh):
        assert a.strategy == b.strategy and same(a, b), a.strategy
    assert not same(reused[0], reused[1])           # the comparison can tell trials apart
