"""Parameters of the buffer_controller node (values in config/buffer_controller.yaml and leg.yaml).

``CONTROLLER_PARAMS`` is what the core takes (``controller_config(values).contact.force_threshold``);
``live=True`` marks what a user tunes between trials: settable at run time, applied by the core at
its next safe point (never mid-BUFFERING). Strategy, phases, timeouts, topics and QoS are read-only.
"""
from __future__ import annotations

from typing import Any, Mapping

from leg_common.actuator import ACTUATOR_PARAMS
from leg_common.leg_config import LEG_PARAMS
from leg_common.param_spec import Config, ParameterSet, ParamSpec, less_than, not_greater

NODE_NAME = 'buffer_controller'
CONFIG_FILES = ('leg.yaml', 'actuator.yaml', 'buffer_controller.yaml')

STRATEGIES = ('none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force', 'stopping_guidance')
START_PHASES = ('IDLE', 'ARMED')
CONFIRMATIONS = ('none', 'imu', 'imu_or_joints')
STANCE_CONTROLS = ('spin_up_then_force', 'joint_rates', 'task_impedance')
RETRACTION_PROFILES = ('quadratic', 'proportional', 'none')
FORCE_MODELS = ('inverse_dynamics', 'static')
# The actuator figures the stopping guidance plans against (config/actuator.yaml, shared with the sim
# and the CAN driver): its peak torque, the MIT velocity-mode gains (kd on the rate, kp on the drive's
# integrated reference) and the rotor's inertia through the gear (its force law's inverse dynamics).
_ACTUATOR = tuple(spec for spec in ACTUATOR_PARAMS
                  if spec.name in ('actuator.peak_torque', 'actuator.velocity_kd', 'actuator.velocity_kp',
                                   'actuator.rotor_inertia', 'actuator.gear_ratio'))

