"""Is a trial bag whole? Check its MCAP against its metadata.yaml before anything trusts it (no rclpy).

metadata.yaml is written when a bag closes, so its presence only says the recorder got that far: the
.mcap itself may have been cut afterwards (a copy interrupted, a disk that filled, a file truncated by
hand). A bag counts as complete only when, for every file metadata.yaml lists:

* the file starts and ends with the MCAP magic;
* it has a summary section (footer -> statistics) the seeking reader can load;
* the summary's message count, per topic, equals metadata.yaml's.

Otherwise ``read_readable`` reads what the file holds with the mcap library's non-seeking stream reader
(it stops at the first record the cut damaged) and ``BagCheck`` says how much is missing: the messages
metadata.yaml counted but the file no longer holds, and the time span from the last message read to
the end metadata.yaml recorded.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b'\x89MCAP0\r\n'
METADATA = 'metadata.yaml'


@dataclass
class BagCheck:
    """What ``check_bag`` found. ``complete`` only if every check passed."""
    path: str
    problems: list[str] = field(default_factory=list)
    expected_messages: int | None = None        # metadata.yaml's count
    expected_per_topic: dict = field(default_factory=dict)
    expected_end_ns: int | None = None          # metadata.yaml's starting_time + duration
    starting_ns: int | None = None
    read_messages: int | None = None            # what the stream reader got (damaged files only)
    last_message_ns: int | None = None          # log time of the last message read

    @property
    def complete(self) -> bool:
        return not self.problems

    @property
    def lost_messages(self) -> int | None:
        if self.expected_messages is None or self.read_messages is None:
            return None
        return max(0, self.expected_messages - self.read_messages)

    @property
    def lost_span(self) -> tuple[float, float] | None:
        """(from, to) [s, bag log time] metadata.yaml covered but the file no longer holds."""
        if self.expected_end_ns is None:
            return None
        start = self.last_message_ns if self.last_message_ns is not None else self.starting_ns
        if start is None or start >= self.expected_end_ns:
            return None
        return start * 1e-9, self.expected_end_ns * 1e-9

    def describe(self) -> str:
        if self.complete:
            return (f'complete: MCAP end magic and summary present, {self.expected_messages} messages as '
                    f'{METADATA} says')
        text = '; '.join(self.problems)
        if self.read_messages is not None:
            text += f'; {self.read_messages} messages readable'
            if self.lost_messages is not None:
                text += f' of {self.expected_messages} ({self.lost_messages} lost)'
        span = self.lost_span
        if span is not None:
            relative = (span[0] - self.starting_ns * 1e-9) if self.starting_ns is not None else None
            text += (f'; lost span {span[1] - span[0]:.3f} s (from '
                     + (f'{relative:.3f} s into the bag' if relative is not None else f'{span[0]:.3f} s')
                     + ' to its recorded end)')
        return text


# libyaml's parser where PyYAML has it: a trial's metadata.yaml (23 kB, every parameter) took 36 ms
# with the pure-Python one, 3 ms with it; the same SafeConstructor builds the values.
YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def bag_metadata(path: str | os.PathLike) -> dict:
    """metadata.yaml's rosbag2_bagfile_information ({} when absent); a malformed file raises ValueError."""
    file = Path(path) / METADATA
    try:
        with open(file, encoding='utf-8') as stream:
            document = yaml.load(stream, Loader=YAML_LOADER) or {}
    except FileNotFoundError:
        return {}
    except yaml.YAMLError as error:
        raise ValueError(f'{file}: not valid YAML: {error}') from None
    info = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise ValueError(f'{file}: no rosbag2_bagfile_information mapping')
    return info


