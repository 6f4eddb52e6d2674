"""One rosbag2 bag per trial (metadata.yaml v9 + MCAP) written from raw CDR bytes, without rclpy.

Shared by the trial recorder (leg_drop_trials) and the sim bridge, which writes its own high-rate
topics into a part bag in-process (``leg_drop_trials.bag_merge`` joins the parts into the trial's bag).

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
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from .cdr_view import stamp_ns

class TrialExistsError(FileExistsError):
    """The trial folder exists already; trials are never overwritten."""


def refuse_existing(path: str | os.PathLike) -> None:
    if os.path.exists(path):
        raise TrialExistsError(f'{os.fspath(path)} exists already; refusing to overwrite a trial')


def _qos_time(duration) -> QosTime:
    nanoseconds = duration.nanoseconds
    return QosTime(sec=nanoseconds // 1_000_000_000, nsec=nanoseconds % 1_000_000_000)


def to_bag_qos(profile) -> Qos:
    """An rclpy QoSProfile (a publisher's offered QoS) in rosbags' metadata form."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


PROGRESS_FILE = 'recording.json'
BAG_VERSION = 9
# Disk space set aside when a bag opens and given back when the disk is full, so the bag can still be
# closed (pending chunk of up to CHUNK_SIZE, indexes, summary, metadata.yaml) with what it has.
CHUNK_SIZE = 2**20
REALTIME_CHUNK_SIZE = 2**16
RESERVE_FILE = '.space_reserve'
RESERVE_BYTES = CHUNK_SIZE + 2**19
LOW_SPACE_MARGIN = 2**16
SPACE_CHECK_BYTES = 2**18    # the free space is checked at least every this many bytes written


class BackgroundFile:
    """A write-only binary file whose writes reach the disk from a thread of its own.

    For a writer inside a real-time loop (the sim bridge): ``write`` only queues the bytes (the mcap
    writer's encoding stays in the caller, the syscalls do not), so a page-cache write that blocks on a
    busy disk (measured: 7-17 ms stalls of a 1 kHz loop at load 20) blocks this thread, which holds no GIL
    while in the kernel. ``flush`` hands the queue over without waiting; ``sync`` waits until everything
    is written; an error of the writer thread (ENOSPC) is raised by the next call.
    """

    HAND_OVER = 256 * 1024     # [bytes] queued before a write is handed to the thread

    def __init__(self, path: Path):
        import queue
        import threading
        self._file = path.open('xb')
        self._position = 0
        self._parts: list[bytes] = []
        self._queued = 0
        self._queue: 'queue.SimpleQueue[bytes | None]' = queue.SimpleQueue()
        self._written = threading.Condition()
        self._handed = self._done = 0            # hand-overs made / written by the thread
        self._error: OSError | None = None
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            data = self._queue.get()
            if data is None:
                return
            try:
                if self._error is None:
                    if callable(data):
                        data()
                    else:
                        self._file.write(data)
                        self._file.flush()
            except OSError as error:
                self._error = error
            with self._written:
                self._done += 1
                self._written.notify_all()

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def write(self, data) -> int:
        self._raise()
        data = bytes(data)
        self._parts.append(data)
        self._queued += len(data)
        self._position += len(data)
        if self._queued >= self.HAND_OVER:
            self.flush()
        return len(data)

    def tell(self) -> int:
        return self._position

    def after_writes(self, call) -> None:
        """Run ``call()`` in the writer thread once everything written so far is in the file."""
        self.flush()
        self._queue.put(call)
        self._handed += 1

    def flush(self) -> None:
        self._raise()
        if self._parts:
            self._queue.put(b''.join(self._parts))
            self._parts, self._queued = [], 0
            self._handed += 1

    def sync(self, fsync: bool = False) -> None:
        """Everything handed over is in the file (and on the disk with fsync)."""
        self.flush()
        with self._written:
            self._written.wait_for(lambda: self._done >= self._handed)
        self._raise()
        if fsync:
            os.fsync(self._file.fileno())

    def fileno(self) -> int:
        return self._file.fileno()

    def close(self) -> None:
        try:
            self.sync()
        finally:
            self._queue.put(None)
            self._thread.join(timeout=10.0)
            self._file.close()


class _McapStorage:
    """rosbags' storage-plugin interface (``Writer.STORAGE_PLUGINS``) on the public ``mcap`` writer.

    rosbags keeps the bag's bookkeeping (connections, counts, metadata.yaml); this writes the .mcap the
    way rosbag2's MCAP plugin does (profile ros2, one schema per type, channel metadata with the offered
    QoS, the 'rosbag2' metadata record), plus a publish_time of its own per message and ``checkpoint``.
    """

    publish_time: int | None = None       # set by TrialBag.write for the one message being written
    background_io = False                 # BackgroundFile: the file's syscalls in a thread of their own

    def __init__(self, path: Path, compression) -> None:
        self.path = path / f'{path.name}.mcap'
        self._stream = BackgroundFile(self.path) if self.background_io else self.path.open('xb')
        # Uncompressed 1 MiB chunks, like rosbags' writer: trial_bag_recover reads them back record by
        # record from a file cut short. In a real-time loop 64 KiB: closing a chunk (its CRC and message
        # indexes, in Python) took ~25 ms for 1 MiB here, 0.5 ms for 64 KiB.
        chunk_size = REALTIME_CHUNK_SIZE if self.background_io else CHUNK_SIZE
        self._mcap = McapFileWriter(self._stream, chunk_size=chunk_size, compression=CompressionType.NONE)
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

    def checkpoint(self, fsync: bool = True) -> None:
        """The pending chunk to the file (and to the disk with fsync): recoverable after a SIGKILL."""
        self._mcap.flush()
        if isinstance(self._stream, BackgroundFile):
            if fsync:                # a caller that wants the disk waits for it; a real-time one does not
                self._stream.sync(fsync=True)
        elif fsync:
            os.fsync(self._stream.fileno())

    def close(self, version: int, metadata: str) -> None:
        try:
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
            self._mcap.finish()
            if isinstance(self._stream, BackgroundFile):
                self._stream.sync()
            else:
                self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def abort(self) -> None:
        self._stream.close()


class _BackgroundMcapStorage(_McapStorage):
    background_io = True


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}


