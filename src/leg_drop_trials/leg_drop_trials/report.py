"""The per-trial table, report.md, trials.csv and summary.json (same content for drop_trial and
trial_report)."""
from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import json
import math
import os

from .analysis import HIP_ACCEL_CUTOFF_HZ, SETTLE_BAND, TRANSIENT_WINDOW, TrialData, TrialMetrics
from .paper import PAPER_ROWS

COLUMNS = (
    ('strategy', 'strategy', '{}'),
    ('height', 'height [mm]', '{:.0f}'),
    ('peak_force', 'peak F [N]', '{:.1f}'),
    ('peak_force_W', 'peak F [W]', '{:.3f}'),
    ('peak_force_vs_none', 'F / none', '{:.3f}'),
    ('peak_hip_acceleration_g', 'hip acc. [g]', '{:.2f}'),
    ('airborne_time', 'airborne [ms]', '{:.0f}'),
    ('peak_tangential_force', '|Fx| peak [N]', '{:.0f}'),
    ('false_trigger', 'false trigger', '{}'),
    ('peak_hip_torque', 'hip tau [N m]', '{:.1f}'),
    ('peak_knee_torque', 'knee tau [N m]', '{:.1f}'),
    ('peak_knee_torque_first_5ms', 'knee tau 0-5 ms', '{:.1f}'),
    ('peak_knee_torque_after_5ms', 'knee tau > 5 ms', '{:.1f}'),
    ('peak_knee_torque_vs_none', 'tau / none', '{:.3f}'),
    ('knee_torque_impulse', 'knee impulse [N m s]', '{:.2f}'),
    ('hip_travel', 'hip travel [mm]', '{:.1f}'),
    ('knee_stroke', 'knee stroke [deg]', '{:.1f}'),
    ('settle_time', 'settle [ms]', '{:.0f}'),
    ('detection_latency_phase', 'latency phase [ms]', '{:.1f}'),
    ('detection_latency_command', 'latency cmd [ms]', '{:.1f}'),
    ('actuation_latency', 'knee moves [ms]', '{:.1f}'),
    ('lower_bound_com', 'lower bound (CoM) [N]', '{:.1f}'),
    ('ratio_to_com_bound', 'F / lower bound', '{:.3f}'),
    ('lower_bound', 'hip-travel ref. W+mv2/2d [N]', '{:.1f}'),
    ('ratio_to_bound', 'F / hip-travel ref.', '{:.3f}'),
    ('ratio_to_com_bound_after_transient', 'secondary: F after transient / lower bound', '{:.3f}'),
)
_SCALE = {'height': 1000.0, 'airborne_time': 1000.0, 'hip_travel': 1000.0, 'knee_stroke': 180.0 / math.pi, 'settle_time': 1000.0,
          'detection_latency_phase': 1000.0, 'detection_latency_command': 1000.0,
          'actuation_latency': 1000.0}


def _cell(key: str, value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, bool):
        return 'YES' if value else 'no'
    if isinstance(value, (int, float)):
        return fmt.format(value * _SCALE.get(key, 1.0))
    return str(value)


def _row(m: TrialMetrics) -> dict:
    row = m.as_dict()
    row['height'] = m.drop_height
    if m.flags:             # a damaged bag or a trial that did not run as set up: visible in the table
        row['strategy'] = f"{m.strategy} [{', '.join(m.flags)}]"
    return row


def table_rows(metrics: list[TrialMetrics], with_paper: bool = True) -> list[list[str]]:
    rows = []
    for m in metrics:
        row = _row(m)
        rows.append([_cell(k, row.get(k), fmt) for k, _, fmt in COLUMNS])
        paper = PAPER_ROWS.get(m.strategy) if with_paper else None
        if paper:
            rows.append([_cell(k, paper.get(k), fmt) if k in paper else ('  paper' if k == 'strategy' else '')
                         for k, _, fmt in COLUMNS])
    return rows


