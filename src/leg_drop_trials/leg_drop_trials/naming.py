"""Trial folder names: ``<UTC date-time>_<strategy>_<height>mm``."""
from __future__ import annotations

import datetime as _dt
import os
import re

from leg_common.trial_bag import TrialExistsError, refuse_existing  # noqa: F401 (the names trials use)


def trial_name(strategy: str, drop_height: float, when: _dt.datetime | None = None) -> str:
    when = when or _dt.datetime.now(_dt.timezone.utc)
    stamp = when.astimezone(_dt.timezone.utc).strftime('%Y%m%dT%H%M%S') + f'{when.microsecond // 1000:03d}Z'
    safe = re.sub(r'[^A-Za-z0-9_-]+', '-', strategy).strip('-_') or 'unknown'
    return f'{stamp}_{safe}_{round(drop_height * 1000.0):d}mm'


def new_trial_path(output_dir: str | os.PathLike, strategy: str, drop_height: float,
                   when: _dt.datetime | None = None) -> str:
    path = os.path.join(os.fspath(output_dir), trial_name(strategy, drop_height, when))
    refuse_existing(path)
    return path


_NAME = re.compile(r'^(?P<stamp>\d{8}T\d{6}\d{3}Z)_(?P<strategy>.+)_(?P<height>\d+)mm$')


def parse_trial_name(name: str) -> dict:
    """``20261213T004426654Z_velocity_planning_100mm`` -> {'strategy': ..., 'drop_height': 0.1}; {} else."""
    match = _NAME.match(name)
    if not match:
        return {}
    return {'strategy': match['strategy'], 'drop_height': int(match['height']) / 1000.0,
            'stamp': match['stamp']}
