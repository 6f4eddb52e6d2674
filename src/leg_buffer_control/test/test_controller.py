import array
import math

import numpy as np
import pytest

from leg_common.config import load_config
from leg_common.leg_config import leg_config
from leg_common.param_spec import ParameterValidationError

from leg_buffer_control.controller import BufferController, Phase, rehearse_drop
from leg_buffer_control.kinematics import LegKinematics
from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME, controller_config

DT = 0.001
G = 9.81


def params(**overrides):
    return load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES, (), overrides)


def make(**overrides):
    p = params(**overrides)
    return BufferController(leg_config(p), controller_config(p))


class KinematicLeg:
    """Joint angles integrate the commanded rates exactly (an ideal velocity-controlled leg)."""

    def __init__(self, controller):
        self.q = controller.leg.touchdown_position.copy()
        self.qd = np.zeros(2)

    def apply(self, command):
        if command.mode == 'velocity':
            self.qd = command.values.copy()
            self.q = self.q + self.qd * DT


def drop(controller, fall_samples=143, contact_force=300.0, after=400, leg=None, imu=True, t0=0.0,
         rehearse=False):
    """Stand, fall (IMU reads 0), touch down: returns the commands, one per force sample.
    ``rehearse``: ``rehearse_touchdown`` called after every command, whatever the phase."""
    leg = leg or KinematicLeg(controller)
    commands = []
    for i in range(50 + fall_samples + after):
        t = t0 + i * DT
        falling = 50 <= i < 50 + fall_samples
        if imu:
            controller.on_imu(t, np.array([0.0, 0.0, 0.0 if falling else G]))
        controller.on_joint_state(t, leg.q, leg.qd, np.zeros(2))
        force = 0.0 if falling or i < 50 else contact_force
        if i < 50:
            force = 0.0          # hanging on the rope before the release
        command = controller.on_force(t, force)
        if rehearse:
            assert controller.rehearse_touchdown() == (command.phase == Phase.FALLING)
        leg.apply(command)
        commands.append(command)
    return commands, leg


def test_free_fall_arms_and_touchdown_triggers_on_the_crossing_sample():
    c = make(strategy='velocity_planning')
    assert c.phase == Phase.IDLE
    commands, leg = drop(c)
    phases = [cmd.phase for cmd in commands]
    assert phases[49] == Phase.IDLE
    assert phases[50 + 31] == Phase.FALLING          # free fall confirmed after 30 ms
    touchdown = 50 + 143
    assert phases[touchdown - 1] == Phase.FALLING and phases[touchdown] == Phase.BUFFERING
    first = commands[touchdown]
    # The command of the triggering sample already follows the plan (the paper's cubic starts at v_r).
    assert first.planned_hip_velocity == pytest.approx(-c.touchdown_speed, rel=1e-2)
    assert first.values[1] > 5.0 and first.values[0] < -2.0
    assert c.touchdown_speed_source == 'imu'
    assert c.touchdown_speed == pytest.approx(G * 0.143, abs=G * 2 * DT)
    assert phases[-1] == Phase.HOLD and c.hold_reason == 'strategy finished'
    assert all(np.all(cmd.values == 0.0) for cmd in commands[:touchdown])
    assert np.all(commands[-1].values == 0.0)


@pytest.mark.parametrize('strategy', ['velocity_planning', 'sigmoid', 'min_peak_force'])
def test_commanded_rates_move_the_hip_by_the_plan(strategy):
    c = make(strategy=strategy, command_lead_time=0.0)
    commands, leg = drop(c)
    kin = LegKinematics.from_leg(c.leg)
    start = kin.forward(c.leg.touchdown_position)
    final = kin.forward(leg.q)
    profile = c.strategy.profile
    assert final[0] == pytest.approx(start[0], abs=2e-3)                 # foot stays under the hip
    assert final[1] - start[1] == pytest.approx(profile.displacement(profile.duration), abs=3e-3)
    planned = [cmd.planned_hip_velocity for cmd in commands if cmd.planned_hip_velocity is not None]
    assert len(planned) == pytest.approx(profile.duration / DT, abs=2)


