"""Recover a trial bag whose recorder was killed (SIGKILL, power loss): ``trial_bag_recover TRIAL_DIR``.

The recorder checkpoints (writes its pending MCAP chunk and ``recording.json``) every ``checkpoint_period``;
a killed recorder leaves an MCAP without summary and no metadata.yaml. This reads every complete record
the file holds (the independent ``mcap`` stream reader, stopping at the truncated tail), writes a complete
bag in its place (the damaged file is kept as ``<name>.crashed.mcap``) and says how much was lost.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from .bag import PROGRESS_FILE, TrialBag, typestore_with


@dataclass
class RecoveryResult:
    path: str
    recovered: int = 0
    per_topic: dict = field(default_factory=dict)
    received_at_last_checkpoint: int | None = None
    checkpoint_wall_time: float | None = None
    truncated: bool = False
    note: str = ''

    @property
    def known_lost(self) -> int | None:
        if self.received_at_last_checkpoint is None:
            return None
        return max(0, self.received_at_last_checkpoint - self.recovered)

    def summary(self) -> str:
        lines = [f'{self.path}: recovered {self.recovered} messages'
                 + (' (file was truncated)' if self.truncated else '')]
        for topic, count in sorted(self.per_topic.items()):
            lines.append(f'  {topic}: {count}')
        if self.received_at_last_checkpoint is not None:
            lines.append(f'  the recorder had {self.received_at_last_checkpoint} messages on disk at its last '
                         f'checkpoint; {self.known_lost} of them could not be read back')
            lines.append('  messages received after that checkpoint (at most one checkpoint period of '
                         'recording) are lost; their number is not known')
        else:
            lines.append('  no recording.json: the number of lost messages is not known')
        if self.note:
            lines.append('  ' + self.note)
        return '\n'.join(lines)


def read_damaged_mcap(path: str | os.PathLike):
    """(schemas, channels, messages, truncated) from whatever complete records the file holds."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    truncated = False
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=False, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except (McapError, EOFError, ValueError, OSError, struct.error):
            truncated = True
    return schemas, channels, messages, truncated


def recover(trial_dir: str | os.PathLike) -> RecoveryResult:
    trial = Path(trial_dir)
    if (trial / 'metadata.yaml').is_file():
        return RecoveryResult(str(trial), note='bag is complete (metadata.yaml present); nothing to do')
    progress = {}
    if (trial / PROGRESS_FILE).is_file():
        progress = json.loads((trial / PROGRESS_FILE).read_text('utf-8'))
    candidates = sorted(p for p in trial.glob('*.mcap') if not p.name.endswith('.crashed.mcap'))
    if not candidates:
        raise FileNotFoundError(f'{trial}: no .mcap file to recover')
    damaged = candidates[0]
    schemas, channels, messages, truncated = read_damaged_mcap(damaged)
    result = RecoveryResult(str(trial), truncated=truncated,
                            received_at_last_checkpoint=progress.get('messages_on_disk'),
                            checkpoint_wall_time=progress.get('checkpoint_wall_time'))
    custom = dict(progress.get('custom_data', {}))
    custom['recovery.note'] = 'recovered by trial_bag_recover after the recorder died'
    custom['recovery.truncated'] = str(truncated).lower()

    staging = trial.parent / f'.{trial.name}.recovering'
    if staging.exists():
        shutil.rmtree(staging)
    types = {schemas[c.schema_id].name for c in channels.values() if c.schema_id in schemas}
    store = typestore_with(types)
    with TrialBag(staging, custom, typestore=store) as bag:
        topic_of = {}
        for channel in channels.values():
            schema = schemas.get(channel.schema_id)
            if schema is None:
                continue
            bag.add_topic(channel.topic, schema.name)
            topic_of[channel.id] = channel.topic
        for message in sorted(messages, key=lambda m: m.log_time):
            topic = topic_of.get(message.channel_id)
            if topic is None:
                continue
            bag.write(topic, message.log_time, message.data, publish_time_ns=message.publish_time)
            result.per_topic[topic] = result.per_topic.get(topic, 0) + 1
    result.recovered = sum(result.per_topic.values())
    # Put the recovered bag in place of the damaged one; keep the damaged file for inspection.
    damaged.rename(trial / (damaged.stem + '.crashed.mcap'))
    new_mcap = staging / f'{staging.name}.mcap'
    final_mcap = trial / f'{trial.name}.mcap'
    new_mcap.rename(final_mcap)
    metadata = (staging / 'metadata.yaml').read_text('utf-8').replace(staging.name + '.mcap', final_mcap.name)
    (trial / 'metadata.yaml').write_text(metadata, 'utf-8')
    progress_out = json.loads((staging / PROGRESS_FILE).read_text('utf-8'))
    progress_out.update({'recovered': True, 'known_lost': result.known_lost, 'truncated': truncated})
    (trial / PROGRESS_FILE).write_text(json.dumps(progress_out, indent=1, sort_keys=True), 'utf-8')
    shutil.rmtree(staging)
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog='trial_bag_recover', description=__doc__.splitlines()[0])
    parser.add_argument('trial_dirs', nargs='+', help='trial bag folders (trials/<...>mm)')
    args = parser.parse_args(argv)
    status = 0
    for trial_dir in args.trial_dirs:
        try:
            print(recover(trial_dir).summary(), flush=True)
        except (OSError, KeyError, ValueError) as error:
            print(f'{trial_dir}: cannot recover: {error}', file=sys.stderr)
            status = 1
    sys.exit(status)
