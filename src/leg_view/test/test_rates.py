"""leg_hz's statistics and leg_echo's text."""
from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from leg_view.rates import RateWindow, format_message, to_plain


def test_rate_window_figures():
    window = RateWindow(window=1.0)
    for k in range(201):                      # 200 Hz for 1 s, one late message
        window.add(k * 0.005 + (0.002 if k == 100 else 0.0))
    figures = window.figures()
    assert figures.count == 201 and window.total == 201
    assert figures.rate == pytest.approx(200.0)
    assert figures.min_period == pytest.approx(0.003) and figures.max_period == pytest.approx(0.007)
    assert figures.std_period > 0
    window.add(10.0)                           # the old ones leave the window
    assert window.figures().count == 1 and math.isnan(window.figures().mean_period)
    assert RateWindow(1.0).figures().line('/x') == '/x: 0 message(s)'
    assert figures.line('/x').startswith('/x: 200.0 Hz  period mean 5.000 ms')


def test_echo_text():
    message = WrenchStamped()
    message.header.frame_id = 'foot_load_cell'
    message.header.stamp.sec = 3
    message.wrench.force.z = 598.25
    text = format_message(to_plain(message))
    assert "frame_id: 'foot_load_cell'" in text
    assert '    z: 598.25' in text                # wrench > force > z, indented
    assert format_message(to_plain(message), 'wrench.force.z') == '598.25'
    joints = JointState(name=['hip_joint', 'knee_joint'], position=[-0.5, 1.0])
    assert "name: ['hip_joint', 'knee_joint']" in format_message(to_plain(joints))
    assert format_message(to_plain(joints), 'position.1') == '1.0'
    array = DiagnosticArray(status=[DiagnosticStatus(name='a', values=[KeyValue(key='k', value='v')])])
    text = format_message(to_plain(array))
    assert "- level: [0]" in text and "key: 'k'" in text
