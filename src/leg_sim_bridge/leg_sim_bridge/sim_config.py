"""The rig's configuration (config/sim.yaml + the shared calibration/ADC of force_sensor.yaml).

``SimConfig`` is the flat, frozen view the rig takes; its attribute names are the ``field`` names of
``parameters.SIM_PARAMS`` (``sim_config`` fills it; the spec checks every value and rule first).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from leg_common.config import load_config
from leg_common.leg_config import LEG_PARAMS, LegConfig, leg_config

from .parameters import CONFIG_FILES, NODE_NAME, SIM_PARAMS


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


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    """The rig's configuration from resolved values (extra keys ignored)."""
    return SIM_PARAMS.view(SIM_PARAMS.resolve(values), SimConfig)


def load_rig_config(override_files: Sequence[str | os.PathLike] = (),
                    overrides: dict | None = None) -> tuple[LegConfig, SimConfig]:
    """LegConfig and SimConfig as the leg_sim_bridge node sees them (installed config + overrides)."""
    values = load_config(LEG_PARAMS + SIM_PARAMS, NODE_NAME, CONFIG_FILES, override_files, overrides)
    return leg_config(values), sim_config(values)
