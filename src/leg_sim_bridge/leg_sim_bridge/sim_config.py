"""The rig's configuration (config/sim.yaml + the shared calibration/ADC of force_sensor.yaml)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from leg_common.actuator import actuator_specs_from_params
from leg_common.config import load_config
from leg_common.leg_config import LEG_PARAMS, LegConfig
from leg_common.param_spec import ParameterValidationError

from .parameters import CONFIG_FILES, NODE_NAME, SIM_PARAMS
from .terrain import terrain_contact


@dataclass(frozen=True)
class SimConfig:
    time_step: float
    substeps: int
    solver_iterations: int
    drop_height: float
    hip_block_size: tuple[float, float, float]
    thigh_width: float
    shank_width: float
    foot_radius: float
    joint_damping: float
    contact_model: str
    contact_stiffness: float
    hunt_crossley_damping: float
    tangential_stiffness: float
    tangential_damping: float
    contact_damping: float
    lateral_friction: float
    restitution: float
    max_torque: np.ndarray
    seed: int
    load_cell_noise: float
    accel_noise: float
    gyro_noise: float
    calibration_gain: float
    calibration_offset: float
    adc_min_voltage: float
    adc_max_voltage: float
    adc_bits: int
    terrain: str = ''
    actuator_model: str = 'ideal'
    actuators: tuple = ()                 # (ActuatorSpec hip, ActuatorSpec knee)
    bus_delay: float = 0.0
    delay_steps: tuple[int, ...] = (0,)
    delay_weights: tuple[float, ...] = ()
    delay_seed: int = 0

    @classmethod
    def from_params(cls, p: dict) -> 'SimConfig':
        """From validated parameters (``resolve(SIM_PARAMS, ...)``)."""
        if p['adc.min_voltage'] >= p['adc.max_voltage']:
            raise ParameterValidationError(
                f"parameter 'adc.min_voltage' = {p['adc.min_voltage']!r} must be below "
                f"'adc.max_voltage' = {p['adc.max_voltage']!r}")
        contact = {k: p[k] for k in ('contact.stiffness', 'contact.hunt_crossley_damping',
                                     'contact.lateral_friction')}
        if p['contact.terrain']:
            # A named ground replaces the pad's values: the controller is not told (its own assumption
            # stays in buffer_controller.yaml).
            contact.update(terrain_contact(p['contact.terrain']).as_overrides())
        if len(p['delay.weights']) != len(p['delay.steps']) or not sum(p['delay.weights']) > 0.0:
            raise ParameterValidationError(
                f"parameter 'delay.weights' = {p['delay.weights']!r} needs {len(p['delay.steps'])} "
                f"values (one per 'delay.steps' value) with a positive sum")
        try:
            actuators = actuator_specs_from_params(p)
        except ValueError as error:
            raise ParameterValidationError(str(error)) from None
        return cls(
            time_step=p['physics.time_step'], substeps=p['physics.substeps'],
            solver_iterations=p['physics.solver_iterations'], drop_height=p['drop.height'],
            hip_block_size=tuple(p['model.hip_block_size']), thigh_width=p['model.thigh_width'],
            shank_width=p['model.shank_width'], foot_radius=p['model.foot_radius'],
            joint_damping=p['model.joint_damping'],
            contact_model=p['contact.model'], contact_stiffness=contact['contact.stiffness'],
            hunt_crossley_damping=contact['contact.hunt_crossley_damping'],
            tangential_stiffness=p['contact.tangential_stiffness'],
            tangential_damping=p['contact.tangential_damping'], contact_damping=p['contact.damping'],
            lateral_friction=contact['contact.lateral_friction'], restitution=p['contact.restitution'],
            max_torque=np.array(p['motors.max_torque'], float), seed=p['sensors.seed'],
            load_cell_noise=p['sensors.load_cell.noise_stddev'],
            accel_noise=p['sensors.imu.accel_noise_stddev'],
            gyro_noise=p['sensors.imu.gyro_noise_stddev'],
            calibration_gain=p['calibration.gain'], calibration_offset=p['calibration.offset'],
            adc_min_voltage=p['adc.min_voltage'], adc_max_voltage=p['adc.max_voltage'],
            adc_bits=p['adc.bits'], terrain=p['contact.terrain'],
            actuator_model=p['actuator.model'], actuators=actuators, bus_delay=p['actuator.bus_delay'],
            delay_steps=tuple(p['delay.steps']), delay_weights=tuple(p['delay.weights']),
            delay_seed=p['delay.seed'])


def load_rig_config(override_files: Sequence[str | os.PathLike] = (),
                    overrides: dict | None = None) -> tuple[LegConfig, SimConfig]:
    """LegConfig and SimConfig as the leg_sim_bridge node sees them (installed config + overrides)."""
    leg = LegConfig.from_params(load_config(LEG_PARAMS, NODE_NAME, CONFIG_FILES, override_files,
                                            overrides))
    sim = SimConfig.from_params(load_config(SIM_PARAMS, NODE_NAME, CONFIG_FILES, override_files,
                                            overrides))
    return leg, sim