class _BackgroundWriter(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _BackgroundMcapStorage}


def ament_share_dirs() -> list[str]:
    """<prefix>/share of every ament prefix, where .msg files of types not in the typestore live."""
    return [os.path.join(prefix, 'share') for prefix in
            os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if prefix]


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
                 typestore=None, background_io: bool = False):
        """``background_io``: file writes from a thread of their own (``BackgroundFile``), for a writer
        inside a real-time loop."""
        refuse_existing(path)
        self.path = Path(path)
        self._store = typestore or get_typestore(Stores.ROS2_JAZZY)
        writer = _BackgroundWriter if background_io else _Writer
        self._writer = writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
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
        self._unchecked_bytes = 0  # written since the last free-space check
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
        self._unchecked_bytes += len(data)
        if self._unchecked_bytes >= SPACE_CHECK_BYTES:
            # Between checkpoints too: a recorder catching up on a backlog writes megabytes in well under
            # a checkpoint period, past the margin; the chunk that then failed half-way was lost with its
            # messages, still counted (a full-disk test: 9941 messages in metadata, 5075 readable).
            self._unchecked_bytes = 0
            self._check_space()
        if publish_time_ns is None and info.has_stamp:
            publish_time_ns = stamp_ns(data)
        storage = self._writer.storage
        storage.publish_time = publish_time_ns
        try:
            self._writer.write(info.connection, max(0, int(receive_time_ns)), data)
        finally:
            storage.publish_time = None
        info.count += 1
        self.received += 1

    def checkpoint(self, extra: dict | None = None, fsync: bool = True) -> None:
        """Make everything written so far recoverable after a crash; update recording.json.

        ``fsync=False`` (the sim bridge, between real-time steps): the pending chunk is handed to the
        kernel but not forced to the disk. That survives the process being killed (what a trial's
        recovery needs), not a power cut, and costs no disk wait inside the loop."""
        if self.stopped_early is not None or self.closed:
            return
        self._check_space()
        self._writer.storage.checkpoint(fsync)
        self.checkpointed = self.received
        progress = {
            'bag': self.path.name, 'mcap': self.mcap_path.name, 'complete': False,
            'checkpoint_wall_time': time.time(), 'messages_on_disk': self.checkpointed,
            'messages_per_topic': {t: i.count for t, i in self.topics.items()},
            'custom_data': self.custom_data, **(extra or {})}
        stream = self._writer.storage._stream
        if isinstance(stream, BackgroundFile):      # no file syscall in the caller's (real-time) thread
            stream.after_writes(lambda: _write_json(self.path / PROGRESS_FILE, progress))
        else:
            _write_json(self.path / PROGRESS_FILE, progress)

    def _check_space(self) -> None:
        # Stop before the disk is full rather than at it: a chunk that fails half-way is lost with its
        # messages, while with the reserve given back the pending chunk and the summary still fit.
        free = shutil.disk_usage(self.path).free
        if free < CHUNK_SIZE + LOW_SPACE_MARGIN:
            raise OSError(errno.ENOSPC, f'No space left on device (only {free // 1024} kB free, less '
                                        'than one chunk)', str(self.path))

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