def format_table(metrics: list[TrialMetrics], markdown: bool = False) -> str:
    headers = [h for _, h, _ in COLUMNS]
    rows = table_rows(metrics)
    if markdown:
        lines = ['| ' + ' | '.join(headers) + ' |', '|' + '---|' * len(headers)]
        lines += ['| ' + ' | '.join(r) + ' |' for r in rows]
        return '\n'.join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    lines = ['  '.join(h.rjust(w) for h, w in zip(headers, widths))]
    lines += ['  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return '\n'.join(lines)


DEFINITIONS = f"""\
Definitions (all measured from touchdown = first ground-truth contact force sample > 1 N; on a robot bag
without ground truth, the first /foot_force sample > max(10 N, 0.05 W)):

* **peak F**: maximum contact force after touchdown; source per trial below (ground truth in simulation,
  the load cell on the robot). **[W]**: in units of the leg weight W = m g (the paper's "1.5505 g").
  **F / none**: ratio to the no-buffer trial of the same height and rig.
* **hip acc.**: peak of the hip IMU's vertical specific force (accelerometer convention, 1 g at rest),
  2nd-order Butterworth low-pass at {HIP_ACCEL_CUTOFF_HZ:.0f} Hz run forward and backward (zero phase).
* **airborne**: time the foot spends off the ground (contact force <= 1 N) after the touchdown, summed over
  every bounce: a buffer that lifts the foot again is reported here. **|Fx| peak**: the largest tangential
  ground force (the foot pushed or skidding along the ground). **false trigger**: the buffer started
  (BUFFERING) before the foot touched the ground - e.g. a noisy load cell - so it ran in the air.
* **hip / knee tau**: peak |torque| (joint_states effort: with the datasheet actuator what the motor reports,
  limited by its torque-speed envelope); **0-5 ms / > 5 ms** split it at 5 ms after the touchdown, where
  the spin-up of a velocity-commanded joint spikes; **tau / none** is the whole-trial ratio (paper: 0.583,
  Fig. 6); **knee impulse**: integral of |knee torque| over the 0.3 s after the touchdown.
* **hip travel**: hip height at touchdown minus its lowest point after (ground truth, else Eq. 1 from the
  joint angles); **knee stroke**: maximum knee flexion after touchdown.
* **settle**: time after touchdown when the contact force last leaves its final value +/- {SETTLE_BAND:.0%} W.
* **latency phase / cmd**: touchdown to the first BUFFERING phase / to the first command that differs from the
  hold before touchdown (bag log times; in lockstep simulation one step is 1 ms). **knee moves**: touchdown
  to the first knee speed above 0.5 rad/s (joint_states): the whole loop's latency, sensor to motion.
* **lower bound (CoM)**: energy balance of the whole leg's centre of mass (link masses, Eq. 1): the ground
  removes m v^2/2 over the CoM's travel d_cm against gravity, so max F >= W + m v^2 / (2 d_cm) in every trial
  (v = the touchdown speed). **F / lower bound** (whole trial) is therefore >= 1, and says how close a
  strategy comes to the ideal constant force. The headline ratios (F / none, tau / none, F / lower bound) are
  all whole-trial.
* **hip-travel ref.**: the same formula with the HIP travel d, which is longer than the CoM's (the shank
  stays on the ground): a reference, not a bound (a trial may go below it).
* **secondary: after transient** ignores the first {TRANSIENT_WINDOW * 1000:.0f} ms (the foot/shank
  impact); it is not a bound either (the transient may hold the peak, e.g. for none and vmc).
* **paper** rows: the paper's numbers (0.671 x no buffer and 1.5505 W in the experiment, 0.583 x torque in
  ADAMS; 1.7 W for the VMC of its ref. [20]) beside ours.
"""


def summary(trials: list[TrialData], metrics: list[TrialMetrics], extra: dict | None = None) -> dict:
    return {
        'generated_utc': _dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds'),
        'definitions': {'hip_acceleration_filter': f'2nd-order Butterworth {HIP_ACCEL_CUTOFF_HZ:g} Hz, zero phase',
                        'transient_window_s': TRANSIENT_WINDOW, 'settle_band_W': SETTLE_BAND,
                        'lower_bound_com': 'W + m v^2 / (2 d_cm), d_cm the CoM travel: a true lower bound',
                        'lower_bound': 'W + m v^2 / (2 d), d the hip travel: a reference, not a bound',
                        'headline_ratios': 'whole trial; *_after_transient: secondary',
                        'spin_up_window_s': 0.005, 'torque_impulse_window_s': 0.3},
        'paper': PAPER_ROWS,
        'trials': [{**m.as_dict(), 'source': d.source} for d, m in zip(trials, metrics)],
        **(extra or {}),
    }


# trials.csv: every TrialMetrics figure in SI units (m, s, N, N m, rad; *_W in leg weights, *_vs_* and
# ratio_* dimensionless), one row per trial, plus where the data came from and the load cell's range.
CSV_EXTRA = ('load_cell_peak_force', 'calibration_range_max', 'source')


def calibrated_range_max(data: TrialData) -> float | None:
    """The largest calibrated load [N] of the trial's force sensor: the trial's recorded parameters,
    else the installed config/force_sensor.yaml."""
    recorded = ((data.metadata or {}).get('parameters') or {}).get('force_sensor') or {}
    if 'calibration.range_max' in recorded:
        return float(recorded['calibration.range_max'])
    try:
        from force_sensor_driver.parameters import CALIBRATION_PARAMS, CONFIG_FILES, NODE_NAME
        from leg_common.config import load_config
        return float(load_config(CALIBRATION_PARAMS, NODE_NAME, CONFIG_FILES)['calibration.range_max'])
    except Exception:  # noqa: BLE001 - no installed config (a bag read elsewhere): no figure
        return None


def load_cell_peak(data: TrialData) -> float | None:
    force = data.axial_force
    if force is None or len(force.v) == 0:
        return None
    return float(max(force.v))


def calibration_warnings(trials: list[TrialData]) -> list[str]:
    """One line per trial whose load cell went beyond its calibrated loads (Eq. 14 extrapolated)."""
    lines = []
    for data in trials:
        peak, calibrated = load_cell_peak(data), calibrated_range_max(data)
        if peak is not None and calibrated is not None and peak > calibrated:
            lines.append(f'* **{data.strategy}**: the load cell read up to {peak:.0f} N, calibrated only to '
                         f'{calibrated:.1f} N ({peak / calibrated:.0f} x): its force is Eq. 14 extrapolated')
    return lines


def write_trials_csv(path, trials: list[TrialData], metrics: list[TrialMetrics]) -> str:
    """trials.csv: one row per trial, every figure (for spreadsheets and pandas)."""
    names = [f.name for f in dataclasses.fields(TrialMetrics)] + list(CSV_EXTRA)
    with open(path, 'w', encoding='utf-8', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=names)
        writer.writeheader()
        for data, m in zip(trials, metrics):
            row = m.as_dict()
            row['notes'] = '; '.join(str(n) for n in m.notes)
            row['flags'] = ';'.join(m.flags)
            row.update(load_cell_peak_force=load_cell_peak(data),
                       calibration_range_max=calibrated_range_max(data), source=data.source)
            writer.writerow({k: ('' if v is None else v) for k, v in row.items()})
    return str(path)


def trial_warnings(trials: list[TrialData], warnings: list[str] | None = None) -> list[str]:
    """The report's warnings: the set's (``warnings``: mixed rigs), then each flagged trial's."""
    lines = [f'* {w}' for w in (warnings or ())]
    for data in trials:
        if data.flags:
            lines.append(f"* **{data.strategy}** [{', '.join(data.flags)}] `{data.source}`: "
                         + '; '.join(data.warnings))
    return lines


def write_report(folder, trials: list[TrialData], metrics: list[TrialMetrics], title: str = 'Drop trials',
                 intro: str = '', extra_summary: dict | None = None,
                 warnings: list[str] | None = None) -> dict[str, str]:
    """report.md, summary.json and the figures into ``folder``; returns their paths. ``warnings``: about
    the set of trials (mixed rigs), listed first with every trial a bag check flagged."""
    os.makedirs(folder, exist_ok=True)
    from .figures import write_figures      # matplotlib (0.4 s to import): only when drawing
    figures = write_figures(folder, trials, metrics)
    lines = [f'# {title}', '']
    if intro:
        lines += [intro, '']
    flagged = trial_warnings(trials, warnings)
    if flagged:
        lines += ['## Warnings', '', 'Read these before the figures: a trial marked in the table '
                  '([truncated], [recovered], [free-running]) lost data or did not run as set up.', '',
                  *flagged, '']
    lines += [format_table(metrics, markdown=True), '', 'Every figure of every trial, in SI units: '
              '[trials.csv](trials.csv).', '', DEFINITIONS, '## Trials', '']
    for data, m in zip(trials, metrics):
        height = '-' if m.drop_height is None else f'{m.drop_height * 1000:.0f} mm'
        lines.append(f'* **{m.strategy}**, {height}: force from {m.force_source}; touchdown speed '
                     f'{_cell("", m.touchdown_speed, "{:.3f}")} m/s ({m.touchdown_speed_source or "-"}); '
                     f'travel from {m.hip_travel_source or "-"}; data: `{data.source}`'
                     + (f"; notes: {'; '.join(m.notes)}" if m.notes else ''))
    beyond_range = calibration_warnings(trials)
    if beyond_range:
        lines += ['', '## Load cell beyond its calibrated range', '',
                  'The calibration (Eq. 14) was fitted on the loads of its table only; above them the '
                  'line is an extrapolation (the force figures above come from '
                  'the ground truth in simulation, from the load cell on the robot).', ''] + beyond_range
    lines += ['', '## Figures', '']
    for name, file_name in figures.items():
        lines += [f'### {name.replace("_", " ")}', '', f'![{name}]({file_name})', '']
    report_path = os.path.join(folder, 'report.md')
    with open(report_path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
    csv_path = write_trials_csv(os.path.join(folder, 'trials.csv'), trials, metrics)
    summary_path = os.path.join(folder, 'summary.json')
    with open(summary_path, 'w', encoding='utf-8') as stream:
        extra = dict(extra_summary or {})
        if warnings:
            extra['warnings'] = list(warnings)
        json.dump(summary(trials, metrics, extra), stream, indent=1, sort_keys=False)
    return {'report': report_path, 'summary': summary_path, 'trials_csv': csv_path,
            **{k: os.path.join(folder, v) for k, v in figures.items()}}
