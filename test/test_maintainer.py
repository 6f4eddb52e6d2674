"""The maintainer is set in one place (MAINTAINER) and written into every package by scripts/set-maintainer."""
from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / 'scripts' / 'set-maintainer'


def test_every_package_carries_the_maintainer_of_the_one_file():
    result = subprocess.run([sys.executable, str(SCRIPT), '--check'], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_setting_it_once_changes_every_package_and_check_catches_a_stray(tmp_path):
    for path in [ROOT / 'MAINTAINER', *ROOT.glob('src/*/package.xml'), *ROOT.glob('src/*/setup.py')]:
        target = tmp_path / path.relative_to(ROOT)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    (tmp_path / 'MAINTAINER').write_text('name: Jane Roe & team\nemail: leg@example.org\n')
    run = [sys.executable, str(SCRIPT), '--root', str(tmp_path)]
    assert subprocess.run([*run, '--check'], capture_output=True).returncode == 1     # all stale now
    assert subprocess.run(run, capture_output=True).returncode == 0
    assert subprocess.run([*run, '--check'], capture_output=True).returncode == 0
    packages = list(tmp_path.glob('src/*/package.xml'))
    assert len(packages) == len(list(ROOT.glob('src/*/package.xml'))) > 0
    for manifest in packages:
        maintainer = ET.parse(manifest).getroot().find('maintainer')
        assert (maintainer.text, maintainer.get('email')) == ('Jane Roe & team', 'leg@example.org')
        setup = (manifest.parent / 'setup.py').read_text()
        assert "maintainer='Jane Roe & team'" in setup and "maintainer_email='leg@example.org'" in setup
    stray = packages[0].parent / 'setup.py'
    stray.write_text(stray.read_text().replace("maintainer='Jane Roe & team'", "maintainer='Someone else'"))
    check = subprocess.run([*run, '--check'], capture_output=True, text=True)
    assert check.returncode == 1 and 'setup.py: maintainer differs' in check.stderr
