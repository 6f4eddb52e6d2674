"""Offscreen pictures of a drop trial (PyBullet's TinyRenderer: headless, no display needed).

``render_strip(rig, path, ...)`` drops the rig, steps it with ``controller(sample) -> (mode,
command)`` (default: joints held, the no-buffer landing) and saves a PNG strip of ``frames``
snapshots over ``duration`` seconds, each titled with its time and the contact force.
CLI: ``leg_sim_render -o landing.png [--frames 8] [--duration 0.35] [--knee-velocity 3]``; a value out of
range is a usage error (exit 2), SIGINT/SIGTERM stop it (exit 130/143) with no picture half written.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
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
                 size: int = 240, check_stop: Callable[[], None] = lambda: None) -> list[RigSample]:
    """Drop, step, save the strip; returns the samples of the frames. ``check_stop`` is called before
    every step and before the picture is written; it raises to stop (nothing is written then)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    sample = rig.drop(drop_height)
    start = sample.time
    steps = int(round(duration / rig.time_step))
    at = set(np.linspace(0, steps, frames).round().astype(int).tolist())
    images, shown = [], []
    for k in range(steps + 1):
        check_stop()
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
    # A temporary file renamed over ``path``: a stopped run or a full disk leaves no half picture.
    tmp = f'{os.fspath(path)}.tmp'
    try:
        check_stop()
        figure.savefig(tmp, dpi=100, format='png')
        os.replace(tmp, path)
    finally:
        plt.close(figure)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return shown


FRAMES = (1, 64)
DURATION = (0.001, 10.0)       # [s] of sim time after the release: 10,000 steps at most


def _number(low: float | None = None, high: float | None = None):
    """An argparse type: a finite number within [low, high] (a usage error otherwise)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
        if not math.isfinite(value) or (low is not None and value < low) or (high is not None and value > high):
            bounds = f'within [{low:g}, {high:g}]' if low is not None and high is not None else \
                f'>= {low:g}' if low is not None else 'finite'
            raise argparse.ArgumentTypeError(f'expected a number {bounds}, got {text!r}')
        return value
    return parse


def _frames(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a whole number, got {text!r}') from None
    if not FRAMES[0] <= value <= FRAMES[1]:
        raise argparse.ArgumentTypeError(f'expected {FRAMES[0]}..{FRAMES[1]} frames, got {value}')
    return value


class _Stopped(BaseException):
    """A BaseException, like KeyboardInterrupt: library code's ``except Exception`` must not eat it."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_stop_signals: list[int] = []


def _stop(signum, frame):
    # Only recorded here; the stop is raised at the next check between two steps. A handler that raised
    # at whatever bytecode it interrupted was swallowed when that was inside a library's
    # ``try/except Exception`` (matplotlib's font manager builds its cache that way on a first run), and the
    # render went on to exit 0.
    _stop_signals.append(signum)


def _check_stop() -> None:
    if _stop_signals:
        raise _Stopped(_stop_signals[0])


def main(argv: list[str] | None = None) -> None:
    from leg_common.param_spec import ParameterValidationError
    from leg_common.params_file import ParamsFileError

    parser = argparse.ArgumentParser(prog='leg_sim_render', description='PNG strip of a drop trial of the sim rig')
    parser.add_argument('-o', '--output', default='leg_sim_drop.png')
    parser.add_argument('--frames', type=_frames, default=8, help=f'{FRAMES[0]}..{FRAMES[1]} (default 8)')
    parser.add_argument('--duration', type=_number(*DURATION), default=0.35,
                        help=f'[s] after the release, {DURATION[0]:g}..{DURATION[1]:g} (default 0.35)')
    parser.add_argument('--drop-height', type=_number(), default=None,
                        help='[m] default: sim.yaml (drop.height, its range is checked)')
    parser.add_argument('--knee-velocity', type=_number(), default=0.0,
                        help='[rad/s] knee velocity from touchdown for --buffer-time (0: held; at most the '
                             "knee's joints.velocity_limit)")
    parser.add_argument('--buffer-time', type=_number(0.0, DURATION[1]), default=0.15, help='[s]')
    parser.add_argument('--params-file', action='append', default=[],
                        help='params file applied after the installed config (repeatable)')
    args = parser.parse_args(argv)
    output = os.path.abspath(args.output)
    if os.path.isdir(output) or not os.path.isdir(os.path.dirname(output)):
        parser.error(f'-o {args.output}: ' + ('is a directory' if os.path.isdir(output)
                                              else 'its folder does not exist'))
    # Explicit handlers: a process started in the background by a script inherits SIGINT ignored.
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    touchdown: list[float] = []

    def controller(sample: RigSample) -> tuple[str, np.ndarray]:
        if sample.in_contact and not touchdown:
            touchdown.append(sample.time)
        if touchdown and sample.time - touchdown[0] < args.buffer_time:
            return 'velocity', np.array([0.0, args.knee_velocity])
        return 'velocity', np.zeros(2)

    overrides = {} if args.drop_height is None else {'drop.height': args.drop_height}
    try:
        # The drop height through the rig's spec: a height outside drop.height's range is refused
        # (1e9 m put the leg where the renderer's rasteriser never finished).
        rig = DropRig.from_config(args.params_file, overrides)
    except (ParameterValidationError, ParamsFileError) as error:
        parser.exit(2, f'leg_sim_render: {error}\n')
    try:
        with rig:
            _check_stop()
            limit = float(rig.leg.velocity_limit[1])
            if abs(args.knee_velocity) > limit:
                parser.exit(2, f'leg_sim_render: --knee-velocity {args.knee_velocity:g} is beyond the knee\'s '
                               f'joints.velocity_limit {limit:g} rad/s\n')
            print(f'rendering {args.frames} frames of {args.duration:g} s', flush=True)
            render_strip(rig, output, args.frames, args.duration, controller, check_stop=_check_stop)
    except _Stopped as stop:
        print(f'leg_sim_render: stopped by {stop}, nothing written', file=sys.stderr, flush=True)
        sys.exit(128 + stop.signum)
    except OSError as error:
        parser.exit(2, f'leg_sim_render: cannot write {args.output}: {error.strerror or error}\n')
    print(args.output)
