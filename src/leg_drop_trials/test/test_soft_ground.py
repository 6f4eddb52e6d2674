"""Soft ground (forest soil, k ≈ 5 kN/m: the foot sinks ~50 mm before the ground carries the stop) with
the datasheet actuator, in-process: the stopping guidance's default stance (spin_up_then_force) lands
no harder than the paper's cubic allows for and never leaves the ground, where the rate-only stance
(joint_rates) yields away the compression the ground needs, runs out of stroke and lands on its end
(the robustness set's scenario 15: 4.5 x the cubic; the 19 ms airborne counted there until 2026-12-25
were the sim's explicit pad damping chattering under the load, since capped: foot_contact.py)."""
from __future__ import annotations

import yaml

from leg_drop_trials.analysis import landing_floor, touchdown
from leg_sim_bridge.sim_config import load_rig_config
from leg_drop_trials.inprocess import run_trial
from leg_drop_trials.landing_metrics import landing_metrics

FOREST_SOIL = {
    'leg_sim_bridge': {'ros__parameters': {
        'actuator': {'model': 'datasheet'},
        'contact': {'terrain': '', 'stiffness': 5200.0, 'hunt_crossley_damping': 4.5, 'lateral_friction': 0.65},
        'delay': {'steps': [0]}}},
    '/**': {'ros__parameters': {'leg': {'hip_mass': 7.8}}},
}
DROP = 0.15


def landing(strategy, path, stance=None):
    files = [path]
    if stance is not None:
        extra = path.parent / f'{stance}.yaml'
        extra.write_text(yaml.safe_dump({'buffer_controller': {'ros__parameters': {
            'stopping_guidance': {'stance_control': stance}}}}))
        files.append(extra)
    data = run_trial(strategy, DROP, files, 0.6)
    td, _ = touchdown(data)
    metrics = landing_metrics(data, td, data.contact_tangential)
    leg, sim = load_rig_config(files)
    floor = landing_floor(data, td, leg.position_min, leg.position_max, sim.contact_stiffness)
    return float(data.contact_force.v.max()), 1000.0 * (metrics.airborne_time or 0.0), floor


def test_on_soft_ground_the_force_source_stance_stays_near_the_cubic_and_on_the_ground(tmp_path):
    path = tmp_path / 'forest_soil.yaml'
    path.write_text(yaml.safe_dump(FOREST_SOIL))
    cubic, _, floor = landing('velocity_planning', path)
    peak, airborne, same_floor = landing('stopping_guidance', path)
    assert peak <= 1.3 * cubic, (peak, cubic)
    assert airborne == 0.0
    # The rate-only stance on the same ground: the failure the default is there to avoid.
    rates_peak, _, _ = landing('stopping_guidance', path, 'joint_rates')
    assert rates_peak > 2.0 * cubic, (rates_peak, cubic)
    # No planner goes below the landing's floor (the CoM's work-energy over the joints' travel and the
    # ground's sinking); the retraction lands a little later and faster, so its floor is its own.
    assert floor is not None and same_floor is not None
    assert 0.6 * cubic < floor < cubic and same_floor < peak


# The robustness set's scenario 97 (forest soil, 198 mm, 11.2 kg hip, 1 ms extra delay): in the stand
# after the stop its contact force alternated between zero and a load every millisecond, 28 ms counted
# as airborne for stopping_guidance and 20 ms for the cubic - the pad's explicit damping (β F ≈ 1.9 kN s/m
# under the load) past what one 1 ms step can apply to the ~1 kg at the foot. Capped (foot_contact.py).
SCENARIO_97 = {
    'leg_sim_bridge': {'ros__parameters': {
        'actuator': {'model': 'datasheet'},
        'contact': {'terrain': '', 'stiffness': 12210.384, 'hunt_crossley_damping': 4.340148,
                    'lateral_friction': 0.717667},
        'delay': {'steps': [1]}}},
    '/**': {'ros__parameters': {'leg': {'hip_mass': 11.194966}}},
}


def test_the_stand_on_soft_soil_does_not_chatter_at_1_khz(tmp_path):
    path = tmp_path / 'scenario_97.yaml'
    path.write_text(yaml.safe_dump(SCENARIO_97))
    for strategy in ('velocity_planning', 'stopping_guidance'):
        data = run_trial(strategy, 0.198224, [path], 0.6)
        td, _ = touchdown(data)
        after = data.contact_force.v[data.contact_force.t > td]
        assert landing_metrics(data, td, data.contact_tangential).airborne_time in (None, 0.0), strategy
        assert after.min() > 0.0, (strategy, after.min())