def test_one_command_per_force_sample_in_every_phase_and_armed_by_service():
    c = make(strategy='min_peak_force', arm_on_free_fall=False)
    commands, _ = drop(c, after=50)
    assert all(cmd.phase == Phase.IDLE for cmd in commands)    # never armed: no trigger
    c.reset()
    assert c.arm() == (True, 'armed: waiting for touchdown')
    commands, _ = drop(c, imu=False, after=400, t0=1.0)
    assert len(commands) == 50 + 143 + 400
    phases = {cmd.phase for cmd in commands}
    assert phases == {Phase.ARMED, Phase.BUFFERING, Phase.HOLD}
    assert c.touchdown_speed_source == 'drop_height'
    assert c.touchdown_speed == pytest.approx(math.sqrt(2 * G * 0.1))


def test_stale_joint_states_and_stopped_force_fault_until_reset():
    c = make(input_timeout=0.05)
    c.arm()
    c.on_joint_state(0.0, [-0.5, 1.0], [0.0, 0.0])
    assert c.on_force(0.01, 0.0).phase == Phase.ARMED
    command = c.on_force(0.2, 0.0)             # joints 0.2 s old > 0.05 s
    assert command.phase == Phase.FAULT and np.all(command.values == 0.0)
    assert 'joint states stale' in c.fault_reason
    assert c.arm()[0] is False
    c.reset()
    c.on_joint_state(0.3, [-0.5, 1.0], [0.0, 0.0])
    c.on_force(0.3, 0.0)
    assert c.check_inputs(0.32) is None and c.phase == Phase.IDLE
    hold = c.check_inputs(0.5)                 # the force stream stopped
    assert hold is not None and hold.phase == Phase.FAULT and hold.mode == 'velocity'
    assert np.all(hold.values == 0.0) and 'foot force stale' in c.fault_reason
    assert c.check_inputs(0.6) is None          # reported once


def test_bad_inputs_are_rejected_and_counted_without_a_command_spike():
    c = make(strategy='velocity_planning')
    commands, leg = drop(c, after=20)
    assert commands[-1].phase == Phase.BUFFERING
    good = commands[-1].values.copy()
    t_next = (50 + 143 + 20) * DT
    bad = c.on_force(t_next, math.nan)
    assert bad.phase == Phase.BUFFERING and np.all(np.abs(bad.values - good) < 0.5)
    c.on_joint_state(t_next, [1.0, 2.0, 3.0], [0.0, 0.0])
    c.on_joint_state(t_next, [math.inf, 2.0], [0.0, 0.0])
    # numpy arrays (the composed stack's sim) take a faster path, held to the same checks:
    c.on_joint_state(t_next, np.array([math.nan, 2.0]), np.zeros(2))
    c.on_joint_state(t_next, np.array([[1.0, 2.0], [3.0, 4.0]]), np.zeros(2))    # two rows, not two angles
    c.on_joint_state(t_next, np.array([1.0, 2.0]), array.array('d', [0.0, math.inf]))
    c.on_imu(t_next, [0.0, math.nan, 9.81])
    c.on_force(0.1, 100.0)                     # out-of-order stamp
    assert c.rejected == {'force': 2, 'joint_state': 5, 'imu': 1}
    assert c.status()['rejected_force'] == 2


def test_commands_are_clamped_to_the_velocity_limits():
    c = make(strategy='velocity_planning', **{'joints.velocity_limit': [3.0, 6.0]})
    commands, leg = drop(c)
    buffering = [cmd for cmd in commands if cmd.phase == Phase.BUFFERING]
    assert buffering and max(abs(cmd.values[1]) for cmd in buffering) == pytest.approx(6.0)
    assert max(abs(cmd.values[0]) for cmd in buffering) == pytest.approx(3.0)


def test_buffer_stops_at_the_joint_limit():
    c = make(strategy='velocity_planning', **{'touchdown.max_speed': 10.0})
    commands, leg = drop(c, fall_samples=400, after=600)
    # A 4 m/s touchdown needs more stroke than the knee allows: the buffer ends at the limit.
    assert c.phase == Phase.HOLD and 'knee_joint reached its limit' in c.hold_reason
    assert leg.q[1] <= c.leg.position_max[1]


