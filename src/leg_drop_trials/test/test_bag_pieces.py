"""Trial bag pieces without ROS: naming, CDR stamps, the sim-clock map, bag write/read, recovery, report."""
import datetime as dt
import json
import os
import shutil

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from leg_drop_trials.bag import TrialBag
from leg_drop_trials.cdr import stamp_ns
from leg_drop_trials.clock_map import SimClockMap
from leg_drop_trials.naming import TrialExistsError, new_trial_path, parse_trial_name, trial_name
from leg_drop_trials.recovery import recover
from leg_drop_trials.topics import parse_topic_entry

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def wrench(sec, nanosec, z):
    return T['geometry_msgs/msg/WrenchStamped'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                                        frame_id='world'),
        wrench=T['geometry_msgs/msg/Wrench'](force=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=z),
                                             torque=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)))


def test_names():
    when = dt.datetime(2026, 12, 13, 1, 2, 3, 456000, tzinfo=dt.timezone.utc)
    name = trial_name('velocity_planning', 0.1, when)
    assert name == '20261213T010203456Z_velocity_planning_100mm'
    assert parse_trial_name(name) == {'strategy': 'velocity_planning', 'drop_height': 0.1,
                                      'stamp': '20261213T010203456Z'}
    assert trial_name('a b/c', 0.05, when).endswith('_a-b-c_50mm')


def test_refuses_to_overwrite(tmp_path):
    when = dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc)
    (tmp_path / trial_name('none', 0.1, when)).mkdir()
    with pytest.raises(TrialExistsError, match='refusing to overwrite'):
        new_trial_path(tmp_path, 'none', 0.1, when)
    with pytest.raises(TrialExistsError):
        TrialBag(tmp_path / trial_name('none', 0.1, when))


def test_topic_entries():
    assert parse_topic_entry('/foot_force') == ('/foot_force', 'geometry_msgs/msg/WrenchStamped')
    assert parse_topic_entry('/x std_msgs/Float64') == ('/x', 'std_msgs/msg/Float64')
    assert parse_topic_entry('/unknown') == ('/unknown', None)
    with pytest.raises(ValueError):
        parse_topic_entry('no_slash')


def test_cdr_stamp():
    data = STORE.serialize_cdr(wrench(12, 345, 1.0), 'geometry_msgs/msg/WrenchStamped')
    assert stamp_ns(data) == 12 * 10**9 + 345
    assert stamp_ns(b'\x00\x01') is None


def test_clock_map():
    clock = SimClockMap()
    assert clock.sim_time(100) is None and not clock.covers(100)
    clock.add(1000, 5)
    clock.add(2000, 6)
    assert clock.sim_time(1500) == 5 and clock.sim_time(2000) == 6 and clock.sim_time(999) is None
    assert clock.covers(1999) and not clock.covers(2000)
    assert clock.oldest_sim == 5


def test_clock_map_keeps_a_span_not_a_count():
    """A message taken 100 ms after its /clock (a loaded recorder) still maps to its own step."""
    clock = SimClockMap()
    for k in range(5000):                     # 5 s of 1 kHz clocks
        clock.add(k * 1_000_000, k * 1_000_000 + 42)
        clock.trim()
    late_message_sent = 4900 * 1_000_000 + 500   # 100 ms before the newest /clock
    assert clock.sim_time(late_message_sent) == 4900 * 1_000_000 + 42
    clock.trim(keep_ns=10_000_000)            # a short span: the history holds 10-20 ms
    assert clock.sim_time(late_message_sent) is None


def test_clock_map_places_a_message_sent_in_lost_ticks():
    """A recorder behind a keep-last /clock writer loses ticks; a phase sent 60 ms into a 100 ms gap is
    placed on the tick of its moment, not on the one before the gap (that read a late controller as a
    trigger before the contact), and the loss is counted."""
    clock = SimClockMap()
    ms = 1_000_000
    for k in list(range(0, 50)) + list(range(151, 200)):   # ticks 50..150 never arrived
        clock.add(k * ms + 30_000, k * ms)
    assert clock.step_ns == ms
    assert clock.lost_ticks == 101 and clock.max_gap_ns == 102 * ms
    assert clock.sim_time(110 * ms + 500_000) == 110 * ms
    assert clock.sim_time(49 * ms + 40_000) == 49 * ms      # before the gap: its own tick, as before
    assert clock.sim_time(160 * ms + 40_000) == 160 * ms    # after it: the same
    assert clock.sim_time(150 * ms + 999_000) == 150 * ms   # never past the next tick that arrived


