"""PNG figures in the style of the paper (matplotlib, Agg backend; no display needed)."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from .analysis import Series, TrialData, TrialMetrics, aligned  # noqa: E402

STYLE = {'none': ('k', '-'), 'velocity_planning': ('tab:blue', '-'), 'sigmoid': ('tab:green', '--'),
         'vmc': ('tab:orange', '-.'), 'min_peak_force': ('tab:red', '-')}


def _style(strategy: str):
    return STYLE.get(strategy, (None, ':'))


def _label(data: TrialData, several_heights: bool) -> str:
    if several_heights and data.drop_height is not None:
        return f'{data.strategy} {data.drop_height * 1000:.0f} mm'
    return data.strategy


def _column(series: Series | None, column: int) -> Series | None:
    if series is None or not len(series):
        return None
    return Series(series.t, series.v[:, column])


ZOOM_MS = (-2.0, 20.0)      # the touchdown transient (the torque spike) gets its own panel


def _plot_aligned(path, trials, metrics, pick, ylabel, title, after=0.5, extra=None, zoom=False,
                  legend_extra=()):
    heights = {d.drop_height for d in trials}
    figure, axes = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    # Inset for the first 20 ms: on the 0.5 s axis a 150 N m spike is a few pixels wide.
    inset = axes.inset_axes([0.52, 0.5, 0.45, 0.45]) if zoom else None
    drawn = 0
    for data, m in zip(trials, metrics):
        x, y = aligned(pick(data), m.touchdown_time, after=after)
        if not len(x):
            continue
        color, style = _style(data.strategy)
        axes.plot(x * 1000.0, y, linestyle=style, color=color, linewidth=1.3,
                  label=_label(data, len(heights) > 1))
        if inset is not None:
            near = (x * 1000.0 >= ZOOM_MS[0]) & (x * 1000.0 <= ZOOM_MS[1])
            inset.plot(x[near] * 1000.0, y[near], linestyle=style, color=color, linewidth=1.1)
        drawn += 1
        if extra:
            extra(axes, data, m, color)
    if inset is not None:
        inset.set_xlim(*ZOOM_MS)
        inset.set_title(f'first {ZOOM_MS[1]:.0f} ms', fontsize=8)
        inset.tick_params(labelsize=7)
        inset.grid(True, alpha=0.3)
    axes.axvline(0.0, color='0.6', linewidth=0.8)
    axes.set_xlabel('time from touchdown [ms]')
    axes.set_ylabel(ylabel)
    axes.set_title(title, fontsize=10)
    axes.grid(True, alpha=0.3)
    if drawn:
        handles, _ = axes.get_legend_handles_labels()
        axes.legend(handles=handles + list(legend_extra), fontsize=8,
                    loc='lower left' if zoom else 'best')
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
    return path


def contact_force_figure(path, trials, metrics):
    """Figs. 12-13: contact force against time, every strategy aligned at touchdown."""
    def pick(d):
        return d.contact_force if d.contact_force is not None and len(d.contact_force) else d.axial_force

    def weight_line(axes, data, m, color):
        if data is trials[0]:
            axes.axhline(data.weight, color='0.5', linewidth=0.8, linestyle=':')
            axes.text(0.0, data.weight, ' W', fontsize=8, color='0.4', va='bottom')
    return _plot_aligned(path, trials, metrics, pick, 'contact force [N]',
                         'Contact force at touchdown (cf. Figs. 12-13)', extra=weight_line)


def knee_torque_figure(path, trials, metrics):
    """Fig. 6: knee joint torque."""
    return _plot_aligned(path, trials, metrics, lambda d: _column(d.joint_effort, 1), 'knee torque [N m]',
                         'Knee joint torque (cf. Fig. 6)', zoom=True)


def knee_velocity_figure(path, trials, metrics):
    """Fig. 8: knee angular velocity."""
    return _plot_aligned(path, trials, metrics, lambda d: _column(d.joint_velocity, 1),
                         'knee angular velocity [rad/s]', 'Knee angular velocity (cf. Fig. 8)')


def hip_velocity_figure(path, trials, metrics):
    """Fig. 7: measured hip vertical velocity against the planned S(t)."""
    def measured(d):
        return d.hip_velocity

    # The plan as open circles (no line): it stays apart from every strategy's line style.
    def plan(axes, data, m, color):
        x, y = aligned(data.plan, m.touchdown_time)
        if len(x):
            axes.plot(x * 1000.0, y, color=color, linestyle='none', marker='o', markersize=3.0,
                      fillstyle='none', markevery=max(1, len(x) // 40))
    planned = Line2D([], [], color='0.3', linestyle='none', marker='o', markersize=4.0, fillstyle='none',
                     label='planned S(t)')
    path = _plot_aligned(path, trials, metrics, measured, 'hip vertical velocity [m/s] (z up)',
                         'Hip velocity (lines) and planned S(t) (circles) (cf. Fig. 7)', extra=plan,
                         legend_extra=(planned,))
    return path


def sweep_figure(path, metrics: list[TrialMetrics]):
    """Peak contact force against drop height, one line per strategy."""
    figure, axes = plt.subplots(figsize=(6.5, 4.2), dpi=110)
    for strategy in dict.fromkeys(m.strategy for m in metrics):
        rows = sorted((m.drop_height, m.peak_force) for m in metrics
                      if m.strategy == strategy and m.peak_force is not None and m.drop_height is not None)
        if not rows:
            continue
        color, style = _style(strategy)
        axes.plot([h * 1000.0 for h, _ in rows], [f for _, f in rows], marker='o', linestyle=style,
                  color=color, label=strategy)
    axes.set_xlabel('drop height [mm]')
    axes.set_ylabel('peak contact force [N]')
    axes.set_title('Peak contact force against drop height', fontsize=10)
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
    return path


def write_figures(folder, trials: list[TrialData], metrics: list[TrialMetrics]) -> dict[str, str]:
    """Every figure of the report into ``folder``; returns {name: file name}."""
    os.makedirs(folder, exist_ok=True)
    out = {}
    heights = sorted({d.drop_height for d in trials if d.drop_height is not None})
    groups = [(None, trials, metrics)] if len(heights) <= 1 else [
        (h, [d for d in trials if d.drop_height == h], [m for m in metrics if m.drop_height == h])
        for h in heights]
    for height, group_trials, group_metrics in groups:
        suffix = '' if height is None else f'_{height * 1000:.0f}mm'
        for name, make in (('contact_force', contact_force_figure), ('knee_torque', knee_torque_figure),
                           ('hip_velocity', hip_velocity_figure), ('knee_velocity', knee_velocity_figure)):
            file_name = f'{name}{suffix}.png'
            make(os.path.join(folder, file_name), group_trials, group_metrics)
            out[name + suffix] = file_name
    if len(heights) > 1:
        sweep_figure(os.path.join(folder, 'peak_force_vs_height.png'), metrics)
        out['peak_force_vs_height'] = 'peak_force_vs_height.png'
    return out