def test_vmc_outputs_torques_from_the_virtual_spring_damper():
    c = make(strategy='vmc')
    commands, leg = drop(c, after=3)
    first = next(cmd for cmd in commands if cmd.phase == Phase.BUFFERING)
    assert first.mode == 'effort' and first.planned_hip_velocity is None
    kin = LegKinematics.from_leg(c.leg)
    # Joints at rest at touchdown: only the supported weight (hip + thigh) is pushed.
    push = 16.0 * G
    np.testing.assert_allclose(first.values, kin.jacobian(c.leg.touchdown_position).T @ [0.0, push])
    # Descending at 1 m/s adds the damper's c * 1.
    q = c.leg.touchdown_position
    qd = kin.joint_rates(q, (0.0, -1.0))
    c.on_joint_state(1.0, q, qd)
    command = c.on_force(1.0, 300.0)
    np.testing.assert_allclose(command.values, kin.jacobian(q).T @ [0.0, push + 120.0], rtol=1e-9)


def test_touchdown_without_joint_states_faults():
    c = make()
    c.arm()
    c.on_force(0.0, 0.0)
    command = c.on_force(0.001, 500.0)
    assert command.phase == Phase.FAULT and 'before any joint state' in c.fault_reason


def test_inconsistent_parameters_name_the_parameter():
    with pytest.raises(ParameterValidationError,
                       match=r"'contact.release_threshold' = 50.0 is invalid \(allowed: below 'contact.force_threshold'"):
        params(**{'contact.release_threshold': 50.0})
    with pytest.raises(ParameterValidationError, match="'touchdown.min_speed'"):
        params(**{'touchdown.min_speed': 6.0})
    with pytest.raises(ParameterValidationError, match="'strategy'"):
        load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES, (), {'strategy': 'magic'})
    config = controller_config(params())
    assert config.strategy == 'velocity_planning' and config.contact.force_threshold == 40.0
    with pytest.raises(AttributeError, match='frozen'):
        config.contact.force_threshold = 1.0


def test_a_new_configuration_waits_for_the_end_of_the_buffer():
    c = make(strategy='velocity_planning')
    commands, leg = drop(c, after=20)
    assert c.phase == Phase.BUFFERING
    running = c.strategy
    assert c.reconfigure(controller_config(params(**{'velocity_planning.duration': 0.1}))) is False
    assert c.strategy is running and c.config.velocity_planning.duration == 0.3   # the plan goes on
    t = (50 + 143 + 20) * DT
    while c.phase == Phase.BUFFERING:
        t += DT
        c.on_joint_state(t, leg.q, leg.qd)
        leg.apply(c.on_force(t, 300.0))
    assert c.phase == Phase.HOLD and t == pytest.approx(0.05 + 0.143 + 0.3, abs=3 * DT)
    assert c.config.velocity_planning.duration == 0.1 and c.strategy is not running
    assert c.pending_config is None


def test_a_new_configuration_applies_at_once_when_armed_but_not_in_a_fault_that_resumes():
    c = make(strategy='velocity_planning', arm_on_free_fall=False)
    c.arm()
    assert c.reconfigure(controller_config(params(**{'contact.force_threshold': 400.0}))) is True
    c.on_joint_state(0.0, c.leg.touchdown_position, (0.0, 0.0))
    c.on_force(0.0, 0.0)
    c.on_joint_state(0.001, c.leg.touchdown_position, (0.0, 0.0))
    assert c.on_force(0.001, 300.0).phase == Phase.ARMED         # below the new threshold
    c.on_joint_state(0.002, c.leg.touchdown_position, (0.0, 0.0))
    assert c.on_force(0.002, 450.0).phase == Phase.BUFFERING
    c.check_inputs(0.1)                                           # dropout mid-buffer
    assert c.phase == Phase.FAULT and not c.at_safe_point
    assert c.reconfigure(controller_config(params(**{'velocity_planning.duration': 0.2}))) is False
    c.reset()
    assert c.phase == Phase.IDLE and c.config.velocity_planning.duration == 0.2


