"""leg_common.processes: node processes stopped with ONE signal, killed without orphans, and ROS domains
leased so that two runs on one machine never share one."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from leg_common.processes import (NodeProcess, kill_all, lease_domains, live_processes,
                                  shared_memory_port_files, stale_port_files)

# A stand-in node: counts the SIGINTs it gets while it takes 1 s to shut down (as a node's
# on_shutdown + destroy_node does), then prints the count.
SLOW_STOPPER = textwrap.dedent('''
    import signal, sys, time
    got = []
    signal.signal(signal.SIGINT, lambda *_: got.append(1))
    print('ready', flush=True)
    while not got:
        time.sleep(0.01)
    print('stopping', flush=True)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        time.sleep(0.01)
    print('sigints', len(got), flush=True)
''')


def wait_for(process, text, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in process.output():
            return
        time.sleep(0.02)
    raise AssertionError(f'{text!r} not in {process.output()!r}')


def test_a_node_stopped_after_a_signal_gets_that_one_signal_only(tmp_path):
    """drop_trial signals the loop nodes, then stops each: a second SIGINT would interrupt the node's
    own clean shutdown (KeyboardInterrupt inside destroy_node)."""
    process = NodeProcess([sys.executable, '-c', SLOW_STOPPER], dict(os.environ), tmp_path / 'node.log')
    wait_for(process, 'ready')
    process.send(signal.SIGINT)
    wait_for(process, 'stopping')       # the node is in its shutdown when stop() comes
    assert process.stop(signal.SIGINT, timeout=10.0) == 0
    assert 'sigints 1' in process.output(), process.output()


def test_kill_all_leaves_no_process_behind(tmp_path):
    stubborn = textwrap.dedent('''
        import signal, subprocess, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, '-c', 'import time, signal; '
                                  'signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)'])
        print('child', child.pid, flush=True)
        time.sleep(60)
    ''')
    processes = [NodeProcess([sys.executable, '-c', stubborn], dict(os.environ), tmp_path / f'{k}.log')
                 for k in range(2)]
    for process in processes:
        wait_for(process, 'child')
    children = [int(p.output().split()[1]) for p in processes]
    assert kill_all() == 2
    assert not live_processes()
    time.sleep(0.2)
    for pid in [p.pid for p in processes] + children:
        assert not os.path.exists(f'/proc/{pid}') or open(f'/proc/{pid}/stat').read().split()[2] == 'Z', pid


def test_two_runs_never_lease_the_same_domain(tmp_path):
    """Another process (another run) holds domain 150: a run asking from 150 gets the next free ones;
    the lock goes with the process that held it."""
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time; from leg_common.processes import lease_domains; '
         f'lease = lease_domains(1, [150], {str(tmp_path)!r}); print(lease.domain_ids, flush=True); '
         'time.sleep(60)'], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == '[150]'
        with lease_domains(2, range(150, 233), str(tmp_path)) as lease:
            assert lease.domain_ids == [151, 152]
    finally:
        holder.kill()
        holder.wait()
    with lease_domains(1, range(150, 233), str(tmp_path)) as lease:
        assert lease.domain_ids == [150]           # the holder died: its lock is gone with it


def test_shared_memory_port_files_of_a_domain(tmp_path):
    for name in ('fastrtps_port7411', 'fastrtps_port7411_el', 'sem.fastrtps_port7411_mutex',
                 'fastrtps_port7661', 'fastrtps_3f2a'):
        (tmp_path / name).write_text('')
    assert [os.path.basename(p) for p in shared_memory_port_files(0, str(tmp_path))] == [
        'fastrtps_port7411', 'fastrtps_port7411_el', 'sem.fastrtps_port7411_mutex']
    assert [os.path.basename(p) for p in shared_memory_port_files(1, str(tmp_path))] == ['fastrtps_port7661']


def test_stale_port_files_are_those_no_live_process_locks(tmp_path):
    import fcntl

    for name in ('fastrtps_port7411', 'fastrtps_port7411_el', 'fastrtps_port7413', 'fastrtps_port7413_el',
                 'fastrtps_port7415', 'sem.fastrtps_port7415_mutex'):
        (tmp_path / name).write_text('')
    with open(tmp_path / 'fastrtps_port7413_el', 'rb') as held:      # a live participant holds 7413
        fcntl.flock(held, fcntl.LOCK_EX)
        stale = [os.path.basename(p) for p in stale_port_files(0, str(tmp_path))]
    assert stale == ['fastrtps_port7411', 'fastrtps_port7411_el', 'fastrtps_port7415',
                     'sem.fastrtps_port7415_mutex']


def test_nodes_die_with_a_supervisor_killed_by_sigkill(tmp_path):
    """A supervisor that cannot stop its nodes (SIGKILL: a test's timeout, the OOM killer) takes them with
    it: they get SIGTERM instead of running on under PID 1."""
    pid_file = tmp_path / 'node.pid'
    supervisor = subprocess.Popen([sys.executable, '-c', textwrap.dedent(f'''
        import os, time
        from leg_common.processes import NodeProcess
        node = NodeProcess(['sleep', '120'], dict(os.environ), {str(tmp_path / 'node.log')!r})
        open({str(pid_file)!r}, 'w').write(str(node.pid))
        time.sleep(120)
    ''')])
    end = time.monotonic() + 20.0
    while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < end:
        time.sleep(0.05)
    node_pid = int(pid_file.read_text())
    os.kill(node_pid, 0)                      # running
    supervisor.kill()
    supervisor.wait()
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        try:
            os.kill(node_pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.kill(node_pid, signal.SIGKILL)
    raise AssertionError('the node outlived its SIGKILLed supervisor')
