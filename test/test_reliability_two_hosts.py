"""Two hosts: the sim bridge in one network namespace, the loop (leg_buffer_stack) + recorder in another,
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


def test_a_killed_two_host_trial_leaves_no_process(tmp_path, node_env):
    """SIGKILL to scripts/two_host_trial (what pytest's subprocess.run does on an interrupt) runs no EXIT
    trap: the discovery server and drop_trial must still go with it (parent-death signals), drop_trial
    stopping its nodes. Before, the server and drop_trial with its four nodes kept running."""
    import signal
    import time
    assert os.geteuid() == 0, 'scripts/two_host_trial needs root (ip netns); scripts/test runs as root'
    output = tmp_path / 'killed'
    process = subprocess.Popen([os.path.join(ROOT, 'scripts', 'two_host_trial'), '--output', str(output),
                                '--discovery', 'server', '--strategies', 'velocity_planning', '--duration', '5',
                                '--domain-base', node_env['ROS_DOMAIN_ID']],
                               env=node_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    tag = f'lg{process.pid}'
    namespaces = (f'{tag}sim', f'{tag}ctl')

    def left() -> list[str]:
        """The processes still running in the script's two namespaces."""
        return [pid for ns in namespaces
                for pid in subprocess.run(['ip', 'netns', 'pids', ns], capture_output=True, text=True).stdout.split()]

    try:
        lines = []
        for line in process.stdout:                 # the nodes are being started: everything runs
            lines.append(line)
            if 'starting nodes' in line:
                break
        assert any('starting nodes' in line for line in lines), ''.join(lines)
        time.sleep(3.0)
        assert left(), 'nothing ran in the namespaces before the kill'
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        deadline = time.monotonic() + 40.0          # drop_trial stops its nodes (the recorder drains)
        while left() and time.monotonic() < deadline:
            time.sleep(0.5)
        remaining = left()
        commands = [open(f'/proc/{pid}/cmdline', 'rb').read().replace(b'\0', b' ').decode()[:120]
                    for pid in remaining if os.path.exists(f'/proc/{pid}/cmdline')]
        assert not remaining, commands
    finally:
        if process.poll() is None:
            process.kill()
        # What the script's EXIT trap would have done: whatever is left killed, the namespaces deleted.
        for pid in left():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass
        for ns in namespaces:
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