@pytest.mark.parametrize('strategy', ['none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force',
                                      'stopping_guidance'])
@pytest.mark.parametrize('confirmation', ['none', 'imu_or_joints'])
def test_the_start_up_rehearsal_runs_every_strategy_through_its_touchdown_and_leaves_the_controller_alone(
        strategy, confirmation):
    p = params(strategy=strategy, **{'contact.confirmation': confirmation})
    controller = BufferController(leg_config(p), controller_config(p))
    phases = rehearse_drop(leg_config(p), controller_config(p))
    assert phases[-2:] == [Phase.FALLING, Phase.BUFFERING]       # the trigger sample and its stance ran
    assert controller.phase == Phase(p['start_phase']) and controller.samples['force'] == 0


@pytest.mark.parametrize('strategy', ['none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force',
                                      'stopping_guidance'])
def test_rehearsing_the_touchdown_while_falling_changes_no_command(strategy):
    """Called after every command (the node calls it after the falling ones), the rehearsal runs only
    while FALLING and on a scratch strategy: the drop's commands are the same to the last bit (seen
    failing with the phase check taken out)."""
    plain, rehearsing = make(strategy=strategy), make(strategy=strategy)
    expected, _ = drop(plain)
    commands, _ = drop(rehearsing, rehearse=True)
    assert [(c.mode, c.phase, c.planned_hip_velocity, c.values.tolist()) for c in commands] == \
        [(c.mode, c.phase, c.planned_hip_velocity, c.values.tolist()) for c in expected]
    falling = sum(c.phase == Phase.FALLING for c in commands)
    assert falling > 100 and rehearsing.rehearsals == falling
    assert rehearsing.status()['touchdown_rehearsals'] == falling


def test_a_rehearsal_that_fails_is_reported_and_never_stops_the_fall():
    c = make(strategy='min_peak_force')

    def broken(*args):
        raise ZeroDivisionError('float division by zero')
    c._rehearsal.start = broken
    commands, _ = drop(c, rehearse=True)
    assert commands[-1].phase == Phase.HOLD and c.hold_reason == 'strategy finished'   # the drop went on
    assert c.status()['touchdown_rehearsal_error'] == 'ZeroDivisionError: float division by zero'


def test_the_rehearsal_is_skipped_once_the_next_sample_is_due():
    """A loop that has fallen behind (its clock a sample interval past the last sample) rehearses nothing."""
    c = make(strategy='min_peak_force')
    drop(c, fall_samples=100, after=0)
    assert c.phase == Phase.FALLING and c.force_interval == pytest.approx(DT)
    t = c.last_force_time
    assert c.rehearse_touchdown(now=t) and c.rehearse_touchdown(now=t + 0.6 * DT)
    assert not c.rehearse_touchdown(now=t + DT) and not c.rehearse_touchdown(now=t + 3 * DT)
    assert c.rehearsals == 2 and c.status()['touchdown_rehearsals_skipped'] == 2


def test_the_drop_reports_its_first_buffer_command_and_the_sample_that_triggered_it():
    """What a bag's analysis looks for among the fall's commands (loop_timing): stopping_guidance
    commands its fall (the retraction), so the first non-zero command after the contact is not the
    buffer's. The report is the first BUFFERING command itself and its trigger sample's stamp; a reset
    clears it."""
    c = make(strategy='stopping_guidance')
    assert c.status()['first_buffer_command'] is None and c.status()['buffer_start_sample_time'] is None
    commands, _ = drop(c, after=50)
    touchdown = 50 + 143
    falling = [cmd for cmd in commands if cmd.phase == Phase.FALLING]
    assert any(np.any(cmd.values != 0.0) for cmd in falling)       # the retraction: a commanded fall
    first = commands[touchdown]
    assert first.phase == Phase.BUFFERING and commands[touchdown - 1].phase == Phase.FALLING
    status = c.status()
    assert status['buffer_start_sample_time'] == pytest.approx(touchdown * DT)
    mode, *values = status['first_buffer_command'].split()
    assert mode == first.mode and [float(v) for v in values] == [float(v) for v in first.values]  # exact
    c.reset()
    assert c.status()['first_buffer_command'] is None
