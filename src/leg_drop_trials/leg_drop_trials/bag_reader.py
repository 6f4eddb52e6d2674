"""A trial bag (sim or real robot) -> ``TrialData`` for the analysis (rosbags reader, no rclpy).

Stamped messages are placed at their ``header.stamp``; headerless ones (phase, commands) at their
receive time (the bag's log time). Ground-truth topics (/sim/...) are optional. The leg's masses and
lengths come from the bag's trial metadata when drop_trial wrote it, else from the installed
config/leg.yaml plus any ``--params-file`` given to trial_report.

A bag is verified before it is read (``bag_check``): a whole bag is read with rosbags; a damaged one
(its MCAP cut) with the mcap stream reader up to the cut, and the trial is flagged ``truncated`` with
how much it lost. A bag trial_bag_recover rebuilt is flagged ``recovered`` with what its metadata says
was lost. ``BagError``: nothing readable (no folder, no MCAP, no record), naming what is missing.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from leg_common.config import load_config
from leg_common.interfaces import (BRIDGE_STATE, CONTACT_WRENCH, DIAGNOSTICS, EFFORT_COMMANDS, FOOT_FORCE,
                                   HIP_ODOMETRY, IMU, JOINT_STATES, PHASE, PLAN, VELOCITY_COMMANDS)
from leg_common.leg_config import LEG_PARAMS

from .analysis import Series, TrialData
from .bag_check import METADATA, YAML_LOADER, check_bag, read_readable
from .trial_checks import free_run_after_release
from .naming import parse_trial_name
from .trial_metadata import decode_custom_data

# The bag's topics are the contract's absolute names (the interface table).
VELOCITY_TOPIC = VELOCITY_COMMANDS.name
EFFORT_TOPIC = EFFORT_COMMANDS.name
# What read_trial_bag uses; the rest (/clock, the load cell's voltage, the metadata message: a third of
# a trial's messages) is not deserialised.
USED_TOPICS = frozenset(t.name for t in (CONTACT_WRENCH, FOOT_FORCE, JOINT_STATES, IMU, HIP_ODOMETRY, PLAN,
                                         PHASE, BRIDGE_STATE, DIAGNOSTICS, VELOCITY_COMMANDS,
                                         EFFORT_COMMANDS))


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class BagError(ValueError):
    """A bag with nothing the analysis can read; the message says what is missing."""


def bag_custom_data(path: Path) -> dict:
    try:
        with open(path / METADATA, encoding='utf-8') as stream:
            document = yaml.load(stream, Loader=YAML_LOADER) or {}
    except (OSError, yaml.YAMLError):
        document = {}
    custom = ((document.get('rosbag2_bagfile_information') or {}).get('custom_data') or {}
              if isinstance(document, dict) else {})
    if not custom and (path / 'recording.json').is_file():
        # A bag whose recorder never closed it: the trial data it checkpointed.
        import json
        try:
            custom = json.loads((path / 'recording.json').read_text('utf-8')).get('custom_data') or {}
        except ValueError:
            custom = {}
    return custom


def _whole_bag_messages(path: Path):
    with Reader(path) as reader:
        for connection, log_time, raw in reader.messages():
            yield connection.topic, connection.msgtype, log_time, raw


def _readable_messages(path: Path, files: list[Path]):
    rows = []
    for file in files:
        schemas, channels, messages, _ = read_readable(file)
        for message in messages:
            channel = channels.get(message.channel_id)
            schema = schemas.get(channel.schema_id) if channel is not None else None
            if schema is not None:
                rows.append((channel.topic, schema.name, message.log_time, message.data))
    rows.sort(key=lambda r: r[2])
    return rows


def bag_messages(path: str | os.PathLike, messages: list | None = None) -> tuple[list | object, list[str], list[str]]:
    """(messages as (topic, msgtype, log_time_ns, raw), flags, warnings) after verifying the bag.
    ``messages``: the bag's messages in log-time order as its writer just wrote them (a complete bag:
    ``merge_part_bags`` counted them), taken instead of reading the bag again."""
    path = Path(path)
    custom = bag_custom_data(path) if path.is_dir() else {}
    flags, warnings = [], []
    if custom.get('recovery.note'):
        flags.append('recovered')
        text = f"bag {custom['recovery.note']}"
        if custom.get('recovery.lost_messages'):
            text += f"; {custom['recovery.lost_messages']} of {custom.get('recovery.expected_messages')} messages lost"
        if custom.get('recovery.expected_end_ns') and custom.get('recovery.last_message_ns'):
            end, last = int(custom['recovery.expected_end_ns']), int(custom['recovery.last_message_ns'])
            if end > last:
                text += f'; lost span {(end - last) * 1e-9:.3f} s (last message to the recorded end)'
        warnings.append(text)
    if messages is not None:
        return messages, flags, warnings
    check = check_bag(path)
    if check.complete:
        return _whole_bag_messages(path), flags, warnings
    if not path.exists():
        raise BagError(f'{path}: no such bag folder')
    files = sorted(p for p in path.glob('*.mcap') if not p.name.endswith('.crashed.mcap'))
    if not files:
        raise BagError(f'{path}: not a bag: {"; ".join(check.problems)}')
    rows = _readable_messages(path, files)
    if not rows:
        raise BagError(f'{path}: no message can be read ({"; ".join(check.problems)}); '
                       f'try trial_bag_recover {path}')
    flags.append('truncated')
    warnings.append(f'BAG DAMAGED, analysed what could be read: {check.describe()}')
    return rows, flags, warnings


def leg_values(metadata: dict, params_files=()) -> dict:
    params = (metadata.get('parameters') or {}).get('leg')
    if params and not params_files:
        return params
    values = load_config(LEG_PARAMS, 'trial_recorder', ('leg.yaml',), params_files)
    return values


def read_trial_bag(path: str | os.PathLike, params_files=(), messages: list | None = None) -> TrialData:
    """``messages``: see ``bag_messages``."""
    path = Path(path)
    store = get_typestore(Stores.ROS2_JAZZY)
    messages, flags, warnings = bag_messages(path, messages)
    info = decode_custom_data(bag_custom_data(path))
    leg = leg_values(info, params_files)
    names = list(leg.get('joints.names', ['hip_joint', 'knee_joint']))
    series: dict[str, list] = {}
    phases, command_rows, command_modes = [], [], []
    bridge_states, bridge_physics = [], []
    for topic, msgtype, log_time, raw in messages:
        if topic not in USED_TOPICS:
            continue
        try:
            msg = store.deserialize_cdr(raw, msgtype)
        except Exception:  # noqa: BLE001 - a type this reader does not know: not needed here
            continue
        t_log = log_time * 1e-9
        if topic in (CONTACT_WRENCH.name, FOOT_FORCE.name):
            series.setdefault(topic, []).append((_stamp(msg.header), msg.wrench.force.z))
            if topic == CONTACT_WRENCH.name:
                series.setdefault('tangential', []).append((_stamp(msg.header), msg.wrench.force.x))
        elif topic == JOINT_STATES.name:
            try:
                index = [list(msg.name).index(n) for n in names]
            except ValueError:
                continue
            row = []
            for field in ('position', 'velocity', 'effort'):
                values = np.asarray(getattr(msg, field), float)
                row.append(values[index] if len(values) == len(msg.name) else np.full(2, np.nan))
            series.setdefault(topic, []).append((_stamp(msg.header), row))
        elif topic == IMU.name:
            series.setdefault(topic, []).append((_stamp(msg.header), msg.linear_acceleration.z))
        elif topic == HIP_ODOMETRY.name:
            series.setdefault(topic, []).append(
                (_stamp(msg.header), (msg.pose.pose.position.z, msg.twist.twist.linear.z)))
        elif topic == PLAN.name:
            series.setdefault(topic, []).append((_stamp(msg.header), msg.twist.linear.z))
        elif topic == PHASE.name:
            phases.append((t_log, msg.data))
        elif topic == BRIDGE_STATE.name:
            bridge_states.append((_stamp(msg.header), msg.source, msg.time_ref.sec + msg.time_ref.nanosec * 1e-9))
        elif topic == DIAGNOSTICS.name:
            for status in msg.status:
                if status.name.startswith('leg_sim_bridge') and status.name.endswith('physics'):
                    values = {kv.key: kv.value for kv in status.values}
                    try:
                        entries = int(float(values['free_run_entries']))
                    except (KeyError, ValueError):
                        entries = None
                    bridge_physics.append((t_log, values.get('state'), entries))
        elif topic in (VELOCITY_TOPIC, EFFORT_TOPIC):
            values = np.asarray(msg.data, float)
            if len(values) == 2:
                command_rows.append((t_log, values))
                command_modes.append('velocity' if topic == VELOCITY_TOPIC else 'effort')

    def make(topic, column=None):
        rows = series.get(topic)
        if not rows:
            return None
        t = [r[0] for r in rows]
        v = [r[1] if column is None else r[1][column] for r in rows]
        return Series(np.array(t), np.array(v, float))

    free_run = free_run_after_release(bridge_states, bridge_physics, sorted(phases, key=lambda p: p[0]))
    if free_run:
        flags.append('free-running')
        warnings.append(f'NOT A LOCKSTEP TRIAL: {free_run}')
    if info.get('clock_ticks_lost'):
        warnings.append(f"the recorder lost {info['clock_ticks_lost']} /clock ticks (longest gap "
                        f"{info.get('clock_max_gap_ms', float('nan')):g} ms): the phase and the commands it "
                        'recorded in a gap are placed by interpolation (clock_map)')
    name_info = parse_trial_name(path.name)
    strategy = info.get('strategy') or name_info.get('strategy') or 'unknown'
    height = info.get('drop_height') if info.get('drop_height') is not None else name_info.get('drop_height')
    order = np.argsort([r[0] for r in command_rows], kind='stable')
    commands = Series(np.array([command_rows[i][0] for i in order]),
                      np.array([command_rows[i][1] for i in order])) if command_rows else None
    odometry = series.get(HIP_ODOMETRY.name)
    data = TrialData(
        strategy=strategy, drop_height=height,
        mass=leg['leg.hip_mass'] + leg['leg.thigh_mass'] + leg['leg.shank_mass'],
        gravity=leg['leg.gravity'], thigh_length=leg['leg.thigh_length'],
        shank_length=leg['leg.shank_length'],
        contact_force=make(CONTACT_WRENCH.name), axial_force=make(FOOT_FORCE.name),
        joint_position=make(JOINT_STATES.name, 0), joint_velocity=make(JOINT_STATES.name, 1),
        joint_effort=make(JOINT_STATES.name, 2), imu_acceleration_z=make(IMU.name),
        hip_height=Series([r[0] for r in odometry], [r[1][0] for r in odometry]) if odometry else None,
        hip_velocity=Series([r[0] for r in odometry], [r[1][1] for r in odometry]) if odometry else None,
        plan=make(PLAN.name), phases=sorted(phases, key=lambda p: p[0]),
        commands=commands, command_modes=[command_modes[i] for i in order],
        source=str(path), metadata=info,
        link_masses=(leg['leg.hip_mass'], leg['leg.thigh_mass'], leg['leg.shank_mass']),
        contact_tangential=make('tangential'), flags=flags, warnings=warnings)
    return data
