"""The drop rig: the paper's single-leg bench in PyBullet, stepped by the caller (no rclpy).

``DropRig(leg, sim)`` builds the generated URDF (hip block on a frictionless vertical rail, thigh,
shank, foot sphere with a compliant pad: ``foot_contact`` by default, PyBullet's own soft contact with
``contact.model: kelvin_voigt``), ``reset()`` stands it at the start pose, ``drop()``
lifts it so the foot is ``drop.height`` above the ground and releases it, ``step(mode, command)``
applies a velocity [rad/s] or effort [N m] command to [hip_joint, knee_joint] and advances one
physics step. Every call returns a ``RigSample`` of what the sensors (and ground truth) see.

Joint angles are those of the paper's Eq. 1 (see ``urdf``); the touchdown pose of config/leg.yaml
puts the foot right under the hip (x1 = 0).
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import numpy as np

from force_sensor_driver.calibration import LinearCalibration
from leg_common.actuator import MitActuator
from leg_common.leg_config import LegConfig
from leg_common.leg_model import LegModel

from .command_delay import CommandDelay
from .foot_contact import NO_CONTACT, ContactForce, HuntCrossleyFoot
from .load_cell import LoadCellModel
from .quiet_bullet import connect, pybullet
from .sim_config import SimConfig, load_rig_config
from .urdf import RAIL_JOINT, build_urdf

MODES = ('velocity', 'effort')
HUNT_CROSSLEY = 'hunt_crossley'
RAIL, HIP, KNEE = 0, 1, 2          # PyBullet joint (= child link) indices, in URDF order
SHANK_LINK = KNEE                  # the foot sphere is the shank's collision shape

__all__ = ['DropRig', 'RigSample', 'SimConfig', 'MODES', 'load_rig_config']


@dataclass(slots=True)
class RigSample:
    """One physics step as seen by the sensors, plus ground truth. SI units, world z up."""
    time: float                          # [s] sim time (monotonic across drop/reset)
    joint_position: np.ndarray           # (2,) [rad] hip, knee (Eq. 1 angles)
    joint_velocity: np.ndarray           # (2,) [rad/s]
    joint_effort: np.ndarray             # (2,) [N m] applied motor torque
    rail_height: float                   # [m] hip height above the ground (rail_joint position)
    rail_velocity: float                 # [m/s] hip vertical velocity
    foot_axial_force: float              # [N] true F_r along the shank, compression positive
    contact_force_world: np.ndarray      # (3,) [N] ground on foot, world frame
    imu_linear_acceleration: np.ndarray  # (3,) [m/s^2] accelerometer (+g on z at rest)
    imu_angular_velocity: np.ndarray     # (3,) [rad/s]
    load_cell_voltage: float             # [V] ADC reading of the foot load cell
    in_contact: bool                     # foot touches the ground (normal force > 0)
    load_cell_saturated: bool = False    # ADC at its range limit
    foot_height: float = 0.0             # [m] lowest point of the foot above the ground
    mode: str = 'velocity'               # motor mode applied in this step
    command: np.ndarray = field(default_factory=lambda: np.zeros(2))  # what the motors got
    torque_saturated: np.ndarray = field(default_factory=lambda: np.zeros(2, bool))  # datasheet
    #                                    actuator: the envelope cut the commanded torque [hip, knee]


def _light_foot_mass(leg: LegConfig) -> float:
    """[kg] The lightest mass at the foot: the shank swinging about the knee, m/3."""
    return leg.shank_mass / 3.0


def _check_pad_stability(leg: LegConfig, sim: SimConfig) -> None:
    """The rig's pad force is explicit in time: keep ω·dt <= 1 for the lightest mass at the foot
    (the shank swinging about the knee, m/3), or the contact blows up instead of bouncing. (Its
    damping, which grows with the load, is kept within its bound step by step: DropRig's
    _damping_rate_limit.)"""
    from leg_common.param_spec import ParameterValidationError

    light_mass = _light_foot_mass(leg)
    substep = sim.time_step / sim.substeps
    if sim.contact_stiffness * substep ** 2 > light_mass:
        needed = math.ceil(sim.time_step * math.sqrt(sim.contact_stiffness / light_mass))
        raise ParameterValidationError(
            f"parameter 'contact.stiffness' = {sim.contact_stiffness:g} is too stiff for "
            f"'physics.time_step' = {sim.time_step:g} with 'physics.substeps' = {sim.substeps} "
            f"(allowed: <= {light_mass / substep ** 2:.3g} N/m; use physics.substeps >= {needed})")


def _check_actuator_stability(leg: LegConfig, sim: SimConfig) -> None:
    """The datasheet actuator's loop is explicit in time (torque from the speed and position at the
    start of each substep, the reflected inertia from the acceleration of the one before): keep
    kd dt + kp dt^2 <= J / 2 for the lightest joint inertia, the free shank about the knee (m l^2 / 3)
    plus the reflected rotor inertia. Measured on the default rig at 1 kHz: kd = 40 N m s/rad tracks,
    70 and above oscillate in the air (the coupled two-joint leg is lighter than the shank alone);
    with kd = 40 the position term rings from kp ~ 2e4 and diverges at 1e5 N m/rad.
    """
    from leg_common.param_spec import ParameterValidationError

    substep = sim.time_step / (sim.substeps if sim.contact_model == HUNT_CROSSLEY else 1)
    shank = leg.shank_mass * leg.shank_length ** 2 / 3.0
    for joint, spec in zip(leg.joint_names, sim.actuators):
        inertia = shank + spec.reflected_inertia
        if spec.velocity_kd * substep > 0.5 * inertia:
            raise ParameterValidationError(
                f"parameter 'actuator.velocity_kd' = {spec.velocity_kd:g} ({joint}) is too stiff for "
                f"'physics.time_step' = {sim.time_step:g} (allowed: <= {0.5 * inertia / substep:.3g} "
                f"N m s/rad; use physics.substeps or a smaller time step)")
        if spec.velocity_kd * substep + spec.velocity_kp * substep ** 2 > 0.5 * inertia:
            allowed = (0.5 * inertia - spec.velocity_kd * substep) / substep ** 2
            raise ParameterValidationError(
                f"parameter 'actuator.velocity_kp' = {spec.velocity_kp:g} ({joint}) is too stiff for "
                f"'physics.time_step' = {sim.time_step:g} with 'actuator.velocity_kd' = "
                f"{spec.velocity_kd:g} (allowed: <= {allowed:.3g} N m/rad; use physics.substeps or a "
                f"smaller time step)")


class DropRig:
    """PyBullet single-leg drop rig; one physics client per rig (several rigs may coexist)."""

    def __init__(self, leg: LegConfig, sim: SimConfig, gui: bool = False):
        self.leg = leg
        self.model = LegModel.from_leg(leg)     # Eq. 1 geometry and the link frames
        self.sim = sim
        self.time_step = sim.time_step
        self.time = 0.0
        self.urdf = build_urdf(leg, sim)
        self._client = connect(gui)
        # The per-step calls bound once: BulletClient's __getattr__ costs ~5 µs per call.
        cid = self._client._client
        self._step_simulation = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._joint_states = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        self._motor_array = functools.partial(pybullet.setJointMotorControlArray, physicsClientId=cid)
        self._external_force = functools.partial(pybullet.applyExternalForce, physicsClientId=cid)
        self._contact_points = functools.partial(pybullet.getContactPoints, physicsClientId=cid)
        self._max_torque = [float(f) for f in sim.max_torque]
        self._load_cell = LoadCellModel(
            LinearCalibration(sim.calibration_gain, sim.calibration_offset), sim.load_cell_noise,
            sim.adc_min_voltage, sim.adc_max_voltage, sim.adc_bits)
        self._rng = np.random.default_rng(sim.seed)
        self._own_contact = sim.contact_model == HUNT_CROSSLEY
        if self._own_contact:
            _check_pad_stability(leg, sim)
        self._foot = HuntCrossleyFoot(sim.contact_stiffness, sim.hunt_crossley_damping,
                                      sim.lateral_friction, sim.tangential_stiffness,
                                      sim.tangential_damping) if self._own_contact else None
        # The pad's damping rate is capped at what one explicit substep can apply to the foot's mass
        # without reversing its motion (foot_contact: soft soil under load broke it); well below what
        # the lightest mass allows no cap is needed and the mass matrix is not asked for (over the joint
        # ranges the foot's effective mass stays above 0.95 of the shank's third: half of it is the margin).
        self._substep_time = sim.time_step / sim.substeps
        self._light_damping_rate = 0.5 * _light_foot_mass(leg) / self._substep_time
        self._mass_matrix = functools.partial(pybullet.calculateMassMatrix, physicsClientId=cid)
        self._contact, self._foot_point = NO_CONTACT, (0.0, 0.0)
        # PyBullet's contact with substeps reports the last substep's impulses over the whole time
        # step; the rig's own contact substeps itself (one PyBullet step per substep).
        self._impulse_scale = 1.0 if self._own_contact else float(sim.substeps)
        # The actuators: PyBullet's ideal velocity motor, or the datasheet actuator's own law applied
        # as joint torques every (sub)step. Commands reach them through the bus/latency delay.
        self._datasheet = sim.actuator_model == 'datasheet'
        if self._datasheet:
            _check_actuator_stability(leg, sim)
        self._actuators = tuple(MitActuator(spec) for spec in sim.actuators) if self._datasheet else ()
        bus_steps = round(sim.bus_delay / sim.time_step) if self._datasheet else 0
        self._delay = CommandDelay([d + bus_steps for d in sim.delay_steps],
                                   sim.delay_weights or None, sim.delay_seed)
        self._delayed = self._delay.max_steps > 0
        self._step_index = 0
        self._motor_torque = (0.0, 0.0)
        self._saturated = np.zeros(2, bool)
        self._last_joint_velocity = (0.0, 0.0)
        self._build()
        self.reset()

    def set_live_config(self, sim: SimConfig) -> None:
        """Take a run-time change of the live parameters (drop height, sensor noise, seed): call it
        before ``drop``/``reset``, which re-seed the noise. Everything else is built into the rig."""
        self.sim = sim
        self._load_cell.noise_stddev = sim.load_cell_noise

    @classmethod
    def from_config(cls, override_files=(), overrides: dict | None = None, gui: bool = False):
        """A rig configured like the leg_sim_bridge node (installed config/*.yaml + overrides)."""
        leg, sim = load_rig_config(override_files, overrides)
        return cls(leg, sim, gui=gui)

    # -- set-up -------------------------------------------------------------------------------
    def _build(self) -> None:
        c, sim = self._client, self.sim
        c.resetSimulation()
        c.setGravity(0.0, 0.0, -self.leg.gravity)
        if self._own_contact:
            c.setPhysicsEngineParameter(fixedTimeStep=sim.time_step / sim.substeps, numSubSteps=0,
                                        numSolverIterations=sim.solver_iterations,
                                        deterministicOverlappingPairs=1)
        else:
            c.setPhysicsEngineParameter(fixedTimeStep=sim.time_step, numSubSteps=sim.substeps,
                                        numSolverIterations=sim.solver_iterations,
                                        deterministicOverlappingPairs=1)
        # With the rig's own pad model the ground has no collision shape (the force is applied by
        # _apply_contact); with kelvin_voigt PyBullet's solver makes the contact.
        plane = -1 if self._own_contact else c.createCollisionShape(pybullet.GEOM_PLANE)
        floor = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.6, 0.04, 0.02],
                                    visualFramePosition=[0.0, 0.0, -0.02],
                                    rgbaColor=[0.75, 0.75, 0.7, 1.0])   # for the pictures only
        self.ground = c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane,
                                        baseVisualShapeIndex=floor)
        self._urdf_path = self._write_temp_urdf()
        self.body = c.loadURDF(self._urdf_path, useFixedBase=True,
                               flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        os.unlink(self._urdf_path)
        names = [c.getJointInfo(self.body, j)[1].decode() for j in range(c.getNumJoints(self.body))]
        assert names == [RAIL_JOINT, *self.leg.joint_names], names
        # No air drag, no rail friction: the paper's bench falls freely on its rail.
        c.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0)
        for link in (RAIL, HIP, KNEE):
            c.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=sim.joint_damping if link != RAIL else 0.0,
                             maxJointVelocity=1000.0)
        c.changeDynamics(self.body, SHANK_LINK, contactStiffness=sim.contact_stiffness,
                         contactDamping=sim.contact_damping, lateralFriction=sim.lateral_friction,
                         restitution=sim.restitution)
        c.changeDynamics(self.ground, -1, lateralFriction=sim.lateral_friction,
                         restitution=sim.restitution)
        # PyBullet gives every joint a default velocity motor: the rail must be passive.
        c.setJointMotorControl2(self.body, RAIL, pybullet.VELOCITY_CONTROL, force=0.0)
        if self._datasheet:      # the actuator law makes the joint torques: no PyBullet motor
            for joint in (HIP, KNEE):
                c.setJointMotorControl2(self.body, joint, pybullet.VELOCITY_CONTROL, force=0.0)

    def _write_temp_urdf(self) -> str:
        import tempfile
        handle, path = tempfile.mkstemp(prefix='leg_sim_rig_', suffix='.urdf')
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            stream.write(self.urdf)
        return path

    def write_urdf(self, path: str | os.PathLike) -> str:
        """Write the generated URDF (for inspection or other tools); returns the path."""
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(self.urdf)
        return os.fspath(path)

    # -- poses --------------------------------------------------------------------------------
    def hip_height_for(self, foot_height: float, q: np.ndarray | None = None) -> float:
        """Rail position that puts the foot's lowest point ``foot_height`` above the ground."""
        q = self.leg.touchdown_position if q is None else q
        return foot_height + self.sim.foot_radius + self.model.foot_point(q[0], q[1])[1]

    def _place(self, hip_height: float, q: np.ndarray, supported: bool) -> RigSample:
        c = self._client
        c.resetJointState(self.body, RAIL, hip_height, 0.0)
        c.resetJointState(self.body, HIP, float(q[0]), 0.0)
        c.resetJointState(self.body, KNEE, float(q[1]), 0.0)
        self._rng = np.random.default_rng(self.sim.seed)
        self._previous_rail_velocity = 0.0
        if self._foot is not None:
            self._foot.reset()
        self._contact, self._foot_point = NO_CONTACT, (0.0, 0.0)
        self._mode = None
        self._command = np.zeros(2)
        self._delay.reset(('velocity', self._command))
        self._step_index = 0
        self._motor_torque = (0.0, 0.0)
        self._saturated = np.zeros(2, bool)
        self._last_joint_velocity = (0.0, 0.0)
        for actuator, position in zip(self._actuators, q):   # the velocity reference starts here
            actuator.reset(float(position))
        # Joints held (zero velocity) until the first step says otherwise.
        self._apply('velocity', self._command)
        # Standing: at rest (a = 0); released: free fall (a = -g), as an accelerometer reads it.
        return self._sample(placed_acceleration=0.0 if supported else -self.leg.gravity)

    def reset(self) -> RigSample:
        """Start pose: standing on the ground at the touchdown pose, spring at static deflection."""
        deflection = self.leg.weight / self.sim.contact_stiffness
        return self._place(self.hip_height_for(-deflection), self.leg.touchdown_position,
                           supported=True)

    def drop(self, height: float | None = None) -> RigSample:
        """Foot ``height`` (default drop.height) above the ground, touchdown pose, released."""
        height = self.sim.drop_height if height is None else float(height)
        if not (math.isfinite(height) and height >= 0.0):
            raise ValueError(f'drop height must be a finite number >= 0, got {height!r}')
        return self._place(self.hip_height_for(height), self.leg.touchdown_position,
                           supported=height <= 0.0)

    # -- stepping -----------------------------------------------------------------------------
    def _apply(self, mode: str, command: np.ndarray) -> None:
        motors, joints = self._motor_array, (HIP, KNEE)
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if self._datasheet:          # torques are made per (sub)step by _drive_actuators
            pass
        elif mode == 'velocity':
            # A velocity motor keeps its target between steps: only a change is sent.
            if (self._mode != 'velocity' or command[0] != self._command[0]
                    or command[1] != self._command[1]):
                motors(self.body, joints, pybullet.VELOCITY_CONTROL,
                       targetVelocities=(float(command[0]), float(command[1])), forces=self._max_torque)
        elif mode == 'effort':
            if self._mode != 'effort':
                # Release the velocity motors, or they fight the torque.
                motors(self.body, joints, pybullet.VELOCITY_CONTROL,
                       targetVelocities=(0.0, 0.0), forces=(0.0, 0.0))
            # Torques are cleared after every stepSimulation: sent each step.
            motors(self.body, joints, pybullet.TORQUE_CONTROL,
                   forces=(float(command[0]), float(command[1])))
        self._mode = mode
        self._command = command

    def step(self, mode: str, command) -> RigSample:
        """Apply ``command`` ([hip, knee], rad/s or N m) and advance one physics step. The command has
        been through the joint-command contract (``leg_common.joint_command``): finite, within limits."""
        applied = np.asarray(command, float)
        if self._delayed:
            mode, applied = self._delay.push(self._step_index, (mode, applied))
        self._step_index += 1
        self._apply(mode, applied)
        substeps = self.sim.substeps if self._own_contact else 1
        substep_time = self.time_step / substeps
        for substep in range(substeps):
            states = None
            if substep:
                states = self._joint_states(self.body, (RAIL, HIP, KNEE))
                self._contact, self._foot_point = self._foot_contact(states)
            if self._datasheet:
                self._drive_actuators(states or self._joint_states(self.body, (RAIL, HIP, KNEE)),
                                      substep_time)
            if self._own_contact:
                self._apply_contact(self._contact)
            self._step_simulation()
        self.time += self.time_step
        return self._sample()

    def _drive_actuators(self, states, dt: float) -> None:
        """The datasheet actuators' torques for this (sub)step from the joint speeds at its start
        (explicit, like the firmware's loop; its velocity reference integrates the command over the
        substep); the reflected rotor inertia resists the joint acceleration of the step before."""
        _, hip, knee = states
        speeds, positions = (hip[1], knee[1]), (hip[0], knee[0])
        torques = []
        for i, actuator in enumerate(self._actuators):
            acceleration = (speeds[i] - self._last_joint_velocity[i]) / dt
            torques.append(actuator.torque(self._mode, float(self._command[i]), speeds[i], acceleration,
                                           positions[i], dt))
        self._last_joint_velocity = speeds
        self._motor_torque = (torques[0].motor, torques[1].motor)
        self._saturated = np.array((torques[0].saturated, torques[1].saturated))
        self._motor_array(self.body, (HIP, KNEE), pybullet.TORQUE_CONTROL,
                          forces=(torques[0].joint, torques[1].joint))

    # -- the rig's own foot pad (contact.model: hunt_crossley) ------------------------------------
    def _foot_kinematics(self, states) -> tuple[float, float, float, float]:
        """World (x, z) of the pad's lowest point and its velocity, from the joint states (Eq. 1)."""
        rail, hip, knee = states
        x1, x2, v1, v2 = self.model.foot_state(hip[0], knee[0], hip[1], knee[1])
        # The hip frame's x1 is the world's -x, x2 its -z (see leg_model).
        return -x1, rail[0] - x2 - self.sim.foot_radius, -v1, rail[1] - v2

    def _foot_contact(self, states) -> tuple[ContactForce, tuple[float, float]]:
        """The pad's force for these joint states, and the contact point (x, z)."""
        x, z, vx, vz = self._foot_kinematics(states)
        return self._foot.force(x, z, vx, vz, self._damping_rate_limit(states, -z)), (x, z)

    def _damping_rate_limit(self, states, penetration: float) -> float:
        """[N s/m] The most pad damping one explicit substep can apply: m_eff / dt, m_eff the foot's
        effective vertical mass with the joints free (1 / (j M⁻¹ jᵀ), M the rail-hip-knee mass matrix
        with the rotors' reflected inertia, j the foot height's gradient in (rail, q1, q2))."""
        if self._foot.damping_rate(penetration) <= self._light_damping_rate:
            return math.inf
        return self._foot_effective_mass(states) / self._substep_time

    def _foot_effective_mass(self, states) -> float:
        rail, hip, knee = states
        matrix = np.array(self._mass_matrix(self.body, [rail[0], hip[0], knee[0]]), float)
        for i, actuator in enumerate(self._actuators):
            matrix[1 + i, 1 + i] += actuator.spec.reflected_inertia
        (_, _), (j21, j22) = self.model.jacobian_entries(hip[0], knee[0])
        gradient = np.array((1.0, -j21, -j22))      # foot height = rail - x2(q) - foot radius
        return 1.0 / float(gradient @ np.linalg.solve(matrix, gradient))

    def _apply_contact(self, contact: ContactForce) -> None:
        """Apply the pad force at the contact point for the next PyBullet step (explicit)."""
        if not contact.in_contact:
            return
        x, z = self._foot_point
        self._external_force(self.body, SHANK_LINK, (contact.tangential, 0.0, contact.normal),
                             (x, 0.0, z), pybullet.WORLD_FRAME)

    # -- sensors ------------------------------------------------------------------------------
    def _sample(self, placed_acceleration: float | None = None) -> RigSample:
        leg, sim = self.leg, self.sim
        states = self._joint_states(self.body, (RAIL, HIP, KNEE))
        rail, hip, knee = states
        q1, q2 = hip[0], knee[0]
        fx = fy = fz = 0.0
        in_contact = False
        scale = self._impulse_scale
        if self._own_contact:
            self._contact, self._foot_point = self._foot_contact(states)
            fx, fz, in_contact = self._contact.tangential, self._contact.normal, self._contact.in_contact
        points = () if self._own_contact else self._contact_points(self.body, self.ground, SHANK_LINK, -1)
        for point in points:
            normal = point[9] * scale
            if normal <= 0.0:
                continue
            in_contact = True
            # Force on body A (the leg) from B (the ground): normal along contactNormalOnB (B -> A),
            # plus the two friction components along their directions.
            n, d1, d2, f1, f2 = point[7], point[11], point[13], point[10] * scale, point[12] * scale
            fx += normal * n[0] + f1 * d1[0] + f2 * d2[0]
            fy += normal * n[1] + f1 * d1[1] + f2 * d2[1]
            fz += normal * n[2] + f1 * d1[2] + f2 * d2[2]
        # Shank axis knee -> foot in world axes is (-sin(q1 + q2), 0, -cos(q1 + q2)) (Eq. 1);
        # F_r is the load along it, compression positive.
        angle = q1 + q2
        axial = fx * math.sin(angle) + fz * math.cos(angle)
        rail_velocity = rail[1]
        # Accelerometer: specific force a - g (world = hip axes: the block only translates). The
        # step's acceleration is exact from the velocity change (semi-implicit Euler).
        if placed_acceleration is None:
            acceleration_z = (rail_velocity - self._previous_rail_velocity) / self.time_step
        else:
            acceleration_z = placed_acceleration
        self._previous_rail_velocity = rail_velocity
        imu_acceleration = np.array((0.0, 0.0, acceleration_z + leg.gravity))
        rng = self._rng
        if sim.accel_noise > 0.0:
            imu_acceleration += sim.accel_noise * rng.standard_normal(3)
        if sim.gyro_noise > 0.0:
            imu_rate = sim.gyro_noise * rng.standard_normal(3)
        else:
            imu_rate = np.zeros(3)
        volts, saturated = self._load_cell.read(axial, rng)
        x2 = self.model.foot_point(q1, q2)[1]
        if self._datasheet:              # what the motors report: their torque from the current
            effort = np.array(self._motor_torque)
        else:
            effort = (self._command.copy() if self._mode == 'effort'
                      else np.array((hip[3] * scale, knee[3] * scale)))
        return RigSample(
            time=self.time, joint_position=np.array((q1, q2)),
            joint_velocity=np.array((hip[1], knee[1])), joint_effort=effort,
            rail_height=rail[0], rail_velocity=rail_velocity, foot_axial_force=axial,
            contact_force_world=np.array((fx, fy, fz)), imu_linear_acceleration=imu_acceleration,
            imu_angular_velocity=imu_rate, load_cell_voltage=volts, in_contact=in_contact,
            load_cell_saturated=saturated, foot_height=rail[0] - x2 - sim.foot_radius,
            mode=self._mode, command=self._command, torque_saturated=self._saturated.copy())

    # -- pictures and shutdown ----------------------------------------------------------------
    @property
    def client(self):
        """The PyBullet client (rendering, debugging)."""
        return self._client

    def close(self) -> None:
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *_exc_info):
        self.close()
