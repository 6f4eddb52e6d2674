"""Shared helpers of the benchmark scripts: percentiles and the results files in bench/results/."""
from __future__ import annotations

import contextlib
import datetime
import json
import os
import platform
import subprocess
import sys

import numpy as np

RESULTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results')


def latency_stats(values_ms) -> dict:
    values = np.asarray(values_ms, dtype=float)
    if values.size == 0:
        return {'p50_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan'), 'n': 0}
    return {'p50_ms': float(np.percentile(values, 50)), 'p99_ms': float(np.percentile(values, 99)),
            'max_ms': float(values.max()), 'mean_ms': float(values.mean()), 'n': int(values.size)}


def _revision() -> str:
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
                              cwd=os.path.dirname(RESULTS_DIR), check=False).stdout.strip()
    except OSError:
        return ''


def write_report(name: str, markdown: str, data) -> str:
    """Write bench/results/<name>.md (the text as given) and <name>.json; returns the Markdown path."""
    os.makedirs(RESULTS_DIR, exist_ok=True)
    with open(os.path.join(RESULTS_DIR, name + '.json'), 'w', encoding='utf-8') as stream:
        json.dump(data, stream, indent=2)
        stream.write('\n')
    path = os.path.join(RESULTS_DIR, name + '.md')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(markdown if markdown.endswith('\n') else markdown + '\n')
    return path


def write_results(name: str, title: str, columns: list[str], rows: list[dict], notes: str = '',
                  extra: dict | None = None) -> str:
    """Write a table to bench/results/<name>.json and .md (``extra`` keys go into the JSON too);
    returns the Markdown path."""
    meta = {'date_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
            'git_revision': _revision(), 'machine': f'{platform.machine()}, {os.cpu_count()} cores',
            'python': platform.python_version(), 'command': notes}

    def cell(value):
        return f'{value:.3f}' if isinstance(value, float) else str(value)
    lines = [f'# {title}', '', f"{meta['date_utc']}, revision {meta['git_revision']}, {meta['machine']}",
             '', f'Command: `{notes}`', '', '| ' + ' | '.join(columns) + ' |',
             '|' + '---|' * len(columns)]
    lines += ['| ' + ' | '.join(cell(row.get(c, '')) for c in columns) + ' |' for row in rows]
    return write_report(name, '\n'.join(lines), {'title': title, 'meta': meta, 'rows': rows, **(extra or {})})


def load_average() -> str:
    """The 1/5/15-minute load averages (the machine is shared: every figure says its load)."""
    return ' / '.join(f'{value:.2f}' for value in os.getloadavg())


def die_with_parent() -> None:
    """In a child: the kernel kills it when its parent dies (a pool worker, a busy loop)."""
    import ctypes
    import signal
    ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))      # 1 = PR_SET_PDEATHSIG


@contextlib.contextmanager
def busy_load():
    """A CPU load for the block: one busy-looping process pinned to each core, at normal priority."""
    processes = []
    try:
        for cpu in sorted(os.sched_getaffinity(0)):
            code = f'import os\nos.sched_setaffinity(0, {{{cpu}}})\nwhile True:\n    pass\n'
            # PR_SET_PDEATHSIG: a busy loop dies with the benchmark, also when that is killed outright.
            processes.append(subprocess.Popen([sys.executable, '-c', code], preexec_fn=die_with_parent))
        yield processes
    finally:
        for process in processes:
            process.kill()
            process.wait()
