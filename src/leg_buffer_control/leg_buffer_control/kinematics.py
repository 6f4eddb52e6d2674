"""The leg's kinematics and statics (Eq. 1-5) under the controller's name for them.

The model itself is ``leg_common.leg_model`` (one implementation shared with the sim and the analysis);
this module keeps the controller's import path: ``LegKinematics`` is ``LegModel``.
"""
from leg_common.leg_model import LegModel as LegKinematics
from leg_common.leg_model import SingularPoseError, UnreachableError

__all__ = ['LegKinematics', 'SingularPoseError', 'UnreachableError']
