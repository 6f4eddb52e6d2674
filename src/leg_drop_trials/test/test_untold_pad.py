"""A pad the controller is not told (the default rig, the sim's pad 3 x stiffer or softer than
buffer_controller.yaml's assumption), in-process, over a cycle of contact phases: the stopping
guidance leads the paper's cubic and its foot stays on the ground.

Why heights and not one trial: on a stiff pad the peak depends on where in the 1 ms step the contact
falls. A touchdown sample whose force is still under the threshold moves the first command a step
later, and the peak on the 3 x stiffer pad cycles between about 0.74 and 1.13 kN every ~4 mm of drop
height (bench/results/robust_buffer.md, the pad scan). One height draws one phase: the 0.690 x the
cubic once reported for 100 mm was the best of them (stopping_guidance's proportional retraction,
whose contact fell at another phase than the cubic's). So the lead is asserted on the median over
heights, and at no height may the foot leave the ground."""
from __future__ import annotations

import statistics

import pytest
import yaml

from leg_drop_trials.analysis import touchdown
from leg_drop_trials.inprocess import run_trial
from leg_drop_trials.landing_metrics import landing_metrics

HEIGHTS = tuple(round(0.095 + 0.001 * i, 3) for i in range(11))   # 95-105 mm: ~3 cycles of the phase


def peaks_over_heights(strategy, files):
    peaks, airborne = [], []
    for height in HEIGHTS:
        data = run_trial(strategy, height, files, 0.4)
        td, _ = touchdown(data)
        peaks.append(float(data.contact_force.v.max()))
        airborne.append(landing_metrics(data, td, data.contact_tangential).airborne_time or 0.0)
    return peaks, airborne


@pytest.mark.parametrize('pad, stiffness, lead', [('3 x stiffer', 3.0e5, 0.9), ('3 x softer', 1.0e5 / 3.0, 1.0)])
def test_on_a_pad_the_controller_is_not_told_the_guidance_leads_the_cubic_at_every_phase_of_the_contact(
        tmp_path, pad, stiffness, lead):
    path = tmp_path / 'pad.yaml'
    path.write_text(yaml.safe_dump({'leg_sim_bridge': {'ros__parameters': {'contact': {'stiffness': stiffness}}}}))
    cubic, _ = peaks_over_heights('velocity_planning', [path])
    guidance, airborne = peaks_over_heights('stopping_guidance', [path])
    # The medians of the peaks, not of the ratios height by height: the two strategies' contacts fall at
    # different phases (the retraction moves it), so a ratio of two saw-tooth curves jumps about.
    # Measured (2026-12-25, the quadratic retraction, the force law's inverse dynamics): 3 x stiffer
    # 0.82 x, 3 x softer 0.95 x.
    assert statistics.median(guidance) < lead * statistics.median(cubic), (pad, guidance, cubic)
    assert max(airborne) == 0.0, (pad, airborne)
    if pad == '3 x stiffer':    # the heights do draw different phases (the cubic: 0.93-1.32 kN)
        assert max(cubic) > 1.2 * min(cubic), cubic
