"""can_motor_emulator: the configured motors on a real python-can bus, for tests and bench bring-up.

No rclpy. Reads the same params files as the driver (its ``can_motor_driver`` section: bus and motors,
and the ``can_motor_emulator`` section: the motor model)::

    can_motor_emulator [--params-file my.yaml ...] [-p bus.channel=239.74.163.2 ...]
                       [--silent knee_joint] [--unknown-id hip_joint] [--error-frames 0.5] [--bus-off-frames 2]

Fault commands can also be typed on stdin, one per line: ``silent JOINT|all``, ``resume JOINT|all``,
``unknown-id JOINT|all``, ``known-id JOINT|all``, ``fault JOINT [CODE]``, ``fault-once JOINT [CODE]``,
``clear JOINT``, ``nan JOINT``, ``error-frame``, ``bus-off [SECONDS]`` (the bus stays down that long:
nothing is received or sent), ``extended-frame JOINT [POSITION]``, ``status``, ``events``.
Prints ``can_motor_emulator ready`` once the bus is open; SIGINT/SIGTERM end it with exit code 0.
ROS arguments (``--ros-args -p name:=value --params-file F ...``, as launch_ros appends them) are
accepted: parameters and params files are used, everything else (remaps, log levels) is ignored.
"""
from __future__ import annotations

import argparse
import math
import os
import queue
import signal
import stat
import sys
import threading
import time

import yaml

from leg_common.errors import with_cause
from leg_common.leg_config import LEG_PARAMS
from leg_common.node_main import EXIT_BAD_PARAMETER
from leg_common.param_spec import ParameterValidationError
from leg_common.params_file import ParamsFileError
from leg_common.ros_arguments import split_ros_args

from .bus import isolation_problem, open_bus, to_frame, to_message
from .emulator_core import EmulatorCore
from .parameters import ACTUATOR_SET, BUS_PARAMS, EMULATOR_PARAMS, MOTOR_PARAMS, load_driver, load_emulator


def _non_negative(text: str) -> float:
    """An argparse type: a finite number >= 0 (a usage error otherwise, never a traceback)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'expected a finite number >= 0, got {text!r}')
    return value


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='can_motor_emulator', description=__doc__.split('\n')[0])
    try:
        ros = split_ros_args(argv)
    except ParamsFileError as error:
        parser.error(str(error))
    parser.add_argument('--params-file', action='append', default=[], help='params file (like the driver)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME=VALUE',
                        help='override one parameter (YAML value), e.g. -p bus.channel=239.74.163.2')
    parser.add_argument('--silent', action='append', default=[], metavar='JOINT', help='never reply')
    parser.add_argument('--unknown-id', action='append', default=[], metavar='JOINT',
                        help='reply with a motor id nobody configured')
    parser.add_argument('--fault', action='append', default=[], metavar='JOINT',
                        help='report a fault (over current) in every reply until cleared')
    parser.add_argument('--error-frames', type=_non_negative, default=0.0, metavar='PERIOD',
                        help='send a controller error frame every PERIOD seconds (0: never)')
    parser.add_argument('--bus-off-frames', type=_non_negative, default=0.0, metavar='PERIOD',
                        help='send a bus-off error frame every PERIOD seconds (0: never)')
    parser.add_argument('--control', metavar='PATH', help='read fault commands from this file or FIFO too '
                        '(one per line, like stdin; a FIFO is reopened when its writer closes)')
    parser.add_argument('--duration', type=_non_negative, default=0.0,
                        help='stop after this many seconds (0: never)')
    args = parser.parse_args(ros.own)     # bad arguments: usage and exit code 2, no traceback
    if args.control is not None and not (os.path.isfile(args.control)
                                         or os.path.exists(args.control) and stat.S_ISFIFO(
                                             os.stat(args.control).st_mode)):
        parser.error(f'--control {args.control}: no such file or FIFO')
    args.params_file += ros.params_files
    args.param += [f'{name}={value}' for name, value in ros.parameters]
    return args


def load(args: argparse.Namespace) -> tuple:
    overrides = {}
    for item in args.param:
        name, sep, value = item.replace(':=', '=', 1).partition('=')
        if not sep or not name.strip():
            raise ParameterValidationError(f"-p {item!r}: expected NAME=VALUE")
        try:
            overrides[name] = yaml.safe_load(value)
        except yaml.YAMLError as error:
            raise ParameterValidationError(f"-p {item!r}: the value is not YAML ({error})".replace('\n', ' ')) \
                from None
    driver_specs = LEG_PARAMS + BUS_PARAMS + MOTOR_PARAMS + ACTUATOR_SET
    driver_names = {s.name for s in driver_specs}
    unknown = set(overrides) - driver_names - {s.name for s in EMULATOR_PARAMS}
    if unknown:
        raise ParameterValidationError(f"unknown parameter(s) {', '.join(sorted(unknown))}")
    _, bus, specs = load_driver(args.params_file, {k: v for k, v in overrides.items() if k in driver_names},
                                driver_specs)
    emulator = load_emulator(args.params_file, {k: v for k, v in overrides.items() if k not in driver_names})
    return bus, specs, emulator


def _stdin_reader(commands: queue.Queue) -> None:
    for line in sys.stdin:
        commands.put(line.strip())


def _control_reader(path: str, commands: queue.Queue) -> None:
    while True:
        try:
            with open(path, encoding='utf-8') as stream:
                for line in stream:
                    commands.put(line.strip())
        except OSError as error:
            print(f'[can_motor_emulator] control {path}: {error}', file=sys.stderr, flush=True)
            return
        if not stat.S_ISFIFO(os.stat(path).st_mode):
            return


TICK = 0.005   # [s] firmware-timeout checks and the loop's longest sleep


def arrival(message) -> float:
    """The frame's receive time (python-can: kernel wall-clock stamp) on the monotonic clock."""
    if not message.timestamp:
        return time.monotonic()
    return time.monotonic() - max(0.0, time.time() - message.timestamp)


