"""PyBullet's C-level banners stay out of the rig's output (a node's log, a pipe)."""
from __future__ import annotations

import subprocess
import sys

SCRIPT = """
from leg_sim_bridge.rig import DropRig
rig = DropRig.from_config()
rig.step('velocity', (0.0, 0.0))
print('stepped', flush=True)
"""


def test_no_banner_on_stdout():
    result = subprocess.run([sys.executable, '-c', SCRIPT], capture_output=True, text=True, timeout=120,
                            check=True)
    assert result.stdout == 'stepped\n', result.stdout
    assert 'argv[0]' not in result.stderr and 'build time' not in result.stderr
