"""Trial metadata stored in the bag (metadata.yaml custom_data and the latched metadata topic)."""
from __future__ import annotations

import datetime as _dt
import json
import os
import subprocess


def git_revision(directory: str | os.PathLike | None = None) -> str:
    """``git describe --always --dirty`` of the working tree the trial runs from; 'unknown' outside one."""
    try:
        result = subprocess.run(['git', 'describe', '--always', '--dirty', '--abbrev=12'],
                                cwd=directory or os.getcwd(), capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return result.stdout.strip() if result.returncode == 0 and result.stdout.strip() else 'unknown'


# Written into the installed package at build time (setup.py): the revision the package set was
# installed from, so a recorder started anywhere (not in the source tree) still names it.
INSTALL_REVISION_FILE = 'install_revision.txt'


def installed_revision() -> str:
    """The git revision the installed packages were built from: the stamp setup.py wrote at install time,
    else (a symlink/develop install runs the source itself) ``git describe`` of this module's folder,
    else that of the working directory, else 'unknown'."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        with open(os.path.join(here, INSTALL_REVISION_FILE), encoding='utf-8') as stream:
            stamp = stream.read().strip()
        if stamp and stamp != 'unknown':
            return stamp
    except OSError:
        pass
    revision = git_revision(here) if 'site-packages' not in here.split(os.sep) else 'unknown'
    return revision if revision != 'unknown' else git_revision()


def trial_custom_data(strategy: str, drop_height: float, description: str = '',
                      parameters: dict | None = None, extra: dict | None = None,
                      now: _dt.datetime | None = None) -> dict[str, str]:
    """custom_data entries (all strings, rosbag2's format): ``trial.*`` keys, parameters as JSON."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    data = {
        'trial.strategy': strategy,
        'trial.drop_height_m': repr(float(drop_height)),
        'trial.date_utc': now.astimezone(_dt.timezone.utc).isoformat(timespec='milliseconds'),
        'trial.git_revision': installed_revision(),
        'trial.description': description,
        'trial.parameters': json.dumps(parameters or {}, sort_keys=True),
    }
    for key, value in (extra or {}).items():
        data[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return data


def load_metadata_file(path: str) -> dict:
    if not path:
        return {}
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def decode_custom_data(custom: dict[str, str] | None) -> dict:
    """custom_data back to values (parameters parsed from JSON); tolerant of bags from other recorders."""
    custom = dict(custom or {})
    out: dict = {'strategy': custom.get('trial.strategy'), 'date_utc': custom.get('trial.date_utc'),
                 'git_revision': custom.get('trial.git_revision'),
                 'description': custom.get('trial.description', '')}
    try:
        out['drop_height'] = float(custom['trial.drop_height_m'])
    except (KeyError, ValueError):
        out['drop_height'] = None
    try:
        out['clock_ticks_lost'] = int(custom['recorder.clock_ticks_lost'])
        out['clock_max_gap_ms'] = float(custom.get('recorder.clock_max_gap_ms', 'nan'))
    except (KeyError, ValueError):
        out['clock_ticks_lost'] = None
    try:
        out['parameters'] = json.loads(custom.get('trial.parameters', '{}'))
    except ValueError:
        out['parameters'] = {}
    return out
