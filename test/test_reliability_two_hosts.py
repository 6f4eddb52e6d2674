"""Two hosts: the sim bridge in one network namespace, driver + controller + recorder in another,
DDS only over the veth pair between them; the trial gives the same peak force as on one host,
with each of the three discovery set-ups docs/reliability.md gives for two real
machines. Runs scripts/two_host_trial --compare (needs root for ip netns, as scripts/test has)."""
from __future__ import annotations

import json
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize('discovery', ['subnet', 'static-peers', 'server'])
def test_two_host_trial_matches_one_host(tmp_path, node_env, discovery):
    assert os.geteuid() == 0, 'scripts/two_host_trial needs root (ip netns); scripts/test runs as root'
    output = tmp_path / 'two_host'
    result = subprocess.run([os.path.join(ROOT, 'scripts', 'two_host_trial'), '--compare', '--output', str(output),
                             '--discovery', discovery,
                             '--strategies', 'velocity_planning', '--mode', 'nodes', '--duration', '0.6',
                             '--domain-base', node_env['ROS_DOMAIN_ID']],
                            env=node_env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    summary = json.loads((output / 'two_host.json').read_text())
    assert summary['discovery'] == discovery
    # The data really crossed the link: the bridge sent its 1 kHz streams over the veth.
    assert summary['veth_bytes_sim_sent'] > 500_000 and summary['veth_bytes_sim_received'] > 50_000, summary
    (key, difference), = summary['relative_difference'].items()
    assert abs(difference) < 0.01, summary          # lockstep: the same trial, within 1 %
    assert summary['one_host'][key] > 0
    # Both namespaces are gone afterwards.
    names = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    assert not any(ns in names for ns in summary['namespaces']), names
