"""How the loop kept up in a trial, from its bag (rosbags, no rclpy): the figures of a realtime trial.

In a realtime trial the physics does not wait, so the result depends on how fast the loop answered:

* ``engage_ms`` / ``engage_steps``: touchdown (first ground-truth contact) -> the first buffer command,
  in sim time, which the realtime bridge keeps on the wall clock (x ``realtime_factor``); a command's bag
  time is the step during which it was sent (the recorder's /clock map), so the resolution is one step.
  The first buffer command is the one the controller reports on its diagnostics (mode, values and the
  stamp of its trigger sample), found in the bag; bags without that report take the first non-zero
  command after the touchdown, which is a fall command where the strategy commands the fall (the
  stopping guidance's retraction) -- there the figure is not reported;
* ``answer_steps``: the trigger sample -> that command (0: answered in the sample's own step);
* ``late_samples`` / ``force_lateness_p99_ms``: /foot_force samples sent more than one step after the
  step they measure (bag time - header stamp);
* ``faults``: FAULT phases entered after the release (a stale input, an impossible one);
* ``rejected_force``: force samples the controller rejected from its reset to the end of BUFFERING
  (``drop_rejected_force`` on its diagnostics): such a trial missed a sample of the drop;
* ``unaligned_force``: force samples of the drop the controller acted on without its step's joint
  states / IMU (``drop_unaligned_force``: they had not come within ``input_alignment_wait``);
* ``step_jitter_*``, ``step_rate_hz``: the bridge's own report (its last before the end);
* ``applied_steps``: the bridge's count from the touchdown sample to the first sample that shows a
  buffer command acting (1 = the touchdown sample's own answer drove the next step, as in lockstep);
* ``answers_missed_step`` / ``answers_in_step``: from the same report, how many steps since the release
  found no answer to the sample before them (the loop's command received after that sample went out):
  such a step runs on the older command, so that answer acts a step late. The bag cannot show it --
  ``engage_ms`` counts from the step in which the first buffer command was *sent*, and with its answer
  missing the step it acts one step later.

``rig_kept_pace`` is the validity bound of a realtime trial: the bridge's p99 step lateness at most
``JITTER_BOUND_MS`` and its step rate at least ``RATE_BOUND`` of the nominal rate. A trial outside it
measured the machine, not the loop, and is reported invalid; a late controller is never a reason. In
lockstep the buffer must engage on the touchdown step itself: later means commands were in flight.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

JITTER_BOUND_MS = 2.0        # [ms] the bridge's p99 step lateness: two steps at 1 kHz
RATE_BOUND = 0.95            # fraction of the nominal step rate the bridge must have kept
LATE_AFTER_STEPS = 1.5       # a sample sent later than this many steps after its stamp is late


@dataclass
class LoopFigures:
    bag: str
    timing: str = 'lockstep'
    touchdown_time: float | None = None
    engage_ms: float | None = None
    engage_steps: int | None = None
    # The controller's trigger sample -> its first buffer command in the bag (0: answered in that
    # sample's step; None without the controller's report): the loop's part of engage_steps, the rest
    # being the detection's (a first contact sample under the force threshold).
    answer_steps: int | None = None
    samples: int = 0
    late_samples: int = 0
    force_lateness_p50_ms: float | None = None
    force_lateness_p99_ms: float | None = None
    faults: int = 0
    rejected_force: int | None = None
    unaligned_force: int | None = None     # force samples acted on without their step's joint states / IMU
    step_jitter_p50_ms: float | None = None
    step_jitter_p99_ms: float | None = None
    step_jitter_max_ms: float | None = None
    step_rate_hz: float | None = None
    answers_in_step: int | None = None      # realtime: steps since the release that had their answer
    answers_missed_step: int | None = None  # ... and those that ran on an older command
    answer_p50_ms: float | None = None      # sample out -> its answer received, at the bridge
    applied_steps: int | None = None        # touchdown sample -> first sample showing a buffer command
                                            # (the bridge's count; lockstep: 1)
    applied_ms: float | None = None         # the same in sim time
    nominal_rate_hz: float | None = None
    rig_kept_pace: bool = True
    notes: list[str] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)       # the controller's phases, in order

    def as_dict(self) -> dict:
        return asdict(self)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _number(text: str):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def loop_figures(bag: str | os.PathLike, time_step: float = 0.001, data=None,
                 messages: list | None = None) -> LoopFigures:
    """``data``: the bag's ``TrialData`` when the caller has read it already (else read here);
    ``messages``: the bag's messages when the caller holds them (``bag_reader.bag_messages``)."""
    from rosbags.typesys import Stores, get_typestore

    from .analysis import touchdown
    from .bag_reader import bag_custom_data, bag_messages, read_trial_bag
    from .trial_metadata import decode_custom_data

    path = Path(bag)
    figures = LoopFigures(bag=str(path))
    info = decode_custom_data(bag_custom_data(path))
    parameters = info.get('parameters') or {}
    sim = parameters.get('sim') or {}
    figures.timing = str(parameters.get('timing', 'lockstep'))
    time_step = float(sim.get('physics.time_step', time_step))
    figures.nominal_rate_hz = float(parameters.get('realtime_factor', 1.0)) / time_step
    td, _ = touchdown(read_trial_bag(path, messages=messages) if data is None else data)
    figures.touchdown_time = td
    store = get_typestore(Stores.ROS2_JAZZY)
    lateness, first_command, falling_at = [], None, None
    commands = []                 # (bag time, topic, values) from just before the touchdown on
    fall_commanded = False        # a non-zero command in the 50 ms before the touchdown
    phases, bridge, controller = [], None, None
    wanted = ('/foot_force', '/leg_velocity_controller/commands', '/leg_effort_controller/commands',
              '/buffer_controller/phase', '/diagnostics')
    messages, _, _ = bag_messages(path, messages)   # a damaged bag: what can be read (the report flags it)
    for topic, msgtype, log_time, raw in messages:
        if topic not in wanted:
            continue
        t_log = log_time * 1e-9
        msg = store.deserialize_cdr(raw, msgtype)
        if topic == '/foot_force':
            lateness.append(t_log - _seconds(msg.header.stamp))
        elif topic == '/buffer_controller/phase':
            phases.append((t_log, msg.data))
        elif topic == '/diagnostics':
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name.endswith('physics') and 'step_rate' in values:
                    bridge = values
                elif status.name.endswith('controller') and 'drop_rejected_force' in values:
                    controller = values
        elif td is not None and t_log >= td - 0.05:
            values = tuple(float(v) for v in msg.data)
            if t_log < td - 1e-9:
                fall_commanded = fall_commanded or any(v != 0.0 for v in values)
            else:
                commands.append((t_log, topic, values))
                if first_command is None and any(v != 0.0 for v in values):
                    first_command = t_log
    figures.phases = [phase for _, phase in phases]
    for t, phase in phases:
        if phase == 'FALLING' and falling_at is None:
            falling_at = t
    start = falling_at if falling_at is not None else (td - 0.2 if td is not None else -math.inf)
    figures.faults = sum(1 for t, phase in phases if phase == 'FAULT' and t >= start)
    if lateness:
        late = np.asarray(lateness) * 1000.0
        figures.samples = int(late.size)
        figures.late_samples = int(np.sum(late > LATE_AFTER_STEPS * time_step * 1000.0))
        figures.force_lateness_p50_ms = float(np.percentile(late, 50))
        figures.force_lateness_p99_ms = float(np.percentile(late, 99))
    # The drop's first buffer command, as the controller reported it (its mode and values, and the
    # stamp of the sample it answered): found in the bag at or after that sample's step. Without the
    # report (older bags) the first non-zero command after the touchdown stands for it -- which is a
    # fall command where the strategy commands the fall (the stopping guidance's retraction).
    reported = _first_buffer_command(controller)
    if reported is not None and td is not None:
        mode, values, sample_time = reported
        topic = {'velocity': '/leg_velocity_controller/commands', 'effort': '/leg_effort_controller/commands'}[mode]
        # A bag time before the trigger sample's stamp could only be the recorder's clock lagging (it
        # places a message on the last /clock tick it has; the command went out after its sample
        # existed): the sample's stamp is then its time.
        first_command = next((max(t, sample_time) for t, name, sent in commands
                              if name == topic and sent == values and t >= sample_time - 2.5 * time_step), None)
        if first_command is None:
            figures.notes.append('the first buffer command the controller reported is not in the bag')
        else:
            figures.answer_steps = int(round((first_command - sample_time) / time_step))
    elif fall_commanded:
        first_command = None
        figures.notes.append('the fall was commanded and the controller reported no first buffer command: '
                             'engagement unknown')
    if td is not None and first_command is not None:
        figures.engage_ms = (first_command - td) * 1000.0
        figures.engage_steps = int(round((first_command - td) / time_step))
    elif td is not None and reported is None and not fall_commanded:
        figures.notes.append('no buffer command after the touchdown')
    if controller is not None:
        rejected = _number(controller.get('drop_rejected_force'))
        figures.rejected_force = None if rejected is None else int(rejected)
        unaligned = _number(controller.get('drop_unaligned_force'))
        figures.unaligned_force = None if unaligned is None else int(unaligned)
    if bridge is not None:
        figures.step_jitter_p50_ms = _number(bridge.get('step_jitter_p50_ms'))
        figures.step_jitter_p99_ms = _number(bridge.get('step_jitter_p99_ms'))
        figures.step_jitter_max_ms = _number(bridge.get('step_jitter_max_ms'))
        figures.step_rate_hz = _number(bridge.get('step_rate'))
        in_step, missed = (_number(bridge.get(k)) for k in ('answers_in_step_since_release',
                                                              'answers_missed_step_since_release'))
        figures.answers_in_step = None if in_step is None else int(in_step)
        figures.answers_missed_step = None if missed is None else int(missed)
        figures.answer_p50_ms = _number(bridge.get('answer_ms_p50'))
        applied = _number(bridge.get('touchdown_to_buffer_applied_steps'))
        if applied is not None and fall_commanded:
            # The bridge counts the first non-zero command answering the touchdown sample or later: with
            # the fall commanded that is a fall command as often as the buffer's, so it is not reported.
            applied = None
            figures.notes.append("the fall was commanded: the bridge's count of the touchdown's answer "
                                 'cannot tell the buffer from the fall (not reported)')
        figures.applied_steps = None if applied is None else int(applied)
        figures.applied_ms = None if applied is None else applied * time_step * 1000.0
    late = lockstep_answer_steps(figures)
    if figures.timing == 'lockstep' and late:
        # Lockstep answers every sample before the next step: a buffer engaged steps after its trigger
        # sample means commands were still in flight from free-running (each applied that many steps late).
        figures.rig_kept_pace = False
        figures.notes.append(f'lockstep commands applied {late} steps late')
    if figures.timing == 'realtime':
        if bridge is None:
            figures.rig_kept_pace = False
            figures.notes.append('no bridge report in the bag: pace unknown')
        else:
            if figures.step_jitter_p99_ms is not None and figures.step_jitter_p99_ms > JITTER_BOUND_MS:
                figures.rig_kept_pace = False
                figures.notes.append(f'bridge step lateness p99 {figures.step_jitter_p99_ms:.2f} ms '
                                     f'> {JITTER_BOUND_MS:g} ms')
            if figures.step_rate_hz is not None and figures.step_rate_hz < RATE_BOUND * figures.nominal_rate_hz:
                figures.rig_kept_pace = False
                figures.notes.append(f'bridge stepped at {figures.step_rate_hz:.0f} Hz < '
                                     f'{RATE_BOUND:.0%} of {figures.nominal_rate_hz:.0f} Hz')
    return figures


