"""leg_common.trial_bag's real-time form: file writes from a thread of their own (BackgroundFile), small
chunks; read back with the independent mcap reader."""
import errno
import json

import pytest
from mcap.reader import make_reader

from leg_common.trial_bag import REALTIME_CHUNK_SIZE, BackgroundFile, TrialBag


def test_background_file_keeps_order_position_and_after_writes(tmp_path):
    path = tmp_path / 'f.bin'
    stream = BackgroundFile(path)
    seen = []
    for k in range(2000):
        stream.write(bytes([k % 256]) * 300)           # hands over every 256 KiB
        if k == 1000:
            stream.after_writes(lambda: seen.append(path.stat().st_size))
    assert stream.tell() == 2000 * 300
    stream.close()
    data = path.read_bytes()
    assert len(data) == 600000 and data[300 * 1500] == 1500 % 256
    assert seen == [1001 * 300], 'after_writes ran once everything written before it was in the file'


def test_background_file_raises_the_writer_threads_error(tmp_path):
    stream = BackgroundFile(tmp_path / 'f.bin')

    def full(_data):
        raise OSError(errno.ENOSPC, 'No space left on device')
    stream._file.write = full
    stream.write(b'x' * (BackgroundFile.HAND_OVER + 1))
    with pytest.raises(OSError) as raised:
        stream.sync()
    assert raised.value.errno == errno.ENOSPC
    with pytest.raises(OSError):
        stream.write(b'more')


def test_realtime_bag_reads_back_complete(tmp_path):
    bag_path = tmp_path / 'part'
    with TrialBag(bag_path, {'recorder.writer': 'test'}, background_io=True) as bag:
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for k in range(5000):
            t = k * 1_000_000
            data = bytes([0, 1, 0, 0]) + (t // 10**9).to_bytes(4, 'little') + (t % 10**9).to_bytes(4, 'little')
            bag.write('/clock', t, data, t)
            if k % 1000 == 999:
                bag.checkpoint(fsync=False)
    progress = json.loads((bag_path / 'recording.json').read_text())
    assert progress['complete'] and progress['messages_on_disk'] == 5000
    with open(bag.mcap_path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        times = [m.log_time for _, _, m in reader.iter_messages()]
    assert times == [k * 1_000_000 for k in range(5000)]
    assert len(summary.chunk_indexes) > 1
    assert all(c.uncompressed_size <= REALTIME_CHUNK_SIZE + 200 for c in summary.chunk_indexes)
