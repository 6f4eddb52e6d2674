"""Parameters of the sim bridge (values in config/sim.yaml; ranges and units here).

The rig (pure core) and the node read the same specs: ``SIM_PARAMS`` describe the physics, the model
and the sensors (the flat ``SimConfig`` view, attribute = each spec's ``field``); ``BRIDGE_PARAMS``
the node's hand-shake and diagnostics. The load-cell line and ADC range are the force sensor's own
spec (``force_sensor_driver.parameters.CALIBRATION_PARAMS``), so driver and sim check them alike.
``live=True`` (drop height, sensor noise and seed): settable at run time, taken at the next ~/drop
or ~/reset; ``lockstep.resync_quiet`` too, applied at once through a resync (leg_drop sets it); the
physics, the pad and the rest of the hand-shake are read-only (they are built into the rig).
"""
from __future__ import annotations

from force_sensor_driver.parameters import CALIBRATION_PARAMS
from leg_common.actuator import ACTUATOR_PARAMS
from leg_common.param_spec import ParameterSet, ParamSpec

from .terrain import terrain_names

NODE_NAME = 'leg_sim_bridge'
CONFIG_FILES = ('leg.yaml', 'actuator.yaml', 'sim.yaml', 'force_sensor.yaml')

SIM_PARAMS = ParameterSet((
    # physics
    ParamSpec('physics.time_step', 'double', 'physics (and sample) period', 1e-4, 0.01, unit='s'),
    ParamSpec('physics.substeps', 'integer', 'solver substeps per time step (contact resolution)',
              1, 50),
    ParamSpec('physics.solver_iterations', 'integer', 'constraint solver iterations per substep',
              5, 500),
    ParamSpec('drop.height', 'double', 'foot height above the ground at release', 0.0, 2.0, unit='m', field='drop_height', live=True),
    # model (leg geometry and masses come from leg.yaml)
    ParamSpec('model.hip_block_size', 'double_array', 'hip block box (x, y, z)', 0.01, 1.0,
              length=3, unit='m'),
    ParamSpec('model.thigh_width', 'double', 'thigh square cross-section side', 0.005, 0.3, unit='m'),
    ParamSpec('model.shank_width', 'double', 'shank square cross-section side', 0.005, 0.3, unit='m'),
    ParamSpec('model.foot_radius', 'double', 'foot sphere radius (centre = shank tip, Eq. 1)',
              0.002, 0.1, unit='m'),
    ParamSpec('model.joint_damping', 'double', 'viscous damping of hip and knee', 0.0, 100.0,
              unit='N m s/rad'),
    # foot-ground contact: compliant pad (foot_contact.py), Coulomb friction
    ParamSpec('contact.model', 'string',
              'hunt_crossley: F = k d (1 + beta d_dot), computed by the rig (default); kelvin_voigt: '
              "PyBullet's soft contact F = k d + c d_dot (force jumps to c v at first contact)",
              choices=('hunt_crossley', 'kelvin_voigt'), field='contact_model'),
    ParamSpec('contact.stiffness', 'double', 'foot-ground contact stiffness k (both models)',
              1e3, 1e8, unit='N/m', field='contact_stiffness'),
    ParamSpec('contact.hunt_crossley_damping', 'double',
              'Hunt-Crossley damping beta (restitution ~ 1 - 2/3 beta v)', 0.0, 100.0, unit='s/m'),
    ParamSpec('contact.tangential_stiffness', 'double',
              'hunt_crossley: stick spring of the foot along the ground', 1e3, 1e8, unit='N/m'),
    ParamSpec('contact.tangential_damping', 'double',
              'hunt_crossley: stick damper of the foot along the ground', 0.0, 1e4, unit='N s/m'),
    ParamSpec('contact.damping', 'double', 'kelvin_voigt: contact damping c', 0.0, 1e5,
              unit='N s/m', field='contact_damping'),
    ParamSpec('contact.lateral_friction', 'double', 'foot-ground Coulomb friction coefficient',
              0.0, 5.0),
    ParamSpec('contact.restitution', 'double', 'kelvin_voigt: foot-ground restitution', 0.0, 1.0),
    ParamSpec('contact.terrain', 'string',
              "named ground (terrain.py): its stiffness, hunt_crossley_damping and lateral_friction "
              "replace the contact.* values; '' = use contact.* as given",
              choices=('',) + terrain_names(), field='terrain'),
    # motors
    ParamSpec('motors.max_torque', 'double_array',
              'torque available to the velocity loop of [hip, knee]', 0.0, 10000.0,
              length=2, unit='N m'),
    ParamSpec('actuator.model', 'string',
              "ideal: PyBullet's velocity motor with motors.max_torque; datasheet: the actuator's own "
              'law (actuator.yaml: MIT velocity mode, torque-speed envelope, friction, reflected inertia, '
              'bus delay) applied as joint torques', choices=('ideal', 'datasheet'),
              field='actuator_model'),
    *ACTUATOR_PARAMS,
    # command latency (on top of the lockstep's one step and the actuator's bus delay)
    ParamSpec('delay.steps', 'integer_array',
              'command delay in physics steps: one value = fixed, several = drawn per command', 0, 1000,
              field='delay_steps'),
    ParamSpec('delay.weights', 'double_array',
              'histogram weights of delay.steps (one per value)', 0.0, 1e9, field='delay_weights'),
    ParamSpec('delay.seed', 'integer', 'seed of the delay draws (re-seeded at every drop/reset)',
              0, 2**31 - 1, field='delay_seed'),
    # sensors
    ParamSpec('sensors.seed', 'integer', 'noise generator seed (re-seeded at every drop/reset)',
              0, 2**31 - 1, live=True),
    ParamSpec('sensors.load_cell.noise_stddev', 'double', 'load-cell voltage noise (Gaussian)',
              0.0, 10.0, unit='V', field='load_cell_noise', live=True),
    ParamSpec('sensors.imu.accel_noise_stddev', 'double', 'accelerometer noise (Gaussian)',
              0.0, 100.0, unit='m/s^2', field='accel_noise', live=True),
    ParamSpec('sensors.imu.gyro_noise_stddev', 'double', 'gyroscope noise (Gaussian)',
              0.0, 100.0, unit='rad/s', field='gyro_noise', live=True),
)) + CALIBRATION_PARAMS.read_only()   # force_sensor.yaml, shared with the driver (built into the rig)

