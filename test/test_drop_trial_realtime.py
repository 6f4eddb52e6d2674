"""drop_trial --timing realtime: the physics on the wall clock, the loop (leg_buffer_stack) keeping up
as it can. Functional, not a timing test (the strict figures are bench/drop_trial_realtime.py's): the
buffer engaged after the touchdown and the cubic's peak is below 0.6 x the unbuffered one; the report
carries the loop figures of every trial. The wall clock paces the physics at a quarter of real time
(``realtime_factor: 0.25``): CI machines are shared, and this test checks the realtime path (no lockstep,
the physics never waits for the loop), not the machine's speed."""
from __future__ import annotations

import json
import os
import subprocess


def test_realtime_trial_buffers_the_landing(tmp_path):
    from leg_common.processes import clean_shared_memory, ros_env
    from leg_common.testing import next_domain_id

    domain = next_domain_id()
    env = ros_env(domain, tmp_path / 'ros_log')
    params = tmp_path / 'quarter_speed.yaml'
    params.write_text('leg_sim_bridge:\n  ros__parameters:\n    realtime_factor: 0.25\n')
    result = subprocess.run(
        ['drop_trial', '--strategies', 'none,velocity_planning', '--timing', 'realtime', '--loop', 'stack',
         '--domain-base', str(domain), '--output', str(tmp_path), '--params-file', str(params)], env=env, capture_output=True, text=True,
        timeout=400)
    clean_shared_memory()
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    run, = tmp_path.glob('*_drop_trial')
    summary = json.loads((run / 'summary.json').read_text())
    peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
    loop = {entry['trial'].split()[0]: entry for entry in summary['loop']}
    assert all(entry['timing'] == 'realtime' for entry in loop.values())
    cubic = loop['velocity_planning']
    assert cubic['engage_ms'] is not None and cubic['engage_ms'] >= 0.0, cubic
    # The bridge's own count: the buffer acted from a step after the touchdown sample (1 when that
    # sample's answer made the next step), and every step since the release was counted as answered
    # in time or not.
    assert cubic['applied_steps'] is not None and cubic['applied_steps'] >= 1, cubic
    assert cubic['answers_in_step'] is not None and cubic['answers_missed_step'] is not None, cubic
    assert cubic['answers_in_step'] + cubic['answers_missed_step'] >= 1000, cubic   # >= 1 s of steps
    assert peaks['velocity_planning'] < 0.6 * peaks['none'], (peaks, cubic)
    report = (run / 'report.md').read_text()
    assert '## Loop timing' in report and 'touchdown -> buffer' in report
    # The loop off the bridge's core by default (--pin-loop): leg_buffer_stack on the last CPU.
    stack_logs = ''.join(p.read_text() for p in run.glob('logs/*/leg_buffer_stack.log'))
    applied = [line for line in stack_logs.splitlines() if 'real-time options applied' in line]
    assert len(applied) == 2, stack_logs[-2000:]
    pinned = len(os.sched_getaffinity(0)) >= 2
    assert all(('cpu, ' in line.split('applied:')[1]) == pinned for line in applied), applied