CONTROLLER_PARAMS = ParameterSet((
    ParamSpec('strategy', 'string', 'buffer strategy after touchdown', choices=STRATEGIES),
    ParamSpec('start_phase', 'string', 'phase at start-up and after ~/reset', choices=START_PHASES),
    ParamSpec('arm_on_free_fall', 'bool', 'free fall seen on the IMU arms the touchdown trigger'),
    ParamSpec('input_timeout', 'double', 'force or joint data older than this -> FAULT', 0.001, 10.0,
              unit='s'),
    ParamSpec('max_stamp_lead', 'double',
              'a force stamp this far ahead of the clock is from the future (rejected); a stream this '
              'far ahead of the clock restarted (time base resynchronised)', 0.001, 1e6, unit='s'),
    ParamSpec('recover_on_fresh_input', 'bool',
              'a FAULT from stale input clears when both streams are fresh again (else: only ~/reset)'),
    ParamSpec('joint_limit_margin', 'double', 'stop a joint this far before its limit', 0.0, 0.5,
              unit='rad'),
    ParamSpec('plan_fallback', 'string',
              'when the strategy cannot plan from the touchdown: buffer with the cubic, or FAULT (hold)',
              choices=('cubic', 'fault')),
    ParamSpec('command_lead_time', 'double', 'plans are evaluated this far ahead (one control period)',
              0.0, 0.1, unit='s'),
    ParamSpec('contact.force_threshold', 'double', 'touchdown when the axial load exceeds this',
              0.1, 1e5, unit='N', live=True),
    ParamSpec('contact.release_threshold', 'double', 'foot unloaded below this (hysteresis)',
              -1e3, 1e5, unit='N', live=True),
    ParamSpec('contact.debounce_samples', 'integer', 'consecutive samples above the threshold', 1, 100, live=True),
    ParamSpec('contact.force_rate_threshold', 'double', 'also trigger on a load rise this steep (0: off)',
              0.0, 1e9, unit='N/s', live=True),
    ParamSpec('contact.force_rate_min_force', 'double', 'rate trigger only above this load', 0.0, 1e5,
              unit='N', live=True),
    ParamSpec('contact.persistence_time', 'double',
              'the load must stay above the threshold this long (with debounce_samples)', 0.0, 0.1,
              unit='s', live=True),
    ParamSpec('contact.confirmation', 'string',
              'cross-check a load rise with the IMU deceleration (imu) or also the joint rates',
              choices=CONFIRMATIONS, live=True),
    ParamSpec('contact.confirmation_window', 'double',
              'a load rise not confirmed within this time is rejected as a glitch', 0.0005, 0.1,
              unit='s', live=True),
    ParamSpec('contact.imu_deceleration', 'double',
              'rise of the IMU specific force over its pre-contact level that confirms a touchdown',
              0.01, 100.0, unit='m/s^2', live=True),
    ParamSpec('contact.joint_rate_change', 'double',
              'change of a joint rate that confirms a touchdown (imu_or_joints)', 0.001, 100.0,
              unit='rad/s', live=True),
    ParamSpec('free_fall.acceleration_threshold', 'double', '|IMU specific force| below this is free fall',
              0.01, 9.0, unit='m/s^2', live=True),
    ParamSpec('free_fall.min_duration', 'double', 'free fall must last this long to arm', 0.0, 2.0,
              unit='s', live=True),
    ParamSpec('touchdown.drop_height', 'double', 'fallback touchdown speed sqrt(2 g h) without a seen fall',
              0.001, 5.0, unit='m', live=True),
    ParamSpec('touchdown.min_speed', 'double', 'touchdown speed estimate lower clamp', 0.01, 20.0,
              unit='m/s', live=True),
    ParamSpec('touchdown.max_speed', 'double', 'touchdown speed estimate upper clamp', 0.01, 20.0,
              unit='m/s', live=True),
    ParamSpec('velocity_planning.duration', 'double', 'T of the cubic (Eq. 12: 0.3 s)', 0.01, 5.0,
              unit='s', live=True),
    ParamSpec('velocity_planning.end_acceleration', 'double', 'a_end = S\'(T) (Eq. 12: 3 m/s^2)',
              0.0, 100.0, unit='m/s^2', live=True),
    ParamSpec('sigmoid.duration', 'double', 'length of the S-shaped deceleration', 0.01, 5.0, unit='s', live=True),
    ParamSpec('sigmoid.steepness', 'double', 'logistic steepness k', 0.1, 100.0, live=True),
    ParamSpec('min_peak_force.stroke', 'double', 'hip travel relative to the foot (capped by the joint limits)',
              0.005, 1.0, unit='m', live=True),
    ParamSpec('min_peak_force.contact_stiffness', 'double', 'foot pad stiffness k the plan assumes',
              1.0, 1e9, unit='N/m', live=True),
    ParamSpec('min_peak_force.contact_damping', 'double',
              'linear (Kelvin-Voigt) foot pad damping c the plan assumes', 0.0, 1e7, unit='N s/m', live=True),
    ParamSpec('min_peak_force.hunt_crossley_damping', 'double',
              'Hunt-Crossley pad damping beta the plan assumes, F = k d (1 + beta d_dot)',
              0.0, 100.0, unit='s/m', live=True),
    ParamSpec('min_peak_force.end_ramp_time', 'double', 'raised-cosine fall of the force to the weight',
              0.0, 1.0, unit='s', live=True),
    ParamSpec('min_peak_force.start_time_constant', 'double',
              'joint spin-up time constant at touchdown (0: fastest without force overshoot)',
              0.0, 0.2, unit='s', live=True),
    ParamSpec('min_peak_force.estimate_stiffness_samples', 'integer',
              're-plan once with the pad stiffness estimated from this many loaded samples (0: use '
              'contact_stiffness)', 0, 50, live=True),
    ParamSpec('stopping_guidance.stance_control', 'string',
              'spin_up_then_force: joint_rates for force_switch_time, then effort mode tau = J^T [0, F], F '
              'the push for the ground force F_d - D_f (x2_dot - S) (force_model; a force source: soft ground '
              'takes the compression it needs); '
              'joint_rates: q_dot = J^-1 [0, S] + the feed-forward torque through the velocity gain; '
              'task_impedance: effort mode, tau = J^T [0, F_d - D (x2_dot - S)] (the hip height only)',
              choices=STANCE_CONTROLS, live=True),
    ParamSpec('stopping_guidance.stroke_fraction', 'double',
              'share of the hip travel the joint limits allow that the stop may use', 0.1, 1.0, live=True),
    ParamSpec('stopping_guidance.torque_fraction', 'double',
              'share of the actuator peak torque the stance may ask for after the spin-up', 0.1, 1.0,
              live=True),
    ParamSpec('stopping_guidance.spin_up_time', 'double',
              'after touchdown the full actuator peak torque may be used this long', 0.0, 0.1, unit='s',
              live=True),
    ParamSpec('stopping_guidance.retraction_profile', 'string',
              'pre-contact foot retraction: quadratic (v^2 / (4 retraction_foot_speed) of the fall speed v: '
              'later in the fall, less than half the travel for the same foot speed at the contact), '
              'proportional (retraction x v) or none (the joints hold in the fall)',
              choices=RETRACTION_PROFILES, live=True),
    ParamSpec('stopping_guidance.retraction_foot_speed', 'double',
              'quadratic retraction: the foot falls at v - v^2 / (4 v_f), never faster than this v_f',
              0.1, 20.0, unit='m/s', live=True),
    ParamSpec('stopping_guidance.retraction', 'double',
              'proportional retraction: share of the fall speed (0: the joints hold in the fall)',
              0.0, 0.9, live=True),
    ParamSpec('stopping_guidance.retraction_limit', 'double', 'most foot retraction before the contact',
              0.0, 0.3, unit='m', live=True),
    ParamSpec('stopping_guidance.fall_extension', 'double',
              'foot extension away from the hip early in the fall, before the retraction (0: none); '
              'ground closer than it reaches meets a foot falling (1 + fall_extension_share) x the hip '
              'speed', 0.0, 0.2, unit='m', live=True),
    ParamSpec('stopping_guidance.fall_extension_share', 'double',
              'fall extension: the foot extends at this share of the fall speed', 0.0, 5.0, live=True),
    ParamSpec('stopping_guidance.impedance_damping', 'double',
              'task_impedance: damping D of the hip height rate about the guidance rate', 0.0, 1e5,
              unit='N s/m', live=True),
    ParamSpec('stopping_guidance.force_switch_time', 'double',
              'spin_up_then_force: after touchdown the joints are spun up in velocity mode this long, '
              'then the stance is a force source (effort mode)', 0.0, 0.2, unit='s', live=True),
    ParamSpec('stopping_guidance.force_model', 'string',
              'effort stances: the push along x2 that makes the ground force F_d - D (x2_dot - S) '
              '(inverse_dynamics: the pinned-foot leg with its link masses and the rotors\' reflected '
              'inertia) or that push taken as the ground force (static: Eq. 4 for a massless leg)',
              choices=FORCE_MODELS, live=True),
    ParamSpec('stopping_guidance.force_damping', 'double',
              'spin_up_then_force: damping D_f of the hip height rate about the guidance rate in the '
              'force phase', 0.0, 1e5, unit='N s/m', live=True),
    ParamSpec('stopping_guidance.hold_time', 'double',
              'after touchdown the leg stands in its stopped pose (weight fed forward) until this time',
              0.01, 10.0, unit='s', live=True),
    ParamSpec('stopping_guidance.hold_stiffness', 'double',
              'position term of the stand: joint rate per rad of drift from the stopped pose', 0.0, 1000.0,
              unit='1/s', live=True),
    ParamSpec('vmc.stiffness', 'double', 'virtual vertical spring at the hip', 0.0, 1e6, unit='N/m', live=True),
    ParamSpec('vmc.damping', 'double', 'virtual vertical damper at the hip', 0.0, 1e5, unit='N s/m', live=True),
    ParamSpec('vmc.duration', 'double', 'time under VMC before the zero-velocity hold', 0.01, 10.0,
              unit='s', live=True),
    ParamSpec('vmc.gravity_compensation', 'bool', 'add the supported weight (hip + thigh) to the force', live=True),
    ParamSpec('none.duration', 'double', 'BUFFERING time of the no-buffer strategy before HOLD', 0.0,
              10.0, unit='s', live=True),
    *_ACTUATOR,
), validators=(
    less_than('contact.release_threshold', 'contact.force_threshold', 'hysteresis'),
    not_greater('touchdown.min_speed', 'touchdown.max_speed'),
))

