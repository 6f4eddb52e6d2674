"""Join a trial's part bags into its one bag: ``merge_part_bags(trial_bag, [part, ...])``.

In a supervised trial two processes write: the sim bridge writes its six 1 kHz streams (and /clock) into
a part bag in-process, the recorder takes the rest from DDS (docs/leg_drop_trials.md, "who writes the
bag"). Both are complete rosbag2 bags on their own. Afterwards they become one bag, as if one recorder
had taken everything: one MCAP in log-time order (what ``ros2 bag play`` replays by), every topic with
its type, type hash and offered QoS, the recorder's custom data, one ``recording.json``. The parts are
read with the ``mcap`` reader (raw records, both times kept) and written with ``TrialBag``; the merged
bag is built beside the trial and swapped in only once its message count equals the parts' sum, so an
interruption leaves the parts as they were.
"""
from __future__ import annotations

import heapq
import os
import shutil
from pathlib import Path
from typing import Sequence

import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from .bag import TrialBag, ament_share_dirs, typestore_with
from .bag_check import YAML_LOADER
from .bag_reader import bag_custom_data

MERGING_DIR = '.merging'
# Messages per MCAP chunk of a merged bag (~60 KB, like the recorder's checkpointed chunks): recovery reads
# a damaged file chunk by chunk, so one 1 MiB chunk would lose the whole trial to a cut.
CHUNK_MESSAGES = 1000


class MergeError(RuntimeError):
    pass


def _connections(path: Path) -> list:
    with Reader(path) as reader:
        return list(reader.connections)


def _mcap_files(path: Path) -> list[Path]:
    with open(path / 'metadata.yaml', encoding='utf-8') as stream:
        info = yaml.load(stream, Loader=YAML_LOADER)['rosbag2_bagfile_information']
    return [path / name for name in info['relative_file_paths']]


def _messages(source: int, mcap_path: Path) -> list[tuple]:
    """The file's messages in log-time order, equal times in file order: what the reader's
    ``log_time_order=True`` gives, read in file order and sorted (stable) instead -- the reader's
    heap of chunk and message wrappers, ordered in Python, was half the reading (0.15-0.18 against
    0.09-0.13 CPU-s for a trial's ≈ 13,000 messages)."""
    with open(mcap_path, 'rb') as stream:
        messages = [(message.log_time, source, channel.topic, message.publish_time, message.data)
                    for _, channel, message in make_reader(stream).iter_messages(log_time_order=False)]
    messages.sort(key=_log_time)
    return messages


def _log_time(message: tuple) -> int:
    return message[0]


def merge_part_bags(trial_bag: str | os.PathLike, parts: Sequence[str | os.PathLike],
                    remove_parts: bool = True, written_messages: list | None = None) -> dict[str, int]:
    """Merge ``parts`` into ``trial_bag`` (in place); {topic: messages} of the merged bag.
    ``written_messages`` (a list) gets every message as written, (topic, msgtype, log_time, raw) in the
    merged bag's order: what ``bag_reader.bag_messages`` reads from it, without reading it again
    (a trial bag is ≈ 10,000 small messages; the analysis' two reads of it had cost 236-385 ms of CPU,
    166-179 ms from this list)."""
    primary = Path(trial_bag)
    sources = [primary, *(Path(p) for p in parts)]
    connections = []
    for source in sources:
        if not (source / 'metadata.yaml').is_file():
            raise MergeError(f'{source} is not a complete bag (no metadata.yaml)')
        connections.append(_connections(source))
    topics: dict[str, object] = {}
    for index, listed in enumerate(connections):
        for connection in listed:
            if connection.topic in topics and index > 0:
                raise MergeError(f'{connection.topic} is in {sources[0].name} and in {sources[index]}: '
                                 'a topic has one writer')
            topics[connection.topic] = connection
    expected = sum(c.msgcount for listed in connections for c in listed)

    staging = primary.parent / MERGING_DIR
    merged_path = staging / primary.name
    if merged_path.exists():
        shutil.rmtree(merged_path)
    staging.mkdir(exist_ok=True)
    store = typestore_with(sorted({c.msgtype for c in topics.values()}), ament_share_dirs())
    streams = [_messages(index, path) for index, source in enumerate(sources) for path in _mcap_files(source)]
    with TrialBag(merged_path, bag_custom_data(primary), typestore=store) as bag:
        for topic, connection in topics.items():
            bag.add_topic(topic, connection.msgtype, connection.ext.offered_qos_profiles, connection.digest)
        # Same log time: the part bags' (the sim step's own messages) before the recorder's answers
        # to them, as a single recorder would have received them.
        for log_time, _, topic, publish_time, data in heapq.merge(
                *streams, key=lambda m: (m[0], -m[1])):
            bag.write(topic, log_time, data, publish_time)
            if written_messages is not None:
                written_messages.append((topic, topics[topic].msgtype, log_time, data))
            if bag.received % CHUNK_MESSAGES == 0:
                bag.checkpoint(fsync=False)     # chunks as small as a recording's: a cut file loses little
        written = bag.received
    if written != expected:
        shutil.rmtree(merged_path)
        if written_messages is not None:
            written_messages.clear()
        raise MergeError(f'merging {primary.name}: wrote {written} messages, the parts hold {expected}')
    counts = {t: i.count for t, i in bag.topics.items()}

    unmerged = staging / (primary.name + '.unmerged')
    os.replace(primary, unmerged)
    os.replace(merged_path, primary)
    shutil.rmtree(unmerged)
    if remove_parts:
        for part in sources[1:]:
            shutil.rmtree(part)
    try:
        staging.rmdir()
    except OSError:
        pass            # another trial of the run is merging beside this one
    return counts
