"""One rosbag2 bag per trial (metadata.yaml v9 + MCAP) written from raw CDR bytes, without rclpy.

rosbags 0.11.9's ``Writer`` keeps the rosbag2 side (metadata.yaml v9), the public ``mcap`` writer writes
the .mcap through rosbags' storage-plugin interface; two additions for trials:

* every message record carries two times: MCAP ``log_time`` = when the recorder received it (the bag's
  timeline, what ``ros2 bag play`` replays by) and ``publish_time`` = its ``header.stamp`` when the type
  starts with a Header (or the Clock value for /clock), else the receive time as well;
* ``checkpoint()`` writes the pending chunk to disk and a ``recording.json`` progress file next to it, so a
  recorder killed with SIGKILL leaves an MCAP that ``trial_bag_recover`` can salvage up to the last
  checkpoint, and the progress file says how many messages had been received by then.
"""
from __future__ import annotations

import errno
import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from importlib.metadata import version

from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from .naming import refuse_existing

PROGRESS_FILE = 'recording.json'
BAG_VERSION = 9
# Disk space set aside when a bag opens and given back when the disk is full, so the bag can still be
# closed (pending chunk of up to CHUNK_SIZE, indexes, summary, metadata.yaml) with what it has.
CHUNK_SIZE = 2**20
RESERVE_FILE = '.space_reserve'
RESERVE_BYTES = CHUNK_SIZE + 2**19
LOW_SPACE_MARGIN = 2**16


class _McapStorage:
    """rosbags' storage-plugin interface (``Writer.STORAGE_PLUGINS``) on the public ``mcap`` writer.

    rosbags keeps the bag's bookkeeping (connections, counts, metadata.yaml); this writes the .mcap the
    way rosbag2's MCAP plugin does (profile ros2, one schema per type, channel metadata with the offered
    QoS, the 'rosbag2' metadata record), plus a publish_time of its own per message and ``checkpoint``.
    """

    publish_time: int | None = None       # set by TrialBag.write for the one message being written

    def __init__(self, path: Path, compression) -> None:
        self.path = path / f'{path.name}.mcap'
        self._stream = self.path.open('xb')
        # Uncompressed 1 MiB chunks, like rosbags' writer: trial_bag_recover reads them back record by
        # record from a file cut short.
        self._mcap = McapFileWriter(self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE)
        self._mcap.start(profile='ros2', library=f'leg_drop_trials (mcap {version("mcap")})')
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}       # rosbags connection id -> mcap channel id

    def add_msgtype(self, connection) -> None:
        encoding = 'ros2msg' if connection.msgdef.format.name == 'MSG' else 'ros2idl'
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic, connection.ext.serialization_format, self._schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles})

    def write(self, connection, timestamp: int, data) -> None:
        publish_time = timestamp if self.publish_time is None else max(0, self.publish_time)
        self._mcap.add_message(self._channels[connection.id], log_time=timestamp, data=bytes(data),
                               publish_time=publish_time)

    def checkpoint(self) -> None:
        """The pending chunk to disk (fsync): recoverable after a SIGKILL up to here."""
        self._mcap.flush()
        os.fsync(self._stream.fileno())

    def close(self, version: int, metadata: str) -> None:
        try:
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
            self._mcap.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def abort(self) -> None:
        self._stream.close()


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}


