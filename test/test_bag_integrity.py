"""Damaged bags and mixed rigs, on real bags of short drop trials (drop_trial through the node processes).

- a closed bag whose MCAP was cut afterwards (metadata.yaml present): trial_bag_recover verifies it,
  recovers what the cut left and says what was lost (before: "bag is complete... nothing to do");
  trial_report reads what is readable and marks the trial [truncated] with its lost span (before: a
  ReaderError traceback); a recovered bag is marked [recovered];
- trial_report on bags of two rigs (a second run with a heavier leg) groups by rig and warns (before:
  F / none of an 8 kg cubic against a 12 kg none, without a word); a missing or empty path is named.
(The free-running bridge: test/test_trial_report_free_run.py.)
"""
from __future__ import annotations

import json
import shutil
from collections import Counter
import subprocess

import pytest
import yaml

from leg_drop_trials.bag_check import check_bag, read_readable

CUTS = (0.5, 0.1, 0.9, 'footer')     # fractions of the MCAP's size; 'footer': the last 8 bytes only


def run_drop_trial(folder, env, strategies, params=None):
    from leg_common.testing import next_domain_id
    domain = next_domain_id()
    command = ['drop_trial', '--strategies', strategies, '--duration', '0.4', '--jobs', '1',
               '--domain-base', str(domain), '--output', str(folder)]
    if params:
        command += ['--params-file', str(params)]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run, = folder.glob('*_drop_trial')
    return sorted(p for p in run.iterdir() if (p / 'metadata.yaml').is_file())


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    from leg_common.processes import clean_shared_memory, ros_env
    folder = tmp_path_factory.mktemp('integrity')
    env = ros_env(1, folder / 'ros_log')
    env.pop('ROS_DOMAIN_ID', None)
    base = run_drop_trial(folder / 'base', env, 'none,velocity_planning')
    heavy_params = folder / 'heavy.yaml'
    heavy_params.write_text('/**:\n  ros__parameters:\n    leg:\n      hip_mass: 9.0\n')
    heavy = run_drop_trial(folder / 'heavy', env, 'velocity_planning', heavy_params)
    clean_shared_memory()
    return base, heavy


def by_strategy(found, strategy):
    (path,) = [p for p in found if mcap_of(p)[1]['custom_data']['trial.strategy'] == strategy]
    return path


def mcap_of(bag):
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return bag / info['relative_file_paths'][0], info


def cut_copy(bag, destination, cut):
    copy = destination / bag.name
    shutil.copytree(bag, copy)
    file, _ = mcap_of(copy)
    size = file.stat().st_size
    keep = size - 8 if cut == 'footer' else int(size * cut)
    with open(file, 'r+b') as stream:
        stream.truncate(keep)
    return copy


def messages_of(file) -> Counter:
    """Every message as (topic, log time, bytes), counted (two identical messages may share a step)."""
    _, channels, messages, _ = read_readable(file)
    return Counter((channels[m.channel_id].topic, m.log_time, bytes(m.data)) for m in messages)


