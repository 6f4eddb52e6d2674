"""The robot_description (URDF with the named frames) and the leg's frames, from the rig's config."""
from __future__ import annotations

from leg_sim_bridge.sim_config import load_rig_config
from leg_sim_bridge.urdf import build_urdf

from .frames import LegFrames


def robot_description(rig_params_file: str = '') -> tuple[str, LegFrames]:
    """(URDF text, LegFrames) for the installed config/leg.yaml + sim.yaml and a rig params file."""
    leg, sim = load_rig_config([rig_params_file] if rig_params_file else [])
    return build_urdf(leg, sim, frames=True), LegFrames.from_config(leg, sim)
