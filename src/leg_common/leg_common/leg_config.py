"""The leg description shared by every node and core (``config/leg.yaml``), without rclpy."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .param_spec import ParamSpec

JOINT_COUNT = 2

LEG_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('leg.thigh_length', 'double', 'thigh length l1 (Table 1)', 0.05, 2.0, unit='m'),
    ParamSpec('leg.shank_length', 'double', 'shank length l2 (Table 1)', 0.05, 2.0, unit='m'),
    ParamSpec('leg.hip_mass', 'double', 'hip block mass (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.thigh_mass', 'double', 'thigh mass (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.shank_mass', 'double', 'shank mass with foot (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.gravity', 'double', 'gravitational acceleration', 0.0, 30.0, unit='m/s^2'),
    ParamSpec('joints.names', 'string_array', 'actuated joints, in topic order', length=JOINT_COUNT),
    ParamSpec('joints.touchdown_position', 'double_array', 'joint angles at touchdown (Eq. 1)',
              -3.2, 3.2, length=JOINT_COUNT, unit='rad'),
    ParamSpec('joints.position_min', 'double_array', 'lower joint limits', -3.2, 3.2,
              length=JOINT_COUNT, unit='rad'),
    ParamSpec('joints.position_max', 'double_array', 'upper joint limits', -3.2, 3.2,
              length=JOINT_COUNT, unit='rad'),
    ParamSpec('joints.velocity_limit', 'double_array', 'joint speed limits', 0.01, 1000.0,
              length=JOINT_COUNT, unit='rad/s'),
    ParamSpec('joints.effort_limit', 'double_array', 'joint torque limits', 0.01, 10000.0,
              length=JOINT_COUNT, unit='N m'),
)


@dataclass(frozen=True)
class LegConfig:
    thigh_length: float
    shank_length: float
    hip_mass: float
    thigh_mass: float
    shank_mass: float
    gravity: float
    joint_names: tuple[str, ...]
    touchdown_position: np.ndarray
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray

    @classmethod
    def from_params(cls, p: dict) -> 'LegConfig':
        """From validated parameters (``resolve(LEG_PARAMS, ...)``)."""
        config = cls(
            thigh_length=p['leg.thigh_length'], shank_length=p['leg.shank_length'],
            hip_mass=p['leg.hip_mass'], thigh_mass=p['leg.thigh_mass'],
            shank_mass=p['leg.shank_mass'], gravity=p['leg.gravity'],
            joint_names=tuple(p['joints.names']),
            touchdown_position=np.array(p['joints.touchdown_position'], float),
            position_min=np.array(p['joints.position_min'], float),
            position_max=np.array(p['joints.position_max'], float),
            velocity_limit=np.array(p['joints.velocity_limit'], float),
            effort_limit=np.array(p['joints.effort_limit'], float))
        from .param_spec import ParameterValidationError
        if np.any(config.position_min >= config.position_max):
            raise ParameterValidationError(
                "parameter 'joints.position_min' must be below 'joints.position_max' for every joint")
        if np.any(config.touchdown_position < config.position_min) or np.any(
                config.touchdown_position > config.position_max):
            raise ParameterValidationError(
                "parameter 'joints.touchdown_position' must lie within the joint limits")
        return config

    @property
    def total_mass(self) -> float:
        return self.hip_mass + self.thigh_mass + self.shank_mass

    @property
    def weight(self) -> float:
        """W = m g of the whole leg, the unit of the paper's '1.5505 g' figure."""
        return self.total_mass * self.gravity