def _expected(info: dict, check: BagCheck) -> list[str]:
    check.expected_messages = info.get('message_count')
    for entry in info.get('topics_with_message_count') or ():
        name = ((entry or {}).get('topic_metadata') or {}).get('name')
        if name is not None:
            check.expected_per_topic[name] = int(entry.get('message_count', 0))
    start = ((info.get('starting_time') or {}).get('nanoseconds_since_epoch'))
    duration = ((info.get('duration') or {}).get('nanoseconds'))
    if start is not None and duration is not None:
        check.starting_ns, check.expected_end_ns = int(start), int(start) + int(duration)
    return [str(p) for p in (info.get('relative_file_paths') or ())]


def check_bag(path: str | os.PathLike) -> BagCheck:
    """Verify a bag folder (metadata.yaml + MCAP); on a damaged file also count what is readable."""
    folder = Path(path)
    check = BagCheck(str(folder))
    if not folder.exists():
        check.problems.append(f'{folder} does not exist')
        return check
    if not folder.is_dir():
        check.problems.append(f'{folder} is not a bag folder')
        return check
    try:
        info = bag_metadata(folder)
    except ValueError as error:
        check.problems.append(str(error))
        info = {}
    files = _expected(info, check) if info else []
    if not info and not check.problems:
        check.problems.append(f'no {METADATA} (the recorder did not close the bag)')
    if not files:
        files = sorted(p.name for p in folder.glob('*.mcap') if not p.name.endswith('.crashed.mcap'))
        if not files:
            check.problems.append('no .mcap file')
            return check
    counts: dict[str, int] = {}
    damaged = []
    for name in files:
        file = folder / name
        if not file.is_file():
            check.problems.append(f'{name} listed in {METADATA} is missing')
            continue
        problem = _check_mcap(file, counts)
        if problem:
            check.problems.append(f'{name}: {problem}')
            damaged.append(file)
    if info and not damaged and not check.problems:
        expected = check.expected_per_topic
        differ = sorted(t for t in set(expected) | set(counts) if expected.get(t, 0) != counts.get(t, 0))
        if expected and differ:
            check.problems.append('message counts differ from metadata.yaml: ' + ', '.join(
                f'{t} {counts.get(t, 0)} in the file, {expected.get(t, 0)} in {METADATA}' for t in differ))
        elif check.expected_messages is not None and sum(counts.values()) != check.expected_messages:
            check.problems.append(f'{sum(counts.values())} messages in the file, {check.expected_messages} in '
                                  f'{METADATA}')
    if damaged or check.problems:
        read = 0
        last = None
        for file in (folder / n for n in files if (folder / n).is_file()):
            _, _, messages, _ = read_readable(file)
            read += len(messages)
            if messages:
                newest = max(m.log_time for m in messages)
                last = newest if last is None else max(last, newest)
        check.read_messages, check.last_message_ns = read, last
    return check


def _check_mcap(file: Path, counts: dict[str, int]) -> str:
    """'' if ``file`` is a whole MCAP (adds its per-topic counts to ``counts``), else what is wrong."""
    size = file.stat().st_size
    with open(file, 'rb') as stream:
        head = stream.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            return 'not an MCAP file (no start magic)' if size else 'empty file'
        stream.seek(max(0, size - len(MCAP_MAGIC)))
        if stream.read() != MCAP_MAGIC:
            return f'truncated: no MCAP end magic ({size} bytes)'
        stream.seek(0)
        try:
            summary = make_reader(stream).get_summary()
        except (McapError, EOFError, ValueError, OSError, struct.error) as error:
            return f'summary unreadable: {type(error).__name__} {error}'.rstrip()
    if summary is None or summary.statistics is None:
        return 'no summary section (statistics)'
    topic_of = {c.id: c.topic for c in summary.channels.values()}
    for channel_id, count in summary.statistics.channel_message_counts.items():
        topic = topic_of.get(channel_id, f'channel {channel_id}')
        counts[topic] = counts.get(topic, 0) + count
    return ''


def read_readable(file: str | os.PathLike):
    """(schemas, channels, messages, truncated) from every complete record before a cut or damage."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    truncated = False
    with open(file, 'rb') as stream:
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
