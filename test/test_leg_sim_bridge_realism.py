"""The rig with the datasheet actuator, named terrains and command delay (no ROS)."""
from __future__ import annotations

import numpy as np
import pytest

from leg_common.param_spec import ParameterValidationError
from leg_sim_bridge.rig import DropRig
from leg_sim_bridge.terrain import terrain_contact

HOLD = np.zeros(2)
DATASHEET = {'actuator.model': 'datasheet'}


def land(rig, steps=300, command=HOLD):
    samples = [rig.drop(0.1)]
    samples += [rig.step('velocity', command) for _ in range(steps)]
    return samples


def test_datasheet_actuator_never_exceeds_its_peak_and_reports_saturation():
    with DropRig.from_config(overrides=DATASHEET) as rig:
        peak = rig.sim.actuators[1].peak_torque
        samples = land(rig)
    knee = np.array([abs(s.joint_effort[1]) for s in samples])
    assert knee.max() == pytest.approx(peak)              # a held landing saturates the knee ...
    assert knee.max() <= peak + 1e-9                      # ... and never goes past the datasheet
    assert any(s.torque_saturated[1] for s in samples)
    assert not samples[0].torque_saturated.any()


def test_the_datasheet_hold_yields_where_the_ideal_motor_does_not():
    travel = {}
    for model in ('ideal', 'datasheet'):
        with DropRig.from_config(overrides={'actuator.model': model}) as rig:
            samples = land(rig)
        heights = [s.rail_height for s in samples]
        contact = next(i for i, s in enumerate(samples) if s.in_contact)
        travel[model] = heights[contact] - min(heights[contact:])
    # PyBullet's velocity motor holds up to 150 N m at zero speed error; the MIT velocity loop
    # (tau = kd (0 - v), 120 N m peak) has to be back-driven before it pushes back.
    assert travel['datasheet'] > 1.3 * travel['ideal']


def test_velocity_loop_tracks_with_the_kd_error_in_the_air():
    with DropRig.from_config(overrides=DATASHEET) as rig:
        rig.drop(1.0)
        for _ in range(100):
            sample = rig.step('velocity', np.array([1.0, -2.0]))
        knee = rig.sim.actuators[1]
    # in free fall the joints carry only friction (and the hip's coupling while it settles), and the
    # position term on the integrated command takes it up: friction-sized torques, no kd speed error
    assert sample.joint_velocity == pytest.approx([1.0, -2.0], abs=0.05)
    assert abs(sample.joint_effort[1]) == pytest.approx(knee.coulomb_friction + 2.0 * knee.viscous_friction,
                                                        rel=0.5)


def test_a_named_terrain_sets_the_pad_and_the_standing_deflection():
    with DropRig.from_config(overrides={'contact.terrain': 'forest_soil'}) as rig:
        soil = terrain_contact('forest_soil')
        assert (rig.sim.contact_stiffness, rig.sim.hunt_crossley_damping, rig.sim.lateral_friction) == \
            (soil.stiffness, soil.hunt_crossley_damping, soil.lateral_friction)
        sample = rig.reset()
        assert -sample.foot_height == pytest.approx(rig.leg.weight / soil.stiffness, rel=1e-6)
    with pytest.raises(ParameterValidationError, match="'contact.terrain'"):
        DropRig.from_config(overrides={'contact.terrain': 'ice'})


@pytest.mark.parametrize('model', ['ideal', 'datasheet'])
def test_a_fixed_delay_holds_the_old_command_that_many_steps(model):
    speeds = {}
    for delay in (0, 3):
        with DropRig.from_config(overrides={'actuator.model': model, 'delay.steps': [delay],
                                            'actuator.bus_delay': 0.0}) as rig:
            rig.drop(1.0)
            speeds[delay] = [rig.step('velocity', np.array([0.0, 2.0])).joint_velocity[1]
                             for _ in range(8)]
    moving = {d: next(i for i, v in enumerate(s) if v > 0.2) for d, s in speeds.items()}
    assert moving[3] == moving[0] + 3
    assert speeds[3][moving[3]:moving[3] + 4] == pytest.approx(speeds[0][moving[0]:moving[0] + 4])