class _Stop(BaseException):
    """A BaseException (like KeyboardInterrupt): an ``except Exception`` in python-can or our own code must
    not swallow the stop (leg_sim_render lost SIGINT that way inside matplotlib)."""


def _raise_stop(signum, frame):
    raise _Stop()


def run(argv: list[str]) -> int:
    args = parse_args(argv)
    try:
        bus_cfg, specs, emu_cfg = load(args)
    except (ParameterValidationError, ParamsFileError) as error:
        print(f'[can_motor_emulator] refusing to start: {error}', file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    problem = isolation_problem(bus_cfg)
    if problem:
        print(f'[can_motor_emulator] warning: {problem}', file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, _raise_stop)
    core = EmulatorCore(specs, emu_cfg, start=time.monotonic())
    try:
        for joint in args.silent:
            core.control(f'silent {joint}')
        for joint in args.unknown_id:
            core.control(f'unknown-id {joint}')
        for joint in args.fault:
            core.control(f'fault {joint}')
    except (KeyError, ValueError) as error:
        print(f'[can_motor_emulator] refusing to start: {error}', file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    commands: queue.Queue = queue.Queue()
    threading.Thread(target=_stdin_reader, args=(commands,), daemon=True).start()
    if args.control:
        threading.Thread(target=_control_reader, args=(args.control, commands), daemon=True).start()
    bus = None
    try:
        try:
            bus = open_bus(bus_cfg)
        except Exception as error:   # python-can raises OSError, CanError, ValueError, ImportError...
            print(f'[can_motor_emulator] cannot open {bus_cfg.interface} {bus_cfg.channel}: {with_cause(error)}',
                  file=sys.stderr, flush=True)
            return 1
        joints = ', '.join(f'{s.joint}={s.protocol}#{s.motor_id}' for s in specs)
        print(f'can_motor_emulator ready on {bus_cfg.interface} {bus_cfg.channel}: {joints}', flush=True)
        start = time.monotonic()
        next_error = start + args.error_frames if args.error_frames > 0 else float('inf')
        next_bus_off = start + args.bus_off_frames if args.bus_off_frames > 0 else float('inf')
        next_tick = start
        down_until = 0.0     # after a bus-off: the bus carries nothing until then
        while True:
            now = time.monotonic()
            if args.duration and now - start > args.duration:
                break
            while not commands.empty():
                line = commands.get()
                words = line.split()
                if words and words[0] in ('error-frame', 'bus-off'):
                    try:
                        down = float(words[1]) if words[0] == 'bus-off' and len(words) > 1 else 0.0
                    except ValueError:
                        print(f'error: bus-off SECONDS, got {words[1]!r}', flush=True)
                        continue
                    bus.send(to_message(core.error_frame('bus-off' if words[0] == 'bus-off' else 'controller')))
                    down_until = max(down_until, time.monotonic() + down)
                    print(f'ok {line}', flush=True)
                elif words and words[0] == 'extended-frame':
                    try:
                        frame = core.extended_reply(words[1] if len(words) > 1 else core.motors[0].spec.joint,
                                                    float(words[2]) if len(words) > 2 else 10.0)
                    except (KeyError, ValueError) as error:
                        print(f'error: {error}', flush=True)
                        continue
                    bus.send(to_message(frame))
                    print(f'ok {line}: {frame.hex()} (29-bit)', flush=True)
                elif line:
                    try:
                        print(core.control(line), flush=True)
                    except (KeyError, ValueError) as error:
                        print(f'error: {error}', flush=True)
            if now >= next_error:
                bus.send(to_message(core.error_frame('controller')))
                next_error += args.error_frames
            if now >= next_bus_off:
                bus.send(to_message(core.error_frame('bus-off')))
                next_bus_off += args.bus_off_frames
            # Every frame that has arrived, each at its kernel receive time: a real motor acts on a frame
            # when it arrives, so a descheduled emulator must not let the model run on the old command
            # (nor its CAN timeout trip) for the time the frame waited in the socket.
            message = bus.recv(timeout=min(max(next_tick - time.monotonic(), 0.0), TICK))
            while message is not None:
                arrived = arrival(message)
                if not message.is_error_frame and arrived >= down_until:
                    for reply in core.handle(to_frame(message), arrived):
                        bus.send(to_message(reply))
                message = bus.recv(timeout=0.0)
            now = time.monotonic()
            if now >= next_tick:
                for frame in core.tick(now):
                    if now >= down_until:
                        bus.send(to_message(frame))
                next_tick = min(core.next_event(), now + TICK)
    except _Stop:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if bus is not None:
            bus.shutdown()
        print('can_motor_emulator stopped: ' + core.control('status'), flush=True)
        print(core.control('events'), flush=True)
    return 0


def main(argv: list[str] | None = None) -> None:
    sys.exit(run(sys.argv[1:] if argv is None else argv))
