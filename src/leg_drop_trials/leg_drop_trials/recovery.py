"""Recover a damaged trial bag: ``trial_bag_recover TRIAL_DIR``.

Two ways a bag gets damaged: its recorder was killed (SIGKILL, power loss: an MCAP without summary and
no metadata.yaml; the recorder checkpoints its pending chunk and ``recording.json`` every
``checkpoint_period``), or a closed bag's MCAP was cut afterwards (metadata.yaml present, the file
truncated). The bag is verified first (``bag_check``: end magic, summary, message counts against
metadata.yaml); only a bag that passes is left alone. Otherwise this reads every complete record the
file holds (the independent ``mcap`` stream reader, stopping at the cut), writes a complete bag in its
place (the damaged file is kept as ``<name>.crashed.mcap``, a damaged bag's metadata.yaml as
``metadata.damaged.yaml``) and says how much was lost: messages, and the time span from the last
message read to the end metadata.yaml had recorded. The recovered bag's metadata says all this
(``recovery.*`` custom data), so trial_report marks the trial.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .bag import PROGRESS_FILE, TrialBag, typestore_with
from .bag_check import METADATA, BagCheck, bag_metadata, check_bag, read_readable


@dataclass
class RecoveryResult:
    path: str
    recovered: int = 0
    per_topic: dict = field(default_factory=dict)
    received_at_last_checkpoint: int | None = None
    checkpoint_wall_time: float | None = None
    truncated: bool = False
    note: str = ''
    check: BagCheck | None = None      # what the verification found before recovering

    @property
    def expected_messages(self) -> int | None:
        return self.check.expected_messages if self.check is not None else None

    @property
    def known_lost(self) -> int | None:
        known = self.expected_messages if self.expected_messages is not None else self.received_at_last_checkpoint
        if known is None:
            return None
        return max(0, known - self.recovered)

    @property
    def lost_span(self) -> tuple[float, float] | None:
        return self.check.lost_span if self.check is not None else None

    def summary(self) -> str:
        lines = [f'{self.path}: recovered {self.recovered} messages'
                 + (' (file was truncated)' if self.truncated else '')]
        if self.check is not None and self.check.complete:
            return f'{self.path}: {self.note}'
        if self.check is not None and self.check.problems:
            lines.append('  damaged: ' + '; '.join(self.check.problems))
        for topic, count in sorted(self.per_topic.items()):
            lines.append(f'  {topic}: {count}')
        if self.expected_messages is not None:
            lines.append(f'  {METADATA} had recorded {self.expected_messages} messages; {self.known_lost} of '
                         'them could not be read back')
            span = self.lost_span
            if span is not None:
                lines.append(f'  lost span: {span[1] - span[0]:.3f} s, from the last message read to the '
                             f'recorded end of the bag')
        elif self.received_at_last_checkpoint is not None:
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
    return read_readable(path)


def recover(trial_dir: str | os.PathLike) -> RecoveryResult:
    trial = Path(trial_dir)
    if not trial.is_dir():
        raise FileNotFoundError(f'{trial}: no such bag folder')
    check = check_bag(trial)
    if check.complete:
        return RecoveryResult(str(trial), check=check, note=f'bag is {check.describe()}; nothing to do')
    progress = {}
    if (trial / PROGRESS_FILE).is_file():
        progress = json.loads((trial / PROGRESS_FILE).read_text('utf-8'))
    try:
        closed = bag_metadata(trial)           # the bag had been closed: its file was damaged later
    except ValueError:
        closed = {}
    listed = [trial / str(p) for p in (closed.get('relative_file_paths') or ()) if (trial / str(p)).is_file()]
    candidates = listed or sorted(p for p in trial.glob('*.mcap') if not p.name.endswith('.crashed.mcap'))
    if not candidates:
        raise FileNotFoundError(f'{trial}: no .mcap file to recover')
    damaged = candidates[0]
    schemas, channels, messages, truncated = read_damaged_mcap(damaged)
    result = RecoveryResult(str(trial), truncated=truncated, check=check,
                            received_at_last_checkpoint=progress.get('messages_on_disk'),
                            checkpoint_wall_time=progress.get('checkpoint_wall_time'))
    custom = dict(progress.get('custom_data', {}))
    custom.update(closed.get('custom_data') or {})
    custom['recovery.note'] = ('recovered by trial_bag_recover: ' + '; '.join(check.problems))
    custom['recovery.truncated'] = str(truncated).lower()
    if check.expected_messages is not None:
        custom['recovery.expected_messages'] = str(check.expected_messages)
        custom['recovery.lost_messages'] = str(max(0, check.expected_messages - len(messages)))
    if check.expected_end_ns is not None:
        custom['recovery.expected_end_ns'] = str(check.expected_end_ns)
    if messages:
        custom['recovery.last_message_ns'] = str(max(m.log_time for m in messages))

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
    metadata = (staging / METADATA).read_text('utf-8').replace(staging.name + '.mcap', final_mcap.name)
    if (trial / METADATA).is_file():
        (trial / METADATA).rename(trial / 'metadata.damaged.yaml')
    (trial / METADATA).write_text(metadata, 'utf-8')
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
