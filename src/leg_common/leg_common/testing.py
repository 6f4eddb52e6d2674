"""Support for tests and benchmarks that start real node processes.

Every process gets an environment that keeps DDS on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST),
its own ROS_DOMAIN_ID and a log folder of the run. ``scripts/test`` additionally runs everything in a
loopback-only network namespace.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from typing import Callable, Sequence

# Domain ids 1..100 for tests; each pytest process starts at an offset from its pid so two test runs
# on one machine (two developers, CI and a developer) do not share a domain even outside a netns.
_DOMAIN_BASE = 1 + (os.getpid() * 7) % 100
_domain_counter = itertools.count()


def next_domain_id() -> int:
    return 1 + (_DOMAIN_BASE + next(_domain_counter)) % 100


def ros_env(domain_id: int, log_dir: str | os.PathLike, extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.update({
        'ROS_DOMAIN_ID': str(domain_id),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        'ROS_LOG_DIR': str(log_dir),
        'PYTHONUNBUFFERED': '1',
    })
    env.setdefault('HOME', str(log_dir))
    venv_bin = os.path.dirname(sys.executable)
    # The venv's console scripts must be found; if PATH has them already, keep its order, so a
    # wrapper folder in front (scripts/two_host_trial puts a node into another netns) still wins.
    if venv_bin not in env.get('PATH', '').split(os.pathsep):
        env['PATH'] = venv_bin + os.pathsep + env.get('PATH', '')
    prefix = os.path.dirname(venv_bin)
    if prefix not in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        env['AMENT_PREFIX_PATH'] = prefix + (os.pathsep + env['AMENT_PREFIX_PATH']
                                             if env.get('AMENT_PREFIX_PATH') else '')
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' not in env:
        profile = discovery_profile()
        if profile:
            env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    env.update(extra or {})
    return env


def discovery_profile() -> str | None:
    """The installed config/dds/fastdds_discovery.xml (faster DDS discovery), if it is there."""
    from .params_file import config_dir
    try:
        path = os.path.join(config_dir(), 'dds', 'fastdds_discovery.xml')
    except Exception:  # noqa: BLE001 - no ament index: run without it
        return None
    return path if os.path.isfile(path) else None


class NodeProcess:
    """A node started as its own process (its console script), output captured to a log file."""

    def __init__(self, command: Sequence[str], env: dict, log_path: str | os.PathLike):
        self.command = list(command)
        self.log_path = str(log_path)
        self._log = open(self.log_path, 'wb')
        self.process = subprocess.Popen(self.command, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self):
        return self.process.poll()

    def output(self) -> str:
        self._log.flush()
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()

    def send(self, sig: int) -> None:
        if self.process.poll() is None:
            os.kill(self.process.pid, sig)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal, wait, and kill if it does not exit in time; returns the exit code."""
        if self.process.poll() is None:
            self.send(sig)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        self._log.close()
        return self.process.returncode


def wait_until(predicate: Callable[[], bool], timeout: float, spin: Callable[[], None] | None = None,
               period: float = 0.01) -> bool:
    """Poll ``predicate`` (spinning ``spin`` in between) until true or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(period)
    return predicate()


def clean_shared_memory() -> None:
    """Remove Fast DDS shared-memory segments left by killed processes."""
    subprocess.run(['fastdds', 'shm', 'clean'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=False)
