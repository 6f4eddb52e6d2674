"""The leg description shared by every node and core (``config/leg.yaml``), without rclpy.

``LEG_PARAMS`` is the spec (values in leg.yaml); ``LegConfig`` the typed, frozen view the cores
take, filled from it by ``leg_config(values)``. The leg is structural: read-only at run time.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .param_spec import ParameterSet, ParamSpec, distinct, less_than, within

JOINT_COUNT = 2

LEG_PARAMS = ParameterSet((
    ParamSpec('leg.thigh_length', 'double', 'thigh length l1 (Table 1)', 0.05, 2.0, unit='m'),
    ParamSpec('leg.shank_length', 'double', 'shank length l2 (Table 1)', 0.05, 2.0, unit='m'),
    ParamSpec('leg.hip_mass', 'double', 'hip block mass (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.thigh_mass', 'double', 'thigh mass (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.shank_mass', 'double', 'shank mass with foot (Table 2)', 0.01, 500.0, unit='kg'),
    ParamSpec('leg.gravity', 'double', 'gravitational acceleration', 0.0, 30.0, unit='m/s^2'),
    ParamSpec('joints.names', 'string_array', 'actuated joints, in topic order', length=JOINT_COUNT,
              field='joint_names'),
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
), validators=(
    # Every joint list on every topic is indexed by name: a repeated name makes two joints one.
    distinct('joints.names', 'every joint list is indexed by these names'),
    less_than('joints.position_min', 'joints.position_max', 'for every joint'),
    within('joints.touchdown_position', 'joints.position_min', 'joints.position_max'),
))


@dataclass(frozen=True)
class LegConfig:
    """The leg as the cores see it; field names are the spec's ``field`` names (no defaults here)."""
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

    @property
    def total_mass(self) -> float:
        return self.hip_mass + self.thigh_mass + self.shank_mass

    @property
    def weight(self) -> float:
        """W = m g of the whole leg, the unit of the paper's '1.5505 g' figure."""
        return self.total_mass * self.gravity


def leg_config(values: Mapping[str, Any]) -> LegConfig:
    """The leg from resolved values (``load_config(LEG_PARAMS, ...)`` or a node's parameters)."""
    return LEG_PARAMS.view(LEG_PARAMS.resolve(values), LegConfig)