def test_drawn_delays_repeat_with_the_seed():
    def run(seed):
        with DropRig.from_config(overrides={'delay.steps': [0, 1, 2], 'delay.weights': [1.0, 1.0, 1.0],
                                            'delay.seed': seed}) as rig:
            rig.drop(1.0)
            return [rig.step('velocity', np.array([0.0, 2.0 * (k % 5)])).joint_velocity[1]
                    for k in range(40)]
    assert run(4) == run(4) and run(4) != run(5)


def test_delay_weights_must_match_the_steps():
    with pytest.raises(ParameterValidationError, match="'delay.weights'"):
        DropRig.from_config(overrides={'delay.steps': [0, 1], 'delay.weights': [1.0]})


def test_a_velocity_gain_too_stiff_for_the_time_step_is_refused_naming_the_key():
    with pytest.raises(ParameterValidationError, match="'actuator.velocity_kd'.*too stiff"):
        DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kd': [100.0, 1000.0]})
    with pytest.raises(ParameterValidationError, match="'actuator.velocity_kd' = 70"):
        DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kd': [70.0, 70.0]})   # oscillates
    with DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kd': [100.0, 100.0],
                                        'physics.substeps': 4}) as rig:     # a faster loop carries it
        rig.drop(1.0)
        for _ in range(100):
            sample = rig.step('velocity', np.array([1.0, -2.0]))
        assert sample.joint_velocity == pytest.approx([1.0, -2.0], abs=0.05)
    DropRig.from_config(overrides={'actuator.model': 'ideal',
                                   'actuator.velocity_kd': [100.0, 1000.0]}).close()   # ideal: unused


def stand(overrides, steps=1000):
    """Hip heights of the standing leg in a zero-velocity hold, every step for ``steps`` steps."""
    with DropRig.from_config(overrides=overrides) as rig:
        rig.reset()
        return np.array([rig.step('velocity', HOLD).rail_height for _ in range(steps)])


def test_the_velocity_hold_keeps_the_standing_leg_where_it_is():
    # The drive's velocity mode holds the integral of the command (kp on p_ref): zero commanded speed
    # leaves the static error tau / kp and no drift. With kp = 0 (damping only) the loaded leg sinks
    # at about tau / kd, ~0.1 m/s at the hip (PyBullet's ideal motor holds it still).
    held = stand(DATASHEET, steps=1500)
    assert abs(held[-1] - held[999]) < 1e-4                     # [m] over the last 0.5 s
    assert abs(held[-1] - held[0]) < 0.005                      # the static droop, millimetres
    damped = stand({**DATASHEET, 'actuator.velocity_kp': [0.0, 0.0]})
    assert (damped[499] - damped[-1]) / 0.5 > 0.05               # [m/s] the creep without the kp term
    ideal = stand({'actuator.model': 'ideal'})
    assert abs(ideal[-1] - ideal[499]) < 1e-4


def test_the_hold_after_a_landing_does_not_creep():
    # Landed and held (v_des = 0 from touchdown on): the leg comes to rest and stays there.
    with DropRig.from_config(overrides=DATASHEET) as rig:
        heights = [s.rail_height for s in land(rig, steps=1200)]
    assert abs(heights[-1] - heights[-500]) < 1e-4              # [m] over the last 0.5 s
    with DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kp': [0.0, 0.0]}) as rig:
        heights = [s.rail_height for s in land(rig, steps=1200)]
    assert heights[-500] - heights[-1] > 0.02


def test_a_position_gain_too_stiff_for_the_time_step_is_refused_naming_the_key():
    with pytest.raises(ParameterValidationError, match="'actuator.velocity_kp' = 100000 .*too stiff"):
        DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kp': [1000.0, 1e5]})
    DropRig.from_config(overrides={**DATASHEET, 'actuator.velocity_kp': [5000.0, 5000.0]}).close()
