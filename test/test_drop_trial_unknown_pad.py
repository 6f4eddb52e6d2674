"""drop_trial through every process on a pad the controller is not told: the sim's contact is 3 x stiffer
than the stiffness buffer_controller.yaml assumes. The stopping guidance (no pad model) keeps its lead
over the paper's cubic and the foot never leaves the ground after touchdown."""
from __future__ import annotations

import json
import subprocess

import yaml


def test_stopping_guidance_beats_the_cubic_on_a_3x_stiffer_pad_without_airborne_time(tmp_path):
    from leg_common.params_file import config_path
    from leg_common.processes import clean_shared_memory, ros_env
    from leg_common.testing import next_domain_id

    told = yaml.safe_load(open(config_path('buffer_controller.yaml'), encoding='utf-8'))[
        'buffer_controller']['ros__parameters']['min_peak_force']['contact_stiffness']
    params = tmp_path / 'stiff_pad.yaml'
    params.write_text(yaml.safe_dump({'leg_sim_bridge': {'ros__parameters': {
        'contact': {'stiffness': 3.0 * told}}}}))
    domain = next_domain_id()
    next_domain_id()
    env = ros_env(domain, tmp_path / 'ros_log')
    result = subprocess.run(
        ['drop_trial', '--mode', 'nodes', '--strategies', 'velocity_planning,stopping_guidance', '--jobs', '1',
         '--domain-base', str(domain), '--output', str(tmp_path), '--params-file', str(params)],
        env=env, capture_output=True, text=True, timeout=400)
    clean_shared_memory()
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    run_dir = next(tmp_path.glob('*_drop_trial'))
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['run']['mode'] == 'nodes'
    trials = {t['strategy']: t for t in summary['trials']}
    cubic, guidance = trials['velocity_planning'], trials['stopping_guidance']
    # In-process on this pad: 0.694 x the cubic (1191 N); the node set must keep a clear lead.
    assert guidance['peak_force'] <= 0.8 * cubic['peak_force'], (guidance['peak_force'], cubic['peak_force'])
    assert guidance['airborne_time'] == 0.0
    assert not guidance['false_trigger']