BRIDGE_PARAMS = ParameterSet((
    ParamSpec('mode', 'string', 'lockstep: wait for one command per step; realtime: wall clock',
              choices=('lockstep', 'realtime')),
    ParamSpec('lockstep.timeout', 'double',
              'wall time to wait for a command before free-running', 0.01, 60.0, unit='s'),
    ParamSpec('lockstep.first_answer_timeout', 'double',
              'until the loop has answered once: wall time to wait for a command before free-running '
              '(a loop that matched after the first sample never answers it)', 0.01, 60.0, unit='s'),
    ParamSpec('lockstep.resync_quiet', 'double',
              'quiet wall time before (re-)entering lockstep, so no stale command is in flight; '
              'a set at run time re-enters lockstep through such a quiet pause', 0.0, 5.0, unit='s',
              live=True),
    ParamSpec('lockstep.lead_steps', 'integer',
              'steps the physics runs ahead of the command loop: the command answering sample k '
              'is applied at step k + 1 + lead_steps (0 = the plain hand-shake)', 0, 10),
    ParamSpec('command_timeout', 'double',
              'sim time without a command after which the joints hold (zero velocity)',
              0.001, 10.0, unit='s'),
    ParamSpec('realtime_factor', 'double', 'wall-clock pacing: sim seconds per wall second',
              0.01, 100.0),
    ParamSpec('realtime_priority', 'integer',
              'SCHED_FIFO priority of every bridge thread (0 = normal scheduling; needs CAP_SYS_NICE)',
              0, 99),
    ParamSpec('cpu', 'integer', 'pin every bridge thread to this CPU (-1 = no pinning): a realtime trial '
              'keeps the loop off the bridge\'s core', -1, 1023),
    ParamSpec('gui', 'bool', 'open the PyBullet GUI (needs a display)'),
    ParamSpec('sensor_data_qos', 'bool', 'best-effort sensor-data QoS on sensor and command streams'),
    ParamSpec('imu_frame', 'string', 'frame_id of /imu'),
    ParamSpec('world_frame', 'string', 'frame_id of ground truth'),
    ParamSpec('diagnostics_period', 'double', 'diagnostics publishing period', 0.05, 60.0, unit='s'),
    ParamSpec('record.bag_path', 'string',
              "write the six sensor/ground-truth streams and /clock into this new rosbag2 (MCAP) bag "
              "in-process, with their step's sim time ('' = publish only; drop_trial sets it per trial)"),
    ParamSpec('record.checkpoint_period', 'double',
              'hand the pending bag chunk to the kernel this often (recoverable after a kill)',
              0.05, 60.0, unit='s'),
))
