"""The report's figures: the touchdown transient zoomed, the plan told apart from the measurement."""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_analysis import synthetic  # noqa: E402

from leg_drop_trials import figures  # noqa: E402
from leg_drop_trials.analysis import Series, analyse  # noqa: E402


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the functions close (inspected instead of the PNG pixels)."""
    closed = []
    monkeypatch.setattr(figures.plt, 'close', closed.append)
    return closed


def _trials():
    trials = [synthetic('none'), synthetic('sigmoid')]
    for data in trials:
        t = data.joint_effort.t
        data.plan = Series(t, np.where(t >= 0.2, -1.4 * (1 - np.clip((t - 0.2) / 0.3, 0, 1)), 0.0))
    return trials, [analyse(d) for d in trials]


def test_knee_torque_has_a_zoomed_panel_of_the_first_20_ms(tmp_path, drawn):
    trials, metrics = _trials()
    figures.knee_torque_figure(tmp_path / 'k.png', trials, metrics)
    (figure,) = drawn
    main = figure.axes[0]
    (inset,) = main.child_axes
    assert inset.get_xlim() == pytest.approx(figures.ZOOM_MS)
    assert len(inset.get_lines()) == len(trials)
    for line in inset.get_lines():
        assert max(line.get_xdata()) <= 20.0 and len(line.get_xdata()) >= 20   # 1 kHz: >= 20 samples
    assert os.path.getsize(tmp_path / 'k.png') > 5000


def test_planned_velocity_is_drawn_apart_from_the_measured(tmp_path, drawn):
    trials, metrics = _trials()
    figures.hip_velocity_figure(tmp_path / 'v.png', trials, metrics)
    (figure,) = drawn
    axes = figure.axes[0]
    measured = [line for line in axes.get_lines() if line.get_label() in ('none', 'sigmoid')]
    planned = [line for line in axes.get_lines() if line.get_marker() == 'o']
    assert len(measured) == len(planned) == len(trials)
    assert all(line.get_marker() in ('None', None, '') for line in measured)
    assert all(line.get_linestyle() == 'None' for line in planned)      # circles, no line
    assert all(line.get_linestyle() != 'None' for line in measured)
    labels = [text.get_text() for text in axes.get_legend().get_texts()]
    assert 'planned S(t)' in labels and 'none' in labels
