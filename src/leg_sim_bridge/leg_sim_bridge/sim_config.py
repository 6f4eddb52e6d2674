"""The rig's configuration (config/sim.yaml + the shared calibration/ADC of force_sensor.yaml).

``SimConfig`` is the flat, frozen view the rig takes; its attribute names are the ``field`` names of
``parameters.SIM_PARAMS`` (``sim_config`` fills it; the spec checks every value and rule first).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from leg_common.actuator import ActuatorSpec
from leg_common.config import load_config
from leg_common.leg_config import LEG_PARAMS, LegConfig, leg_config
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
    terrain: str                         # '' or the named ground whose values contact_* hold
    actuator_model: str                  # ideal | datasheet
    actuator_name: str                   # the datasheet actuator (config/actuator.yaml), per joint:
    gear_ratio: tuple
    peak_torque: tuple
    continuous_torque: tuple
    no_load_speed: tuple
    corner_speed: tuple
    rotor_inertia: tuple
    coulomb_friction: tuple
    viscous_friction: tuple
    velocity_kd: tuple
    velocity_kp: tuple
    bus_delay: float
    p_max: tuple                         # MIT frame ranges (the CAN driver's; carried, not used here)
    v_max: tuple
    t_max: tuple
    kp_max: tuple
    kd_max: tuple
    delay_steps: tuple
    delay_weights: tuple
    delay_seed: int

    @property
    def actuators(self) -> tuple[ActuatorSpec, ...]:
        """The datasheet actuator of each joint [hip, knee]."""
        return tuple(ActuatorSpec(
            name=self.actuator_name, gear_ratio=self.gear_ratio[i], peak_torque=self.peak_torque[i],
            continuous_torque=self.continuous_torque[i], no_load_speed=self.no_load_speed[i],
            corner_speed=self.corner_speed[i], rotor_inertia=self.rotor_inertia[i],
            coulomb_friction=self.coulomb_friction[i], viscous_friction=self.viscous_friction[i],
            velocity_kd=self.velocity_kd[i], velocity_kp=self.velocity_kp[i]) for i in range(len(self.gear_ratio)))


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    """The rig's configuration from resolved values (extra keys ignored)."""
    values = SIM_PARAMS.resolve(values)
    if values['contact.terrain']:
        # A named ground replaces the pad's values; the controller is not told (its own assumption
        # stays in buffer_controller.yaml).
        values = {**values, **terrain_contact(values['contact.terrain']).as_overrides()}
    if len(values['delay.weights']) != len(values['delay.steps']) or not sum(values['delay.weights']) > 0.0:
        raise ParameterValidationError(
            f"parameter 'delay.weights' = {values['delay.weights']!r} needs {len(values['delay.steps'])} "
            f"values (one per 'delay.steps' value) with a positive sum")
    config = SIM_PARAMS.view(values, SimConfig)
    try:
        config.actuators
    except ValueError as error:        # e.g. a corner speed above the no-load speed
        raise ParameterValidationError(f'actuator: {error}') from None
    return config


def load_rig_config(override_files: Sequence[str | os.PathLike] = (),
                    overrides: dict | None = None) -> tuple[LegConfig, SimConfig]:
    """LegConfig and SimConfig as the leg_sim_bridge node sees them (installed config + overrides)."""
    values = load_config(LEG_PARAMS + SIM_PARAMS, NODE_NAME, CONFIG_FILES, override_files, overrides)
    return leg_config(values), sim_config(values)