NODE_PARAMS = ParameterSet((
    ParamSpec('sensor_data_qos', 'bool', 'best-effort sensor-data QoS on the input streams'),
    ParamSpec('check_period', 'double', 'staleness check timer period', 0.001, 10.0, unit='s'),
    ParamSpec('input_alignment_wait', 'double',
              'under sim time: how long a force sample waits for the joint states and IMU of its own step '
              '(same stamp) before it is acted on without them (counted: unaligned_force)', 0.0, 10.0, unit='s'),
    ParamSpec('diagnostics_period', 'double', '/diagnostics period', 0.05, 60.0, unit='s'),
    ParamSpec('rehearse_at_start', 'bool',
              'run a synthetic drop through a scratch controller at start-up, so the first touchdown '
              'does not pay first-call costs (controller.rehearse_drop)'),
    ParamSpec('rehearse_while_falling', 'bool',
              'after each falling sample\'s command: the touchdown\'s planning on a scratch strategy from the '
              'present pose and fall speed, so the touchdown sample runs warm code '
              '(controller.rehearse_touchdown; commands unchanged)'),
))

BUFFER_CONTROLLER_PARAMS = LEG_PARAMS + CONTROLLER_PARAMS + NODE_PARAMS


def controller_config(values: Mapping[str, Any]) -> Config:
    """The core's nested frozen configuration from resolved values (extra keys ignored)."""
    return CONTROLLER_PARAMS.config(values)