def write_bag(path, n=50, close=True):
    bag = TrialBag(path, {'trial.strategy': 'none', 'trial.drop_height_m': '0.1'})
    bag.add_topic('/sim/foot_contact_wrench', 'geometry_msgs/msg/WrenchStamped')
    bag.add_topic('/buffer_controller/phase', 'std_msgs/msg/String')
    for i in range(n):
        data = bag.serialize(wrench(0, i * 1_000_000, float(i)), 'geometry_msgs/msg/WrenchStamped')
        bag.write('/sim/foot_contact_wrench', i * 1_000_000 + 7, data)
    bag.write('/buffer_controller/phase', 3, bag.serialize(T['std_msgs/msg/String'](data='BUFFERING'),
                                                           'std_msgs/msg/String'))
    if close:
        bag.close()
    return bag


def test_bag_round_trip_with_times(tmp_path):
    from mcap.reader import make_reader

    write_bag(tmp_path / 'bag')
    with open(tmp_path / 'bag' / 'bag.mcap', 'rb') as stream:
        messages = [(c.topic, m.log_time, m.publish_time) for _, c, m in make_reader(stream).iter_messages()]
    wrenches = [m for m in messages if m[0] == '/sim/foot_contact_wrench']
    assert len(wrenches) == 50
    assert all(log == pub + 7 for _, log, pub in wrenches)     # publish_time = header stamp
    phase = next(m for m in messages if m[0] == '/buffer_controller/phase')
    assert phase[1] == phase[2] == 3                         # no header: receive time for both
    progress = json.loads((tmp_path / 'bag' / 'recording.json').read_text())
    assert progress['complete'] and progress['messages_on_disk'] == 51


def test_bag_closed_by_its_with_block_also_on_an_error(tmp_path):
    """``with TrialBag(...)``: an exception inside leaves a complete bag (metadata.yaml, MCAP summary),
    readable by rosbags and by mcap's own reader."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    path = tmp_path / 'bag'
    with pytest.raises(RuntimeError):
        with TrialBag(path) as bag:
            bag.add_topic('/sim/foot_contact_wrench', 'geometry_msgs/msg/WrenchStamped')
            for k in range(5):
                bag.write('/sim/foot_contact_wrench', 1000 + k,
                          bag.serialize(wrench(0, k, 1.0), 'geometry_msgs/msg/WrenchStamped'))
            raise RuntimeError('the recorder failed')
    assert bag.closed and (path / 'metadata.yaml').is_file()
    with Reader(path) as reader:
        assert reader.message_count == 5
    with open(path / 'bag.mcap', 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_summary().statistics.message_count == 5
        assert reader.get_header().profile == 'ros2'


def test_recover_a_killed_recording(tmp_path):
    bag = write_bag(tmp_path / 'live', n=40, close=False)
    bag.checkpoint()                                       # what the recorder does periodically
    for i in range(40, 45):                                # received after the last checkpoint
        bag.write('/sim/foot_contact_wrench', i * 1_000_000,
                  bag.serialize(wrench(0, i * 1_000_000, float(i)), 'geometry_msgs/msg/WrenchStamped'))
    # SIGKILL: the file as it is on disk now, no summary, no metadata.yaml
    crashed = tmp_path / 'crashed'
    crashed.mkdir()
    shutil.copy(bag.mcap_path, crashed / 'crashed.mcap')
    shutil.copy(tmp_path / 'live' / 'recording.json', crashed / 'recording.json')
    with open(crashed / 'crashed.mcap', 'ab') as stream:
        stream.write(b'\x05\x40\x00\x00')                  # half a record: killed mid-write
    bag.close()
    result = recover(crashed)
    assert result.per_topic == {'/sim/foot_contact_wrench': 40, '/buffer_controller/phase': 1}
    assert result.known_lost == 0 and result.truncated
    assert 'messages received after that checkpoint' in result.summary()
    assert (crashed / 'metadata.yaml').exists() and (crashed / 'crashed.crashed.mcap').exists()
    from leg_drop_trials.bag_reader import read_trial_bag
    data = read_trial_bag(crashed)
    assert len(data.contact_force) == 40 and [p for _, p in data.phases] == ['BUFFERING']
    assert recover(crashed).note.startswith('bag is complete')


def test_read_bag_and_write_report(tmp_path):
    from leg_drop_trials.analysis import analyse
    from leg_drop_trials.bag_reader import read_trial_bag
    from leg_drop_trials.report import write_report

    write_bag(tmp_path / 'bag', n=200)
    data = read_trial_bag(tmp_path / 'bag')
    assert data.strategy == 'none' and data.drop_height == 0.1
    assert data.mass == pytest.approx(19.0)       # leg.yaml when the bag carries no parameters
    assert np.allclose(np.diff(data.contact_force.t), 0.001)
    metrics = [analyse(data)]
    paths = write_report(tmp_path / 'report', [data], metrics)
    assert os.path.getsize(paths['contact_force']) > 5000
    summary = json.loads(open(paths['summary']).read())
    assert summary['trials'][0]['strategy'] == 'none'
    assert 'peak F [N]' in open(paths['report']).read()
