"""``leg_view_bag``: a trial bag as one MCAP file Foxglove shows with the leg model moving.

A rosbag2 bag records the DDS topics; tf2_msgs has no Python package here, so no /tf was on the wire to
record. This writes ``<bag>.view.mcap``: every message of the bag unchanged (same log times, CDR,
``ros2msg`` schemas) plus /tf (from /joint_states and /sim/hip_odometry through ``frames``),
/tf_static and /robot_description (the URDF generator's, for the trial's recorded leg and rig
parameters when drop_trial stored them). Open it in Foxglove (or ``ros2 bag play`` it on a full
install) with a 3D panel: the same view as the live one.

    leg_view_bag trials/<run>/<bag> [-o out.mcap] [--params-file my_rig.yaml] [--tf-period 0.005]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from leg_drop_trials.bag_reader import bag_custom_data
from leg_drop_trials.cdr import stamp_ns
from leg_drop_trials.trial_metadata import decode_custom_data
from leg_sim_bridge.sim_config import load_rig_config
from leg_sim_bridge.urdf import build_urdf

from .frames import LegFrames, Throttle
from .ros2_types import (MESSAGE_ENCODING, SCHEMA_ENCODING, STRING, TF_MESSAGE, decode, schema_text,
                         string_cdr, tf_message_cdr)

JOINT_STATES, HIP_ODOMETRY = '/joint_states', '/sim/hip_odometry'


def rig_for(bag: Path, params_files=()):
    """(LegConfig, SimConfig) of the trial: its recorded parameters, else the installed config."""
    parameters = decode_custom_data(bag_custom_data(bag)).get('parameters') or {}
    overrides = {**(parameters.get('leg') or {}), **(parameters.get('sim') or {})}
    return load_rig_config(list(params_files), overrides or None)


def write_view(bag: str | os.PathLike, output: str | os.PathLike, params_files=(),
               tf_period: float = 0.005) -> dict[str, int]:
    """Write the view MCAP; returns the message count per topic written."""
    from mcap.writer import Writer
    from rosbags.rosbag2 import Reader

    bag = Path(bag)
    leg, sim = rig_for(bag, params_files)
    frames = LegFrames.from_config(leg, sim)
    throttle = Throttle(tf_period)
    counts: dict[str, int] = {}
    with Reader(bag) as reader, open(output, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='leg_view')
        schemas: dict[str, int] = {}

        def channel(topic: str, type_name: str) -> int:
            if type_name not in schemas:
                schemas[type_name] = writer.register_schema(
                    name=type_name, encoding=SCHEMA_ENCODING, data=schema_text(type_name).encode())
            return writer.register_channel(topic=topic, message_encoding=MESSAGE_ENCODING,
                                           schema_id=schemas[type_name])

        def write(channel_id: int, topic: str, log_time: int, data: bytes, publish_time: int) -> None:
            writer.add_message(channel_id=channel_id, log_time=log_time, data=data, publish_time=publish_time)
            counts[topic] = counts.get(topic, 0) + 1

        channels = {c.id: channel(c.topic, c.msgtype) for c in reader.connections}
        tf, tf_static = channel('/tf', TF_MESSAGE), channel('/tf_static', TF_MESSAGE)
        description = channel('/robot_description', STRING)
        start = reader.start_time
        write(tf_static, '/tf_static', start, tf_message_cdr(frames.static(), start), start)
        write(description, '/robot_description', start, string_cdr(build_urdf(leg, sim, frames=True)), start)
        odometry_height = None
        for connection, log_time, data in reader.messages():
            stamp = stamp_ns(data)
            write(channels[connection.id], connection.topic, log_time, bytes(data),
                  stamp if stamp is not None else log_time)
            if connection.topic == HIP_ODOMETRY:
                odometry_height = decode(data, connection.msgtype).pose.pose.position.z
            elif connection.topic == JOINT_STATES and stamp is not None and throttle.due(stamp):
                joints = decode(data, connection.msgtype)
                transforms = frames.moving(dict(zip(joints.name, joints.position)), odometry_height)
                if transforms is not None:
                    write(tf, '/tf', log_time, tf_message_cdr(transforms, stamp), stamp)
        writer.finish()
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='leg_view_bag', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='rosbag2 folder (a trial)')
    parser.add_argument('-o', '--output', help='MCAP file to write (default: <bag>.view.mcap)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='rig params file (when the bag has no recorded parameters)')
    parser.add_argument('--tf-period', type=float, default=0.005, help='message time between /tf [s]')
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    if not (bag / 'metadata.yaml').is_file():
        print(f'[leg_view_bag] {bag} is not a rosbag2 folder (no metadata.yaml); '
              'trial_bag_recover repairs an unfinished one', file=sys.stderr)
        return 2
    output = args.output or str(bag.with_name(bag.name + '.view.mcap'))
    counts = write_view(bag, output, args.params_file, args.tf_period)
    print(f'[leg_view_bag] {output}: {sum(counts.values())} messages, {counts.get("/tf", 0)} /tf',
          flush=True)
    return 0


def console_main() -> None:
    sys.exit(main())
