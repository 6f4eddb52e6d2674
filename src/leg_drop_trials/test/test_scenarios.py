"""Scenario files: expansion from the seed, bad entries named, and the sweep on a pool and on Dask."""
from __future__ import annotations

import csv
import json

import pytest
import yaml

from leg_drop_trials.scenarios import ScenarioFileError, load_scenarios, run_sweep

SMALL = {
    'seed': 3, 'count': 3, 'strategies': ['none', 'velocity_planning'], 'duration': 0.45,
    'params': {'leg_sim_bridge': {'ros__parameters': {'actuator': {'model': 'datasheet'}}}},
    'scenarios': [{'name': 'heavy_hip', 'drop_height': 0.08,
                   'params': {'/**': {'ros__parameters': {'leg': {'hip_mass': 11.0}}}}}],
    'ranges': [{'key': 'drop_height', 'uniform': [0.05, 0.2]},
               {'key': '/**:leg.hip_mass', 'uniform': [5.0, 12.0]},
               {'key': 'leg_sim_bridge:terrain', 'terrain': ['concrete', 'forest_soil']},
               {'key': 'leg_sim_bridge:delay.steps', 'integers': [0, 3], 'list': True}],
}


def write(tmp_path, doc, name='sweep.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_random_scenarios_are_the_seeds_and_within_their_ranges(tmp_path):
    a = load_scenarios(write(tmp_path, SMALL))
    b = load_scenarios(write(tmp_path, SMALL, 'again.yaml'))
    assert [s.drawn for s in a.scenarios] == [s.drawn for s in b.scenarios]
    other = load_scenarios(write(tmp_path, {**SMALL, 'seed': 4}, 'other.yaml'))
    assert [s.drawn for s in other.scenarios] != [s.drawn for s in a.scenarios]
    # A held-out draw of the same file (the benchmarks' --seed) is the other seed's set, name for name.
    held_out = load_scenarios(write(tmp_path, SMALL, 'held_out.yaml'), seed=4)
    assert held_out.seed == 4 and [s.drawn for s in held_out.scenarios] == [s.drawn for s in other.scenarios]
    assert len(a.scenarios) == 4 and a.scenarios[0].name == 'heavy_hip'
    for s in a.scenarios[1:]:
        assert 0.05 <= s.drop_height <= 0.2 and s.drawn['terrain'] in ('concrete', 'forest_soil')
        sim = s.overlay['leg_sim_bridge']['ros__parameters']
        assert sim['actuator']['model'] == 'datasheet'           # the common overlay stays
        assert sim['delay']['steps'][0] in range(4)
        assert 5.0 <= s.overlay['/**']['ros__parameters']['leg']['hip_mass'] <= 12.0
    assert a.scenarios[0].overlay['/**']['ros__parameters']['leg']['hip_mass'] == 11.0
    # Each scenario's overlay holds its own draws (not the last scenario's, through a shared dict).
    for s in a.scenarios[1:]:
        sim = s.overlay['leg_sim_bridge']['ros__parameters']
        assert s.overlay['/**']['ros__parameters']['leg']['hip_mass'] == s.drawn['leg.hip_mass']
        assert sim['contact']['stiffness'] == s.drawn['contact.stiffness']
        assert sim['delay']['steps'] == [s.drawn['delay.steps']]


@pytest.mark.parametrize('change, message', [
    ({'ranges': [{'key': 'hip_mass', 'uniform': [1, 2]}]}, r"ranges\[0\].*node:parameter"),
    ({'ranges': [{'key': 'drop_height', 'uniform': [2, 1]}]}, r'ranges\[0\].*low <= high'),
    ({'ranges': [{'key': 'drop_height', 'normal': [1, 2]}]}, r'ranges\[0\].*exactly one of'),
    ({'ranges': [{'key': 'a:b', 'terrain': ['ice']}]}, r"ranges\[0\].*unknown terrain 'ice'"),
    ({'strategies': ['magic']}, "strategy 'magic' is unknown"),
    ({'colour': 'red'}, 'unknown key'),
])
def test_a_bad_scenario_file_is_refused_naming_the_entry(tmp_path, change, message):
    with pytest.raises(ScenarioFileError, match=message):
        load_scenarios(write(tmp_path, {**SMALL, **change}))


def test_the_sweep_gives_the_same_figures_on_a_process_pool_and_on_dask(tmp_path, monkeypatch):
    import distributed  # a pinned requirement: missing is a failure, not a skip
    monkeypatch.setenv('LEG_NO_PROGRESS', '1')
    path = write(tmp_path, SMALL)
    local = run_sweep(path, tmp_path / 'local', jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dask = run_sweep(path, tmp_path / 'dask', scheduler=client)
    assert len(local['rows']) == 8 and not any(r['error'] for r in local['rows'])
    keys = [k for k in local['rows'][0]]
    assert [[r.get(k) for k in keys] for r in local['rows']] == [[r.get(k) for k in keys] for r in dask['rows']]
    # what was written: one CSV row per trial, the summary per strategy, the figure
    with open(local['paths']['results'], newline='') as stream:
        assert len(list(csv.DictReader(stream))) == 8
    summary = json.loads(open(local['paths']['summary']).read())
    assert set(summary['per_strategy']) == {'none', 'velocity_planning'}
    vp = summary['per_strategy']['velocity_planning']
    assert vp['trials'] == 4 and vp['failed'] == 0 and vp['peak_force_vs_none']['max'] < 1.0
    assert (tmp_path / 'local' / 'robustness.png').stat().st_size > 10000
    # every scenario's params file is kept, to re-run one with drop_trial --params-file
    assert len(list((tmp_path / 'local' / 'scenarios').glob('*.yaml'))) == 4


def test_a_terminated_sweep_leaves_no_worker_behind(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    import psutil  # pulled in by distributed (pinned): missing is a failure, not a skip
    path = write(tmp_path, {**SMALL, 'count': 6, 'duration': 6.0})   # a task outlasts the wait
    env = {**os.environ, 'LEG_NO_PROGRESS': '1'}
    run = subprocess.Popen([sys.executable, '-c', 'from leg_drop_trials.drop_trial import main; main()',
                            '--scenarios', str(path), '--output', str(tmp_path / 'out'), '--jobs', '2'],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120.0
    while not list((tmp_path / 'out').glob('*/scenarios/*.yaml')) and time.monotonic() < deadline:
        time.sleep(0.1)
    children = psutil.Process(run.pid).children(recursive=True)
    assert children, 'the sweep started no worker'
    run.send_signal(signal.SIGTERM)
    output = run.communicate(timeout=60)[0].decode()
    assert run.returncode == 130, output
    gone, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, f'workers outlived the sweep: {alive}'
