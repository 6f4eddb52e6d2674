"""Bounce, tangential force, torque split, impulse and false trigger on synthetic and real trials."""
import numpy as np
import pytest

from leg_drop_trials.analysis import Series, TrialData, analyse
from leg_drop_trials.landing_metrics import landing_metrics

DT = 0.001


def bouncing(phases):
    """Touchdown at 0.2 s, contact 10 ms, airborne 15 ms, contact again; knee torque 150 N m in the
    first 3 ms, then 40 N m for 0.3 s, then 0."""
    t = np.arange(0.0, 0.8, DT)
    force = np.where(((t >= 0.2) & (t < 0.21)) | (t >= 0.225), 300.0, 0.0)
    fx = np.where(t >= 0.2, 20.0, 0.0)
    fx[int(round(0.25 / DT))] = -75.0
    tau = np.zeros((len(t), 2))
    tau[(t >= 0.2) & (t < 0.203), 1] = -150.0
    tau[(t >= 0.203) & (t < 0.5), 1] = 40.0
    tau[(t >= 0.2) & (t < 0.5), 0] = 10.0
    q = np.zeros((len(t), 2))
    return TrialData(strategy='x', drop_height=0.1, mass=19.0, gravity=9.81, thigh_length=0.3,
                     shank_length=0.3, contact_force=Series(t, force), joint_position=Series(t, q),
                     joint_effort=Series(t, tau), phases=phases, contact_tangential=Series(t, fx))


def test_bounce_tangential_torque_split_and_impulse():
    data = bouncing([(0.0, 'FALLING'), (0.201, 'BUFFERING')])
    m = landing_metrics(data, 0.2, data.contact_tangential)
    assert m.airborne_time == pytest.approx(0.015, abs=1.5 * DT) and m.liftoff_count == 1
    assert m.peak_tangential_force == 75.0
    assert m.peak_knee_torque_first_5ms == 150.0 and m.peak_knee_torque_after_5ms == 40.0
    assert m.peak_hip_torque == 10.0
    assert m.knee_torque_impulse == pytest.approx(150.0 * 0.003 + 40.0 * 0.297, rel=0.02)
    assert m.false_trigger is False and m.trigger_lead == 0.0


def test_torque_burst_is_the_longest_stretch_above_the_bound():
    """Knee at 150 N m for 3 ms from the touchdown, 40 N m after; with peaks of 160 N m the bound is
    144 N m: one burst of 3 ms starting at the touchdown. A second, later 5 ms burst is the longest."""
    data = bouncing([(0.0, 'FALLING'), (0.201, 'BUFFERING')])
    m = landing_metrics(data, 0.2, peak_torque=(160.0, 160.0))
    assert m.longest_torque_burst == pytest.approx(0.003, abs=1e-9)
    assert m.torque_burst_start == pytest.approx(0.0, abs=1e-9)
    data.joint_effort.v[(data.joint_effort.t >= 0.3 - 1e-9) & (data.joint_effort.t < 0.305 - 1e-9), 0] = -150.0
    m = landing_metrics(data, 0.2, peak_torque=(160.0, 160.0))
    assert m.longest_torque_burst == pytest.approx(0.005, abs=1e-9)
    assert m.torque_burst_start == pytest.approx(0.1, abs=1e-9)
    # Exact in whole milliseconds: the robust bench counts bursts longer than 5 ms, and five samples
    # must not count as more than 5 ms through the rounding of float sample times.
    assert 1000.0 * m.longest_torque_burst == 5.0 and 1000.0 * m.torque_burst_start == 100.0
    assert landing_metrics(data, 0.2, peak_torque=(400.0, 400.0)).longest_torque_burst == 0.0
    assert landing_metrics(data, 0.2).longest_torque_burst is None


def test_a_buffer_started_in_the_air_is_a_false_trigger():
    data = bouncing([(0.0, 'FALLING'), (0.08, 'BUFFERING')])
    m = landing_metrics(data, 0.2)
    assert m.false_trigger is True and m.trigger_lead == pytest.approx(0.12)
    full = analyse(data)
    assert full.false_trigger and any('FALSE TRIGGER' in n for n in full.notes)


def test_no_touchdown_measures_nothing():
    m = landing_metrics(bouncing([]), None)
    assert m.airborne_time is None and m.false_trigger is None


@pytest.mark.parametrize('model', ['ideal', 'datasheet'])
@pytest.mark.parametrize('strategy', ['none', 'vmc', 'velocity_planning'])
def test_the_whole_trial_peak_never_goes_below_the_com_lower_bound(strategy, model, tmp_path):
    # The physical bound holds for the whole trial; the after-transient ratio is only secondary
    # (with the ideal motor the peak of none and vmc is in the transient, so it drops below 1 there).
    from leg_drop_trials.inprocess import run_trial
    overlay = tmp_path / 'actuator.yaml'
    overlay.write_text(f'leg_sim_bridge:\n  ros__parameters:\n    actuator:\n      model: {model}\n')
    m = analyse(run_trial(strategy, 0.1, [overlay], duration=0.6))
    assert m.ratio_to_com_bound >= 0.99
    if strategy in ('none', 'vmc') and model == 'ideal':
        assert m.ratio_to_com_bound_after_transient < 1.0
    assert m.airborne_time is not None and m.peak_tangential_force is not None
    assert m.false_trigger is False
