"""Node processes of a run: their environment, their start and stop, their ROS domains.

Used by drop_trial (production), the tests and the benchmarks alike. Every process gets an environment
that keeps DDS on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), its own ROS_DOMAIN_ID and a log
folder of the run. Every process started here is registered until it has exited, so a run that must stop
at once (a second Ctrl-C) can kill all of them and leave no orphan behind.
"""
from __future__ import annotations

import errno
import fcntl
import glob
import os
import signal
import shutil
import subprocess
import sys
import tempfile
import threading
from typing import Iterable, Sequence

# Fast DDS's default ports: domain d uses 7400 + 250 d + offsets; its shared-memory port files are
# named after those ports. 232 is the last domain whose ports stay below 65535.
MAX_DOMAIN_ID = 232
_PORT_BASE, _DOMAIN_GAIN, _PORTS_PER_DOMAIN = 7400, 250, 250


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


_live: set['NodeProcess'] = set()
_live_lock = threading.Lock()


# setpriv sets the parent-death signal and execs the node (same pid, nothing stays between them). The
# signal is tied to the starting *thread*: drop_trial starts nodes from its pool's threads, which live
# for the whole run.
_DIE_WITH_PARENT = ('setpriv', '--pdeathsig', 'TERM', '--') if shutil.which('setpriv') else ()


class NodeProcess:
    """A node started as its own process (its console script), output captured to a log file.

    The process gets a session of its own (a terminal's Ctrl-C reaches only the run that started it,
    which stops its nodes in order); ``kill_all`` ends every one still running. And it gets SIGTERM
    when the thread that started it dies (``setpriv --pdeathsig``, util-linux): a supervisor killed
    with SIGKILL (a test's timeout, the OOM killer) cannot stop its nodes, and in a session of their
    own they would otherwise run on under PID 1, stepping and recording.
    """

    def __init__(self, command: Sequence[str], env: dict, log_path: str | os.PathLike):
        self.command = list(command)
        self.log_path = str(log_path)
        self._log = open(self.log_path, 'wb')
        self._signalled = False
        try:
            self.process = subprocess.Popen([*_DIE_WITH_PARENT, *self.command], env=env, stdout=self._log,
                                            stderr=subprocess.STDOUT, start_new_session=True)
        except BaseException:
            self._log.close()
            raise
        with _live_lock:
            _live.add(self)

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self):
        code = self.process.poll()
        if code is not None:
            self._forget()
        return code

    def output(self) -> str:
        """Everything the process wrote so far (also after ``stop``)."""
        if not self._log.closed:
            self._log.flush()
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()

    def send(self, sig: int) -> None:
        if self.process.poll() is None:
            os.kill(self.process.pid, sig)
            if sig in (signal.SIGINT, signal.SIGTERM):
                self._signalled = True

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal (once: a second SIGINT would interrupt the node's own clean shutdown), wait, and
        kill if it does not exit in time; returns the exit code."""
        if self.process.poll() is None:
            if not self._signalled:
                self.send(sig)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()
        self._forget()
        return self.process.returncode

    def kill(self) -> None:
        """SIGKILL the node and anything it started in its session."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        self._forget()

    def _forget(self) -> None:
        with _live_lock:
            _live.discard(self)


def live_processes() -> list[NodeProcess]:
    with _live_lock:
        return list(_live)


def kill_all() -> int:
    """SIGKILL every node process still running; returns how many there were."""
    processes = live_processes()
    for process in processes:
        process.kill()
    return len(processes)


def clean_shared_memory() -> None:
    """Remove Fast DDS shared-memory segments that no live process holds (``fastdds shm clean``)."""
    subprocess.run(['fastdds', 'shm', 'clean'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=False)


def shared_memory_port_files(domain_id: int, shm_dir: str = '/dev/shm') -> list[str]:
    """Fast DDS shared-memory port files (and their locks) of ``domain_id``'s ports."""
    first = _PORT_BASE + _DOMAIN_GAIN * domain_id
    found = []
    for path in glob.glob(os.path.join(shm_dir, '*fastrtps_port*')):
        digits = ''.join(c for c in os.path.basename(path).split('port', 1)[1] if c.isdigit())
        if digits and first <= int(digits) < first + _PORTS_PER_DOMAIN:
            found.append(path)
    return sorted(found)


def stale_port_files(domain_id: int, shm_dir: str = '/dev/shm') -> list[str]:
    """``domain_id``'s Fast DDS shared-memory port files that no live process holds (their ``_el``/``_sl``
    lock is free or gone; ``fastdds shm clean`` keeps a port whose lock file went missing forever)."""
    ports: dict[str, list[str]] = {}
    for path in shared_memory_port_files(domain_id, shm_dir):
        digits = ''.join(c for c in os.path.basename(path).split('port', 1)[1] if c.isdigit())
        ports.setdefault(digits, []).append(path)
    return [path for paths in ports.values()
            if not any(_is_locked(p) for p in paths if p.endswith(('_el', '_sl'))) for path in paths]


def clean_domain_shared_memory(domain_ids: Iterable[int], shm_dir: str = '/dev/shm') -> list[str]:
    """Remove the stale port files of ``domain_ids``, then the zombie segments (``fastdds shm clean``:
    segments carry no domain; it removes only those no live process holds). Returns the files removed."""
    removed = []
    for domain_id in domain_ids:
        for path in stale_port_files(domain_id, shm_dir):
            try:
                os.unlink(path)
                removed.append(path)
            except FileNotFoundError:
                pass
    clean_shared_memory()
    return removed


def _is_locked(path: str) -> bool:
    try:
        with open(path, 'rb') as stream:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(stream, fcntl.LOCK_UN)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False


# --- ROS domains ---------------------------------------------------------------------------------
def runtime_dir() -> str:
    """Where runs on this machine leave their domain locks ($XDG_RUNTIME_DIR, else the temp dir)."""
    base = os.environ.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()
    path = os.path.join(base, f'leg_ros_domains-{os.getuid()}')
    os.makedirs(path, mode=0o700, exist_ok=True)
    return path


class DomainLease:
    """ROS domain ids held for this process: one lock file per id (``flock``), released by ``release``
    or by the process's exit (the kernel drops the lock: a killed run never blocks a domain)."""

    def __init__(self, domain_ids: list[int], files: list):
        self.domain_ids = domain_ids
        self._files = files

    def release(self) -> None:
        for stream in self._files:
            stream.close()
        self._files = []

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


class NoFreeDomain(RuntimeError):
    pass


def lease_domains(count: int, candidates: Iterable[int], lock_dir: str | None = None) -> DomainLease:
    """The first ``count`` ids of ``candidates`` that no other run holds, locked for this process."""
    lock_dir = lock_dir or runtime_dir()
    ids, files = [], []
    for domain_id in candidates:
        if len(ids) == count:
            break
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            continue
        stream = open(os.path.join(lock_dir, f'domain-{domain_id}.lock'), 'a+')
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            stream.close()
            if error.errno in (errno.EAGAIN, errno.EACCES):
                continue
            raise
        stream.seek(0)
        stream.truncate()
        stream.write(f'{os.getpid()}\n')
        stream.flush()
        ids.append(domain_id)
        files.append(stream)
    if len(ids) < count:
        for stream in files:
            stream.close()
        raise NoFreeDomain(f'only {len(ids)} of {count} ROS domains free in {lock_dir}')
    return DomainLease(ids, files)