def lockstep_answer_steps(figures: LoopFigures) -> int | None:
    """Steps by which the first buffer command missed the step of the sample that triggered it: from the
    controller's report where the bag has it (a contact whose first sample is still under the force
    threshold triggers a sample later, which is the detector's, not the loop's), else counted from the
    ground-truth touchdown (older bags)."""
    return figures.answer_steps if figures.answer_steps is not None else figures.engage_steps


def _first_buffer_command(controller: dict | None):
    """(mode, values, sample stamp) of the drop's first buffer command from the controller's diagnostics
    (``first_buffer_command`` 'velocity 0.1 -0.2', ``buffer_start_sample_time``), or None."""
    if not controller:
        return None
    text, stamp = controller.get('first_buffer_command', ''), _number(controller.get('buffer_start_sample_time'))
    parts = str(text).split()
    if len(parts) < 2 or parts[0] not in ('velocity', 'effort') or stamp is None:
        return None
    try:
        return parts[0], tuple(float(v) for v in parts[1:]), float(stamp)
    except ValueError:
        return None


def _cell(value, form: str = '{:.2f}') -> str:
    return '-' if value is None else form.format(value)


def format_loop_table(rows: list[tuple[str, LoopFigures]]) -> str:
    """Markdown table, one row per (label, figures)."""
    lines = ['| trial | timing | touchdown -> buffer [ms] | [steps] | acting after [steps] | late /foot_force | '
             'lateness p99 [ms] | steps without their answer | FAULTs | rejected | bridge jitter p50 / p99 / max [ms] | '
             'bridge rate [Hz] | valid |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for label, f in rows:
        answers = ('-' if f.answers_missed_step is None else
                   f'{f.answers_missed_step} of {f.answers_missed_step + (f.answers_in_step or 0)}')
        lines.append(
            f'| {label} | {f.timing} | {_cell(f.engage_ms, "{:.1f}")} | {_cell(f.engage_steps, "{}")} | '
            f'{_cell(f.applied_steps, "{}")} | {f.late_samples} of {f.samples} | {_cell(f.force_lateness_p99_ms)} | {answers} | {f.faults} | '
            f'{_cell(f.rejected_force, "{}")} | {_cell(f.step_jitter_p50_ms)} / {_cell(f.step_jitter_p99_ms)} / '
            f'{_cell(f.step_jitter_max_ms)} | {_cell(f.step_rate_hz, "{:.0f}")} | '
            f'{"yes" if f.rig_kept_pace else "no: " + "; ".join(f.notes)} |')
    return '\n'.join(lines)


ENGAGE_TARGET_MS = 2.0       # the benchmark's target: buffer engaged within 2 ms of touchdown


def repeat_summary(rows: list[tuple[str, float | None, LoopFigures]]) -> list[dict]:
    """Per strategy over its repeats (strategy, peak force [N], figures): median and spread of the valid ones."""
    by_strategy: dict[str, list] = {}
    for strategy, peak, figures in rows:
        by_strategy.setdefault(strategy, []).append((peak, figures))
    out = []
    for strategy, items in by_strategy.items():
        valid = [(p, f) for p, f in items if f.rig_kept_pace and p is not None]
        peaks = np.array([p for p, _ in valid], float)
        engage = np.array([f.engage_ms for _, f in valid if f.engage_ms is not None], float)
        acting = np.array([f.applied_ms for _, f in valid if f.applied_ms is not None], float)
        out.append({
            'strategy': strategy, 'trials': len(items), 'valid': len(valid),
            'peak_median_n': float(np.median(peaks)) if peaks.size else None,
            'peak_min_n': float(peaks.min()) if peaks.size else None,
            'peak_max_n': float(peaks.max()) if peaks.size else None,
            'engage_median_ms': float(np.median(engage)) if engage.size else None,
            'engage_max_ms': float(engage.max()) if engage.size else None,
            'engaged_within_target': int(np.sum(engage <= ENGAGE_TARGET_MS + 1e-9)),
            # The bridge's count (touchdown sample -> first sample showing a buffer command acting;
            # lockstep: one step): within the target when it acts within ENGAGE_TARGET_MS of the touchdown.
            'acting_counted': int(acting.size),
            'acting_median_ms': float(np.median(acting)) if acting.size else None,
            'acting_within_target': int(np.sum(acting <= ENGAGE_TARGET_MS + 1e-9)),
            'faults': int(sum(f.faults for _, f in valid)),
            'rejected_force': int(sum(f.rejected_force or 0 for _, f in valid)),
            'steps_without_answer': int(sum(f.answers_missed_step or 0 for _, f in valid)),
            'steps_counted': int(sum((f.answers_missed_step or 0) + (f.answers_in_step or 0) for _, f in valid)),
        })
    return out


def format_repeat_table(summary: list[dict]) -> str:
    lines = ['| strategy | valid / trials | peak median [N] | peak spread [N] | engage median / max [ms] | '
             f'engaged <= {ENGAGE_TARGET_MS:g} ms | acting <= {ENGAGE_TARGET_MS:g} ms (bridge) | FAULTs | '
             'rejected samples | steps without their answer |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for s in summary:
        spread = '-' if s['peak_min_n'] is None else f"{s['peak_min_n']:.1f} .. {s['peak_max_n']:.1f}"
        lines.append(f"| {s['strategy']} | {s['valid']} / {s['trials']} | {_cell(s['peak_median_n'], '{:.1f}')} | "
                     f"{spread} | {_cell(s['engage_median_ms'], '{:.1f}')} / {_cell(s['engage_max_ms'], '{:.1f}')} | "
                     f"{s['engaged_within_target']} of {s['valid']} | "
                     f"{s['acting_within_target']} of {s['acting_counted']} | {s['faults']} | {s['rejected_force']} | "
                     f"{s['steps_without_answer']} of {s['steps_counted']} |")
    return '\n'.join(lines)


def append_loop_section(report_path: str, rows: list[tuple[str, LoopFigures]], repeats: list[dict] | None = None
                        ) -> None:
    lines = ['', '## Loop timing', '', 'How the loop kept up (`leg_drop_trials.loop_timing`: bag times are the '
             'step during which a message was sent; a realtime trial is valid while the bridge kept pace: '
             f'p99 step lateness <= {JITTER_BOUND_MS:g} ms and >= {RATE_BOUND:.0%} of its step rate).', '',
             format_loop_table(rows), '']
    if repeats:
        lines += ['## Repeats (valid trials)', '', format_repeat_table(repeats), '']
    with open(report_path, 'a', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