def test_a_whole_bag_is_verified_and_left_alone(bags):
    base, _ = bags
    bag = by_strategy(base, 'velocity_planning')
    check = check_bag(bag)
    assert check.complete, check.problems
    result = subprocess.run(['trial_bag_recover', str(bag)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and 'nothing to do' in result.stdout and 'summary present' in result.stdout


@pytest.mark.parametrize('cut', CUTS)
def test_a_cut_bag_is_recovered_up_to_the_cut_and_says_what_was_lost(bags, tmp_path, cut):
    base, _ = bags
    original = by_strategy(base, 'velocity_planning')
    original_file, info = mcap_of(original)
    everything = messages_of(original_file)
    assert everything.total() == info['message_count']
    bag = cut_copy(original, tmp_path, cut)
    check = check_bag(bag)
    assert not check.complete and 'truncated' in ' '.join(check.problems), check.problems
    assert check.expected_messages == info['message_count']
    readable = check.read_messages
    result = subprocess.run(['trial_bag_recover', str(bag)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert 'nothing to do' not in out and 'damaged' in out and 'truncated' in out, out
    lost = info['message_count'] - readable
    assert f"had recorded {info['message_count']} messages; {lost} of them could not be read back" in out, out
    if cut != 'footer':
        assert 'lost span' in out and lost > 0, out
    # The recovered bag is whole, holds exactly the records before the cut (an independent check of
    # the messages: each one is byte-for-byte one of the original's), and keeps the trial's metadata.
    assert check_bag(bag).complete, check_bag(bag).problems
    recovered_file, recovered_info = mcap_of(bag)
    recovered = messages_of(recovered_file)
    assert recovered.total() == readable == recovered_info['message_count']
    assert not recovered - everything                  # nothing the original did not hold
    if cut == 0.5:
        assert 0.2 * everything.total() < recovered.total() < everything.total()
    custom = recovered_info['custom_data']
    assert custom['trial.strategy'] == 'velocity_planning'
    assert int(custom['recovery.lost_messages']) == lost
    assert (bag / 'metadata.damaged.yaml').is_file() and list(bag.glob('*.crashed.mcap'))


def test_trial_report_marks_a_truncated_and_a_recovered_trial(bags, tmp_path):
    base, _ = bags
    none = by_strategy(base, 'none')
    truncated = cut_copy(by_strategy(base, 'velocity_planning'), tmp_path, 0.5)
    result = subprocess.run(['trial_report', str(none), str(truncated), '--output', str(tmp_path / 'report')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    report = (tmp_path / 'report' / 'report.md').read_text()
    assert 'velocity_planning [truncated]' in result.stdout and 'velocity_planning [truncated]' in report
    assert 'lost span' in report and '## Warnings' in report
    summary = json.loads((tmp_path / 'report' / 'summary.json').read_text())
    flags = {t['strategy']: t['flags'] for t in summary['trials']}
    assert flags == {'none': [], 'velocity_planning': ['truncated']}
    # The same bag after trial_bag_recover: whole again, and marked recovered.
    subprocess.run(['trial_bag_recover', str(truncated)], check=True, capture_output=True, timeout=60)
    result = subprocess.run(['trial_report', str(none), str(truncated), '--output', str(tmp_path / 'again')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / 'again' / 'report.md').read_text()
    assert 'velocity_planning [recovered]' in report and 'lost span' in report, report[:3000]


def test_trial_report_groups_by_rig_and_warns_when_rigs_are_mixed(bags, tmp_path):
    base, heavy = bags
    none, light = by_strategy(base, 'none'), by_strategy(base, 'velocity_planning')
    heavy_cubic = by_strategy(heavy, 'velocity_planning')
    result = subprocess.run(['trial_report', str(none), str(light), str(heavy_cubic), '--output',
                             str(tmp_path / 'mixed')], capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'WARNING: the bags come from 2 different rigs' in result.stderr, result.stderr
    assert 'leg.hip_mass' in result.stderr and '9 vs' in result.stderr.replace('vs 9', '9 vs'), result.stderr
    summary = json.loads((tmp_path / 'mixed' / 'summary.json').read_text())
    ratios = [(t['strategy'], t['peak_force'], t['peak_force_vs_none']) for t in summary['trials']]
    (_, none_peak, _), (_, light_peak, light_ratio), (_, _, heavy_ratio) = ratios
    assert light_ratio == pytest.approx(light_peak / none_peak)     # same rig: compared
    assert heavy_ratio is None                                       # another rig: not against this none
    assert any('different rigs' in w for w in summary['warnings'])
    assert 'different rigs' in (tmp_path / 'mixed' / 'report.md').read_text()


@pytest.mark.parametrize('make, expected', [
    (lambda p: p / 'nowhere', 'no such file or folder'),
    (lambda p: (p / 'empty').mkdir() or p / 'empty', 'an empty folder: no metadata.yaml and no .mcap file'),
    (lambda p: (p / 'file.txt').write_text('x') and p / 'file.txt', 'a file, not a bag folder'),
])
def test_trial_report_names_what_is_missing(tmp_path, make, expected):
    path = make(tmp_path)
    result = subprocess.run(['trial_report', str(path), '--output', str(tmp_path / 'out')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and expected in result.stderr, result.stderr
    assert 'Traceback' not in result.stderr and 'trial_bag_recover' not in result.stderr


def test_trial_report_on_a_run_folder_names_the_bags_in_it(bags, tmp_path):
    base, _ = bags
    run = base[0].parent
    result = subprocess.run(['trial_report', str(run), '--output', str(tmp_path / 'out')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and 'but it holds bags' in result.stderr, result.stderr


def test_a_bag_with_nothing_readable_is_named(bags, tmp_path):
    base, _ = bags
    bag = cut_copy(by_strategy(base, 'none'), tmp_path, 0.0)
    result = subprocess.run(['trial_report', str(bag), '--output', str(tmp_path / 'out')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and 'no message can be read' in result.stderr and 'empty file' in result.stderr, \
        result.stderr
    assert 'Traceback' not in result.stderr
