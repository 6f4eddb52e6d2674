"""Offscreen pictures of a drop trial (PyBullet's TinyRenderer: headless, no display needed).

``render_strip(rig, path, ...)`` drops the rig, steps it with ``controller(sample) -> (mode,
command)`` (default: joints held, the no-buffer landing) and saves a PNG strip of ``frames``
snapshots over ``duration`` seconds, each titled with its time and the contact force.
CLI: ``leg_sim_render -o landing.png [--frames 8] [--duration 0.35] [--knee-velocity 3]``.
"""
from __future__ import annotations

import argparse
import os
from typing import Callable

import numpy as np

from .quiet_bullet import pybullet
from .rig import DropRig, RigSample

Controller = Callable[[RigSample], tuple[str, np.ndarray]]


def hold(sample: RigSample) -> tuple[str, np.ndarray]:
    return 'velocity', np.zeros(2)


def snapshot(rig: DropRig, width: int = 320, height: int = 320) -> np.ndarray:
    """RGB image (height, width, 3) of the rig, seen across its plane of motion."""
    c = rig.client
    view = c.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=[0.0, 0.0, 0.30],
                                               distance=1.3, yaw=0.0, pitch=0.0, roll=0.0,
                                               upAxisIndex=2)
    projection = c.computeProjectionMatrixFOV(fov=40.0, aspect=width / height, nearVal=0.05,
                                              farVal=10.0)
    _, _, rgba, _, _ = c.getCameraImage(width, height, view, projection,
                                        renderer=pybullet.ER_TINY_RENDERER)
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]


def render_strip(rig: DropRig, path: str | os.PathLike, frames: int = 8, duration: float = 0.35,
                 controller: Controller = hold, drop_height: float | None = None,
                 size: int = 240) -> list[RigSample]:
    """Drop, step, save the strip; returns the samples of the frames."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    sample = rig.drop(drop_height)
    start = sample.time
    steps = int(round(duration / rig.time_step))
    at = set(np.linspace(0, steps, frames).round().astype(int).tolist())
    images, shown = [], []
    for k in range(steps + 1):
        if k in at:
            images.append(snapshot(rig, size, size))
            shown.append(sample)
        if k < steps:
            sample = rig.step(*controller(sample))
    figure, axes = plt.subplots(1, len(images), figsize=(2.0 * len(images), 2.4))
    for axis, image, s in zip(np.atleast_1d(axes), images, shown):
        axis.imshow(image)
        axis.set_axis_off()
        axis.set_title(f't = {s.time - start:.3f} s\nF = {s.contact_force_world[2]:.0f} N',
                       fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return shown


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description='PNG strip of a drop trial of the sim rig')
    parser.add_argument('-o', '--output', default='leg_sim_drop.png')
    parser.add_argument('--frames', type=int, default=8)
    parser.add_argument('--duration', type=float, default=0.35, help='[s] after the release')
    parser.add_argument('--drop-height', type=float, default=None, help='[m] default: sim.yaml')
    parser.add_argument('--knee-velocity', type=float, default=0.0,
                        help='[rad/s] knee velocity from touchdown for --buffer-time (0: held)')
    parser.add_argument('--buffer-time', type=float, default=0.15, help='[s]')
    parser.add_argument('--params-file', action='append', default=[],
                        help='params file applied after the installed config (repeatable)')
    args = parser.parse_args(argv)
    touchdown: list[float] = []

    def controller(sample: RigSample) -> tuple[str, np.ndarray]:
        if sample.in_contact and not touchdown:
            touchdown.append(sample.time)
        if touchdown and sample.time - touchdown[0] < args.buffer_time:
            return 'velocity', np.array([0.0, args.knee_velocity])
        return 'velocity', np.zeros(2)

    with DropRig.from_config(args.params_file) as rig:
        render_strip(rig, args.output, args.frames, args.duration, controller, args.drop_height)
    print(args.output)