def typestore_with(msgtypes: Iterable[str], share_dirs: Iterable[str] = ()):
    """The Jazzy typestore, plus any type not in it read from ``<share>/<pkg>/msg/<Type>.msg``."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype in msgtypes:
        _register(store, msgtype, list(share_dirs))
    return store


def _register(store, msgtype: str, share_dirs: list[str]) -> None:
    if msgtype in store.fielddefs:
        return
    package, _, name = msgtype.split('/')
    for share in share_dirs:
        path = os.path.join(share, package, 'msg', name + '.msg')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as stream:
                types = get_types_from_msg(stream.read(), msgtype)
            store.register(types)
            for fields in types.values():
                for dependency in _nested_types(fields[1]):
                    _register(store, dependency, share_dirs)
            return
    raise KeyError(f'message type {msgtype} is unknown (not in the Jazzy typestore nor in {share_dirs})')


def _nested_types(fields) -> list[str]:
    found = []

    def walk(desc):
        kind, detail = desc
        if getattr(kind, 'name', '') == 'NAME':
            found.append(detail)
        elif isinstance(detail, tuple):
            for item in detail:
                if isinstance(item, tuple) and len(item) == 2:
                    walk(item)
    for _, desc in fields:
        walk(desc)
    return [t for t in found if t.count('/') == 2]


@dataclass
class TopicInfo:
    topic: str
    msgtype: str
    has_stamp: bool
    connection: object
    count: int = 0


class TrialBag:
    """Writes one trial. ``add_topic`` then ``write`` raw CDR; ``close`` (always: also on errors) finishes it.

    A context manager: ``with TrialBag(path) as bag:`` closes the bag on leaving, also on an exception
    (what was written stays readable; rosbags' own writer would abort and leave no metadata.yaml).
    """

    def __init__(self, path: str | os.PathLike, custom_data: dict[str, str] | None = None,
                 typestore=None):
        refuse_existing(path)
        self.path = Path(path)
        self._store = typestore or get_typestore(Stores.ROS2_JAZZY)
        self._writer = _Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self.custom_data = dict(custom_data or {})
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._reserve = self.path / RESERVE_FILE
        try:
            with open(self._reserve, 'wb') as stream:
                os.posix_fallocate(stream.fileno(), 0, RESERVE_BYTES)
        except OSError:
            self._writer.abort()
            raise
        self.topics: dict[str, TopicInfo] = {}
        self.closed = False
        self.stopped_early: str | None = None    # why recording stopped before close (disk full)
        self.dropped = 0                         # messages refused after that
        self.received = 0          # messages handed to write() (they are all in the bag after close())
        self.checkpointed = 0      # messages on disk at the last checkpoint
        self.mcap_path = self._writer.storage.path

    def set_custom_data(self, key: str, value: str) -> None:
        """Add or replace one custom_data entry (metadata.yaml at close, recording.json at checkpoints)."""
        self.custom_data[key] = value
        self._writer.set_custom_data(key, value)

    def add_topic(self, topic: str, msgtype: str, offered_qos: Iterable[Qos] = (),
                  type_hash: str | None = None) -> TopicInfo:
        if topic in self.topics:
            return self.topics[topic]
        msgdef, _ = self._store.generate_msgdef(msgtype, ros_version=2)
        rihs01 = type_hash or self._store.hash_rihs01(msgtype)
        connection = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                                                 offered_qos_profiles=list(offered_qos))
        fields = self._store.fielddefs[msgtype][1]
        first = fields[0][1] if fields else None
        has_stamp = msgtype == 'rosgraph_msgs/msg/Clock' or (
            bool(fields) and fields[0][0] == 'header' and first[1] == 'std_msgs/msg/Header')
        info = TopicInfo(topic, msgtype, has_stamp, connection)
        self.topics[topic] = info
        return info

    def serialize(self, message, msgtype: str) -> bytes:
        return bytes(self._store.serialize_cdr(message, msgtype))

    def write(self, topic: str, receive_time_ns: int, data: bytes | memoryview,
              publish_time_ns: int | None = None) -> None:
        if self.stopped_early is not None or self.closed:
            self.dropped += 1
            return
        info = self.topics[topic]
        if publish_time_ns is None and info.has_stamp:
            from .cdr import stamp_ns
            publish_time_ns = stamp_ns(data)
        storage = self._writer.storage
        storage.publish_time = publish_time_ns
        try:
            self._writer.write(info.connection, max(0, int(receive_time_ns)), data)
        finally:
            storage.publish_time = None
        info.count += 1
        self.received += 1

    def checkpoint(self, extra: dict | None = None) -> None:
        """Make everything written so far recoverable after a crash; update recording.json."""
        if self.stopped_early is not None or self.closed:
            return
        # Stop before the disk is full rather than at it: a chunk that fails half-way is lost with its
        # messages, while with the reserve given back the pending chunk and the summary still fit.
        free = shutil.disk_usage(self.path).free
        if free < CHUNK_SIZE + LOW_SPACE_MARGIN:
            raise OSError(errno.ENOSPC, f'No space left on device (only {free // 1024} kB free, less '
                                        'than one chunk)', str(self.path))
        self._writer.storage.checkpoint()
        self.checkpointed = self.received
        progress = {
            'bag': self.path.name, 'mcap': self.mcap_path.name, 'complete': False,
            'checkpoint_wall_time': time.time(), 'messages_on_disk': self.checkpointed,
            'messages_per_topic': {t: i.count for t, i in self.topics.items()},
            'custom_data': self.custom_data, **(extra or {})}
        _write_json(self.path / PROGRESS_FILE, progress)

    def __enter__(self) -> 'TrialBag':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def stop_early(self, error: OSError) -> None:
        """The disk is full (or failing): give back the reserved space and close the bag with what it
        holds; later messages are counted as dropped. Raises if even that cannot be written."""
        if self.stopped_early is None:
            self.stopped_early = f'{error.strerror or error} (errno {error.errno})'
            self._stop_errno = error.errno
        self._release_reserve()
        self.close()

    def _release_reserve(self) -> None:
        try:
            self._reserve.unlink()
        except FileNotFoundError:
            pass

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; safe to call twice."""
        if self.closed:
            return
        self._release_reserve()
        self._writer.close()
        self.closed = True
        progress = {'bag': self.path.name, 'complete': True, 'messages_on_disk': self.received,
                    'messages_per_topic': {t: i.count for t, i in self.topics.items()},
                    'custom_data': self.custom_data}
        if self.stopped_early is not None:
            progress.update(stopped_early=self.stopped_early, stopped_errno=self._stop_errno,
                            dropped_after_stop=self.dropped)
        _write_json(self.path / PROGRESS_FILE, progress)


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True), 'utf-8')
    tmp.replace(path)
