"""The fast path: rig, load-cell core and controller core stepped together without DDS.

The same classes the nodes wrap, in the order the lockstep node set runs them each step: the rig's
sample k (published by leg_sim_bridge after /clock) reaches the controller as IMU and joint state, its
load-cell voltage goes through ``ForceSensorCore`` (force_sensor_driver) to ``on_force``, whose single
command is applied by the rig in step k+1. Used for sweeps and parameter searches; a test holds it to
the full node set's peak force within 2 %.
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from leg_common.config import load_config
from leg_common.joint_command import CommandRejected, JointCommandLimiter

from .analysis import Series, TrialData
from .trial_nodes import BUFFER_CONTROLLER, SIM_BRIDGE

TRIAL_DURATION = 1.0     # [s] recorded after the release (fall ~0.14 s at 100 mm + buffer + settling)


def controller_overrides(strategy: str, drop_height: float) -> dict:
    """What drop_trial sets on buffer_controller for one trial (the node table's trial parameters)."""
    return BUFFER_CONTROLLER.trial(strategy, float(drop_height))


def sim_overrides(drop_height: float) -> dict:
    return SIM_BRIDGE.trial(None, float(drop_height))


def _controller(strategy: str, drop_height: float, params_files: Sequence[str | os.PathLike]):
    from leg_buffer_control.controller import BufferController
    from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS
    from leg_buffer_control.parameters import CONFIG_FILES as CONTROLLER_FILES
    from leg_buffer_control.parameters import NODE_NAME as CONTROLLER_NODE
    from leg_buffer_control.parameters import controller_config
    from leg_common.leg_config import leg_config

    cp = load_config(BUFFER_CONTROLLER_PARAMS, CONTROLLER_NODE, CONTROLLER_FILES, params_files,
                     controller_overrides(strategy, drop_height))
    return BufferController(leg_config(cp), controller_config(cp))


def _sensor_values(params_files: Sequence[str | os.PathLike]) -> dict:
    from force_sensor_driver.parameters import CONFIG_FILES as SENSOR_FILES
    from force_sensor_driver.parameters import DRIVER_PARAMS
    from force_sensor_driver.parameters import NODE_NAME as SENSOR_NODE
    return load_config(DRIVER_PARAMS, SENSOR_NODE, SENSOR_FILES, params_files)


def load_cores(strategy: str, drop_height: float, params_files: Sequence[str | os.PathLike] = ()):
    """(rig, sensor core, controller) configured exactly like the nodes of a drop_trial run."""
    from force_sensor_driver.sensor_core import make_sensor_core
    from leg_sim_bridge.rig import DropRig
    from leg_sim_bridge.sim_config import load_rig_config

    leg, sim = load_rig_config(params_files, sim_overrides(drop_height))
    rig = DropRig(leg, sim)
    return rig, make_sensor_core(_sensor_values(params_files)), _controller(strategy, drop_height, params_files)


class TrialBench:
    """Several trials of one rig configuration (one scenario, every strategy) on one rig: building a
    rig (a PyBullet client, its URDF) and reading its config cost about a third of a 1 s trial, so a
    sweep builds them once per scenario. Each trial gets a fresh sensor core and controller, and the
    rig is placed anew with its clock at 0, so a trial here is the same, sample for sample, as one on
    a rig of its own (``run_trial``)."""

    def __init__(self, drop_height: float, params_files: Sequence[str | os.PathLike] = ()):
        from leg_sim_bridge.rig import DropRig
        from leg_sim_bridge.sim_config import load_rig_config

        self.drop_height = float(drop_height)
        self.params_files = list(params_files)
        leg, sim = load_rig_config(self.params_files, sim_overrides(self.drop_height))
        self._sensor_values = _sensor_values(self.params_files)
        self.rig = DropRig(leg, sim)

    def run(self, strategy: str, duration: float = TRIAL_DURATION) -> TrialData:
        from force_sensor_driver.sensor_core import make_sensor_core

        controller = _controller(strategy, self.drop_height, self.params_files)
        self.rig.time = 0.0          # as on a new rig: the plan and the analysis see the same floats
        return _run(self.rig, make_sensor_core(self._sensor_values), controller, strategy, self.drop_height,
                    duration)

    def close(self) -> None:
        self.rig.close()

    def __enter__(self):
        return self

    def __exit__(self, *_exc_info):
        self.close()


def run_trial(strategy: str, drop_height: float, params_files: Sequence[str | os.PathLike] = (),
              duration: float = TRIAL_DURATION) -> TrialData:
    with TrialBench(drop_height, params_files) as bench:
        return bench.run(strategy, duration)


def _run(rig, sensor, controller, strategy, drop_height, duration) -> TrialData:
    leg = rig.leg
    limiter = JointCommandLimiter(leg.joint_names, leg.velocity_limit, leg.effort_limit)
    sample = rig.drop(drop_height)
    end = sample.time + duration
    rows = {k: [] for k in ('t', 'contact', 'tangential', 'axial_t', 'axial', 'q', 'qd', 'tau', 'imu', 'z', 'vz',
                            'plan_t', 'plan', 'cmd_t', 'cmd')}
    modes, phases = [], []
    last_phase = None
    while True:
        t = sample.time
        rows['t'].append(t)
        rows['contact'].append(sample.contact_force_world[2])
        rows['tangential'].append(sample.contact_force_world[0])
        rows['q'].append(sample.joint_position)
        rows['qd'].append(sample.joint_velocity)
        rows['tau'].append(sample.joint_effort)
        rows['imu'].append(sample.imu_linear_acceleration[2])
        rows['z'].append(sample.rail_height)
        rows['vz'].append(sample.rail_velocity)
        controller.on_imu(t, sample.imu_linear_acceleration)
        controller.on_joint_state(t, sample.joint_position, sample.joint_velocity, sample.joint_effort)
        reading = sensor.process(sample.load_cell_voltage)
        if reading is None:       # the driver publishes nothing for a rejected sample: no command
            command = None
        else:
            rows['axial_t'].append(t)
            rows['axial'].append(reading.force)
            command = controller.on_force(t, reading.force)
        phase = str(controller.phase)
        if phase != last_phase:
            phases.append((t, phase))
            last_phase = phase
        if t >= end:
            break
        if command is None:
            sample = rig.step(sample.mode, sample.command)
            continue
        rows['cmd_t'].append(t)
        rows['cmd'].append(np.asarray(command.values, float))
        modes.append(command.mode)
        if command.planned_hip_velocity is not None:
            rows['plan_t'].append(t)
            rows['plan'].append(command.planned_hip_velocity)
        try:   # the bridge's joint-command contract: clamp to the limits, a malformed one keeps the last
            applied = limiter.apply(command.mode, command.values)
        except CommandRejected:
            applied = sample.command
        sample = rig.step(command.mode, applied)

    t = np.array(rows['t'])
    return TrialData(
        strategy=strategy, drop_height=drop_height, mass=leg.total_mass, gravity=leg.gravity,
        thigh_length=leg.thigh_length, shank_length=leg.shank_length,
        contact_force=Series(t, rows['contact']), axial_force=Series(rows['axial_t'], rows['axial']),
        joint_position=Series(t, np.array(rows['q'])), joint_velocity=Series(t, np.array(rows['qd'])),
        joint_effort=Series(t, np.array(rows['tau'])), imu_acceleration_z=Series(t, rows['imu']),
        hip_height=Series(t, rows['z']), hip_velocity=Series(t, rows['vz']),
        plan=Series(rows['plan_t'], rows['plan']) if rows['plan'] else None, phases=phases,
        commands=Series(rows['cmd_t'], np.array(rows['cmd']).reshape(-1, 2)), command_modes=modes,
        source='in-process', metadata={'strategy': strategy, 'drop_height': drop_height},
        link_masses=(leg.hip_mass, leg.thigh_mass, leg.shank_mass),
        contact_tangential=Series(t, rows['tangential']))
