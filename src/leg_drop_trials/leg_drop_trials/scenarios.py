"""Robustness sweeps: many rigs x every strategy over the in-process path (``drop_trial --scenarios``).

A scenario file (YAML, config/scenarios/robustness.yaml is the shipped one) says which rigs to try:

    seed: 12                      # the random scenarios are drawn from this seed: the same file, the same set
    count: 200                    # random scenarios drawn from ``ranges``
    strategies: [none, velocity_planning, sigmoid, vmc, min_peak_force]
    duration: 1.0                 # [s] sim time per trial after the release
    drop_height: 0.1              # [m] when no range draws it
    params: {...}                 # an overlay (config/ format) applied to every scenario
    scenarios:                    # explicit scenarios, run first: a name, an overlay, a drop height
      - {name: soft_pad, drop_height: 0.1, params: {leg_sim_bridge: {ros__parameters: {...}}}}
    ranges:                       # each random scenario draws every entry, in this order
      - {key: drop_height, uniform: [0.05, 0.2]}                        # the trial's drop height [m]
      - {key: '/**:leg.hip_mass', uniform: [5.0, 12.0]}                 # node:parameter
      - {key: 'leg_sim_bridge:terrain', terrain: [concrete, forest_soil]}   # a terrain, values in its range
      - {key: 'leg_sim_bridge:delay.steps', integers: [0, 3], list: true}
      - {key: 'leg_sim_bridge:sensors.load_cell.noise_stddev', log_uniform: [0.003, 0.03]}
      - {key: '...', choice: [a, b, c]}

Every scenario becomes a params file of its own (``scenarios/NNNN.yaml`` in the run folder, so any one of
them can be re-run with ``drop_trial --params-file``); each trial is ``inprocess.run_trial``. The work is
spread one scenario (all its strategies) per task over a local process pool, or over a Dask distributed
cluster when given its scheduler address; the figures do not depend on where they ran. Output:
``results.csv`` (one row per scenario and strategy), ``summary.json`` (per strategy: the distributions)
and ``robustness.png``.
"""
from __future__ import annotations

import copy
import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import yaml

DEFAULT_STRATEGIES = ('none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force')
TRIAL_KEY = 'drop_height'
DISTRIBUTIONS = ('uniform', 'log_uniform', 'integers', 'choice', 'terrain')
SUMMARY_FIELDS = ('peak_force', 'peak_force_vs_none', 'ratio_to_com_bound', 'ratio_to_bound',
                  'knee_torque_vs_actuator_peak', 'airborne_time', 'peak_tangential_force',
                  'peak_knee_torque_after_5ms')


class ScenarioFileError(ValueError):
    """A scenario file that cannot be run; the message names the entry."""


@dataclass
class Scenario:
    index: int
    name: str
    drop_height: float
    overlay: dict                      # params-file format
    drawn: dict = field(default_factory=dict)   # flat: key -> value, for the CSV


@dataclass
class SweepSpec:
    seed: int
    count: int
    strategies: tuple[str, ...]
    duration: float
    scenarios: list[Scenario]


# --- the file ----------------------------------------------------------------------------------------
def _set(overlay: dict, node: str, param: str, value) -> None:
    section = overlay.setdefault(node, {}).setdefault('ros__parameters', {})
    parts = param.split('.')
    for part in parts[:-1]:
        section = section.setdefault(part, {})
    section[parts[-1]] = value


def _merge(base: dict, extra: dict) -> dict:
    # A deep copy: each scenario's overlay is then filled in place (_set), and a shared nested dict
    # would hand every scenario the values drawn last.
    out = copy.deepcopy(base)
    for key, value in (extra or {}).items():
        out[key] = _merge(out.get(key, {}), value) if isinstance(value, dict) and isinstance(
            out.get(key), dict) else value
    return out


def _split_key(key: str, where: str) -> tuple[str | None, str]:
    if key == TRIAL_KEY:
        return None, key
    node, sep, param = key.rpartition(':')
    if not sep or not node or not param:
        raise ScenarioFileError(f"{where}: key {key!r} must be 'drop_height' or 'node:parameter' "
                                f"(e.g. '/**:leg.hip_mass', 'leg_sim_bridge:contact.stiffness')")
    return node, param


def _draw(entry: dict, rng: np.random.Generator, where: str):
    kinds = [k for k in DISTRIBUTIONS if k in entry]
    if len(kinds) != 1:
        raise ScenarioFileError(f'{where}: give exactly one of {", ".join(DISTRIBUTIONS)}')
    kind, spec = kinds[0], entry[kinds[0]]
    if kind == 'terrain':
        from leg_sim_bridge.terrain import draw_terrain
        try:
            return draw_terrain(rng, spec or None)
        except ValueError as error:
            raise ScenarioFileError(f'{where}: {error}') from None
    if kind == 'choice':
        if not isinstance(spec, list) or not spec:
            raise ScenarioFileError(f'{where}: choice needs a non-empty list')
        return spec[int(rng.integers(len(spec)))]
    if not (isinstance(spec, list) and len(spec) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec)
            and spec[0] <= spec[1]):
        raise ScenarioFileError(f'{where}: {kind} needs [low, high] with low <= high, got {spec!r}')
    low, high = spec
    if kind == 'uniform':
        return float(rng.uniform(low, high))
    if kind == 'log_uniform':
        if low <= 0.0:
            raise ScenarioFileError(f'{where}: log_uniform needs low > 0')
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return int(rng.integers(int(low), int(high) + 1))


def load_scenarios(path: str | os.PathLike, seed: int | None = None) -> SweepSpec:
    """Read and expand a scenario file (the random scenarios drawn from its seed, or from ``seed`` when
    given: the same ranges, a set nobody tuned for)."""
    try:
        with open(path, encoding='utf-8') as stream:
            doc = yaml.safe_load(stream)
    except OSError as error:
        raise ScenarioFileError(f'{path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ScenarioFileError(f'{path}: not YAML ({error})') from None
    if not isinstance(doc, dict):
        raise ScenarioFileError(f'{path}: expected a mapping at the top')
    known = {'seed', 'count', 'strategies', 'duration', 'drop_height', 'params', 'scenarios', 'ranges',
             'description'}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise ScenarioFileError(f"{path}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    seed, count = (doc.get('seed', 0) if seed is None else seed), doc.get('count', 0)
    for name, value in (('seed', seed), ('count', count)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ScenarioFileError(f'{path}: {name} must be an integer >= 0, got {value!r}')
    strategies = tuple(doc.get('strategies') or DEFAULT_STRATEGIES)
    from leg_buffer_control.parameters import STRATEGIES
    for strategy in strategies:
        if strategy not in STRATEGIES:
            raise ScenarioFileError(f"{path}: strategy {strategy!r} is unknown (allowed: {', '.join(STRATEGIES)})")
    duration = float(doc.get('duration', 1.0))
    height = float(doc.get('drop_height', 0.1))
    if not 0.1 <= duration <= 30.0 or not 0.0 <= height <= 2.0:
        raise ScenarioFileError(f'{path}: duration must be within 0.1..30 s and drop_height 0..2 m')
    base = doc.get('params') or {}
    if not isinstance(base, dict):
        raise ScenarioFileError(f'{path}: params must be a params-file mapping')
    scenarios: list[Scenario] = []
    for i, entry in enumerate(doc.get('scenarios') or []):
        where = f'{path}: scenarios[{i}]'
        if not isinstance(entry, dict) or not isinstance(entry.get('params', {}), dict):
            raise ScenarioFileError(f'{where}: expected {{name, drop_height, params}}')
        scenarios.append(Scenario(len(scenarios), str(entry.get('name', f'scenario_{i}')),
                                  float(entry.get('drop_height', height)),
                                  _merge(base, entry.get('params') or {})))
    ranges = doc.get('ranges') or []
    if count and not ranges:
        raise ScenarioFileError(f'{path}: count {count} needs ranges to draw from')
    rng = np.random.default_rng(seed)
    for k in range(count):
        overlay, drawn, scenario_height = _merge(base, {}), {}, height
        for j, entry in enumerate(ranges):
            where = f'{path}: ranges[{j}]'
            if not isinstance(entry, dict) or 'key' not in entry:
                raise ScenarioFileError(f'{where}: expected {{key, <distribution>: ...}}')
            node, param = _split_key(str(entry['key']), where)
            value = _draw(entry, rng, where)
            if node is None:
                scenario_height = float(value)
                drawn[TRIAL_KEY] = scenario_height
            elif hasattr(value, 'as_overrides'):       # a terrain: its name and the drawn values
                _set(overlay, node, 'contact.terrain', '')
                for p, v in value.as_overrides().items():
                    _set(overlay, node, p, v)
                drawn['terrain'] = value.name
                drawn.update({p: v for p, v in value.as_overrides().items()})
            else:
                _set(overlay, node, param, [value] if entry.get('list') else value)
                drawn[param] = value
        scenarios.append(Scenario(len(scenarios), f'random_{k:04d}', scenario_height, overlay, drawn))
    if not scenarios:
        raise ScenarioFileError(f'{path}: no scenarios (give scenarios or count with ranges)')
    return SweepSpec(seed, count, strategies, duration, scenarios)


# --- one scenario: every strategy (a task on a pool or a Dask worker) ----------------------------------
def run_scenario(scenario: Scenario, strategies: Sequence[str], duration: float, base_files: Sequence[str],
                 folder: str) -> list[dict]:
    """Rows (one per strategy) for one scenario; a failure becomes a row with its error."""
    from leg_sim_bridge.sim_config import load_rig_config

    from .analysis import analyse, compare_to_none, touchdown
    from .inprocess import TrialBench
    from .landing_metrics import landing_metrics

    overlay_path = os.path.join(folder, f'{scenario.index:04d}.yaml')
    with open(overlay_path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(scenario.overlay, stream, sort_keys=False)
    files = [*base_files, overlay_path]
    base = {'scenario': scenario.index, 'name': scenario.name, 'drop_height': scenario.drop_height,
            **{k: v for k, v in scenario.drawn.items() if k != TRIAL_KEY}}
    try:
        _, sim = load_rig_config(files)
        actuator_peak = (sim.actuators[1].peak_torque if sim.actuator_model == 'datasheet'
                         else float(sim.max_torque[1]))
    except Exception as error:   # a bad overlay: every strategy fails with its message
        return [{**base, 'strategy': s, 'error': str(error)} for s in strategies]
    rows, metrics, landings = [], [], []
    bench = None
    try:
        for strategy in strategies:
            try:
                bench = bench or TrialBench(scenario.drop_height, files)    # one rig for every strategy
                data = bench.run(strategy, duration)
            except Exception as error:
                rows.append({**base, 'strategy': strategy, 'error': f'{type(error).__name__}: {error}'})
                if bench is not None:        # the rig may be left mid-trial: the next one gets a new rig
                    bench.close()
                    bench = None
                continue
            m = analyse(data)
            td, _ = touchdown(data)
            landing = landing_metrics(data, td, getattr(data, 'contact_tangential', None))
            rows.append({**base, 'strategy': strategy, 'error': ''})
            metrics.append(m)
            landings.append((rows[-1], m, landing))
    finally:
        if bench is not None:
            bench.close()
    compare_to_none(metrics)
    for row, m, landing in landings:
        row.update({
            'peak_force': m.peak_force, 'peak_force_vs_none': m.peak_force_vs_none,
            'hip_travel': m.hip_travel, 'lower_bound': m.lower_bound, 'ratio_to_bound': m.ratio_to_bound,
            'lower_bound_com': m.lower_bound_com,
            'ratio_to_com_bound': (m.peak_force / m.lower_bound_com
                                   if m.peak_force and m.lower_bound_com else None),
            'peak_knee_torque': m.peak_knee_torque, 'actuator_peak_torque': actuator_peak,
            'knee_torque_vs_actuator_peak': (m.peak_knee_torque / actuator_peak
                                             if m.peak_knee_torque is not None else None),
            'peak_knee_torque_after_5ms': landing.peak_knee_torque_after_5ms,
            'airborne_time': landing.airborne_time, 'liftoff_count': landing.liftoff_count,
            'peak_tangential_force': landing.peak_tangential_force,
            'false_trigger': landing.false_trigger, 'touchdown_speed': m.touchdown_speed})
    return rows


# --- where the tasks run -------------------------------------------------------------------------------
def _progress_bar(total: int):
    from tqdm import tqdm
    return tqdm(total=total, unit='scenario', file=sys.stderr, dynamic_ncols=True,
                disable=os.environ.get('LEG_NO_PROGRESS') == '1')


def run_local(spec: SweepSpec, base_files, folder, jobs: int) -> list[dict]:
    import multiprocessing
    rows: list[dict] = []
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context('spawn'))
    try:
        with _progress_bar(len(spec.scenarios)) as bar:
            futures = [pool.submit(run_scenario, s, spec.strategies, spec.duration, base_files, folder)
                       for s in spec.scenarios]
            for future in as_completed(futures):
                rows.extend(future.result())
                bar.update(1)
    except BaseException:
        # Interrupted (or a worker died): no worker may outlive the sweep. The executor only stops
        # idle workers, so the busy ones are terminated (Python 3.11 has no public call for it).
        workers = list((getattr(pool, '_processes', None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in workers:
            process.terminate()
        raise
    pool.shutdown()
    return rows


def run_dask(spec: SweepSpec, base_files, folder, scheduler) -> list[dict]:
    """On an existing Dask distributed cluster (``scheduler``: its address, or a Client/LocalCluster).
    The workers must have this package set installed and see ``folder`` (a shared file system)."""
    from distributed import Client, as_completed as dask_completed
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [client.submit(run_scenario, s, spec.strategies, spec.duration, list(base_files),
                                 folder, pure=False, key=f'scenario-{s.index}-{time.time_ns()}')
                   for s in spec.scenarios]
        rows: list[dict] = []
        with _progress_bar(len(futures)) as bar:
            for future in dask_completed(futures):
                rows.extend(future.result())
                bar.update(1)
        return rows
    finally:
        if client is not scheduler:
            client.close()


# --- results ---------------------------------------------------------------------------------------------
def _sorted(rows: list[dict], strategies: Sequence[str]) -> list[dict]:
    order = {s: i for i, s in enumerate(strategies)}
    return sorted(rows, key=lambda r: (r['scenario'], order.get(r['strategy'], 99)))


def write_csv(path, rows: list[dict]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ('' if row.get(k) is None else row.get(k)) for k in columns})


def _stats(values) -> dict | None:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return None
    return {'n': int(len(v)), 'min': float(v.min()), 'p5': float(np.percentile(v, 5)),
            'median': float(np.median(v)), 'p95': float(np.percentile(v, 95)), 'max': float(v.max())}


def summarise(rows: list[dict], spec: SweepSpec) -> dict:
    per_strategy = {}
    for strategy in spec.strategies:
        mine = [r for r in rows if r['strategy'] == strategy]
        ok = [r for r in mine if not r.get('error')]
        per_strategy[strategy] = {
            'trials': len(mine), 'failed': len(mine) - len(ok),
            'false_trigger_rate': (float(np.mean([bool(r.get('false_trigger')) for r in ok])) if ok else None),
            'saturated_knee_rate': (float(np.mean([(r.get('knee_torque_vs_actuator_peak') or 0.0) > 0.999
                                                   for r in ok])) if ok else None),
            'bounced_rate': (float(np.mean([(r.get('airborne_time') or 0.0) > 0.0 for r in ok])) if ok else None),
            **{name: _stats(r.get(name) for r in ok) for name in SUMMARY_FIELDS}}
    return {'seed': spec.seed, 'count': spec.count, 'scenarios': len(spec.scenarios),
            'strategies': list(spec.strategies), 'duration_s': spec.duration,
            'definitions': {
                'peak_force_vs_none': 'whole-trial peak contact force / the no-buffer trial of the same scenario',
                'ratio_to_com_bound': 'whole-trial peak / (W + m v^2 / (2 d_cm)), d_cm the CoM travel: >= 1 '
                                      'for a trial whose CoM stops within its travel',
                'ratio_to_bound': 'whole-trial peak / (W + m v^2 / (2 d)), d the hip travel (not a lower '
                                  'bound: the CoM travels less than the hip)',
                'knee_torque_vs_actuator_peak': 'peak |knee torque| / the actuator peak (1 = saturated)',
                'airborne_time': 's the foot spent off the ground after the touchdown'},
            'per_strategy': per_strategy}


def write_figure(path, rows: list[dict], strategies: Sequence[str]) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    panels = (('peak_force_vs_none', 'peak force x none'), ('ratio_to_com_bound', 'peak force x CoM bound'),
              ('knee_torque_vs_actuator_peak', 'knee torque x actuator peak'),
              ('airborne_time', 'airborne after touchdown [ms]'))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.0))
    for ax, (key, label) in zip(axes, panels):
        data = []
        for s in strategies:
            v = [r.get(key) for r in rows if r['strategy'] == s and not r.get('error')]
            v = [x * (1000.0 if key == 'airborne_time' else 1.0) for x in v if x is not None]
            data.append(v or [np.nan])
        ax.boxplot(data, whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(strategies) + 1), [s.replace('_', '\n') for s in strategies], fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    fig.suptitle(f'{len({r["scenario"] for r in rows})} scenarios x {len(strategies)} strategies '
                 '(box: quartiles, whiskers: 5-95 %)', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_sweep(scenario_file, output_dir, base_files: Sequence[str] = (), jobs: int | None = None,
              scheduler=None) -> dict:
    """Expand, run and write a sweep; returns the paths and the summary."""
    spec = load_scenarios(scenario_file)
    os.makedirs(output_dir, exist_ok=True)
    folder = os.path.join(os.path.abspath(output_dir), 'scenarios')
    os.makedirs(folder, exist_ok=True)
    started = time.monotonic()
    base_files = [os.path.abspath(p) for p in base_files]
    if scheduler is not None:
        rows = run_dask(spec, base_files, folder, scheduler)
        engine = 'dask'
    else:
        rows = run_local(spec, base_files, folder, jobs or os.cpu_count() or 1)
        engine = f'local process pool ({jobs or os.cpu_count()} workers)'
    wall = time.monotonic() - started
    rows = _sorted(rows, spec.strategies)
    summary = summarise(rows, spec)
    summary['run'] = {'scenario_file': os.path.abspath(scenario_file), 'engine': engine,
                      'wall_time_s': wall, 'params_files': base_files, 'trials': len(rows)}
    paths = {'results': os.path.join(output_dir, 'results.csv'),
             'summary': os.path.join(output_dir, 'summary.json'),
             'figure': os.path.join(output_dir, 'robustness.png')}
    write_csv(paths['results'], rows)
    with open(paths['summary'], 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=1)
    write_figure(paths['figure'], rows, spec.strategies)
    return {'paths': paths, 'summary': summary, 'rows': rows}


def main_from_args(scenario_file: str, output_parent: str, params_files: Sequence[str], jobs: int | None,
                   scheduler: str | None) -> int:
    """``drop_trial --scenarios FILE``: 0 when every trial ran, 1 if any failed, 2 for a bad file."""
    import datetime as _dt
    try:
        load_scenarios(scenario_file)
    except ScenarioFileError as error:
        print(f'drop_trial: {error}', file=sys.stderr)
        return 2
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = os.path.abspath(os.path.join(output_parent, f'{stamp}_sweep'))
    if os.path.exists(run_dir):
        print(f'drop_trial: {run_dir} exists already; refusing to overwrite a run', file=sys.stderr)
        return 1
    import signal

    def interrupted(signum, frame):
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, interrupted)
    try:
        result = run_sweep(scenario_file, run_dir, params_files, jobs, scheduler)
    except KeyboardInterrupt:
        print('drop_trial: sweep interrupted; workers stopped', file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    s = result['summary']
    print(f"{s['run']['trials']} trials of {s['scenarios']} scenarios in {s['run']['wall_time_s']:.1f} s "
          f"({s['run']['engine']}); results {result['paths']['results']}")
    for strategy, figures in s['per_strategy'].items():
        vs_none = figures.get('peak_force_vs_none') or {}
        com = figures.get('ratio_to_com_bound') or {}
        print(f"  {strategy:18s} F/none median {vs_none.get('median', float('nan')):.3f} "
              f"p95 {vs_none.get('p95', float('nan')):.3f}; F/CoM bound median {com.get('median', float('nan')):.3f}; "
              f"failed {figures['failed']}, false triggers {figures['false_trigger_rate']}")
    failed = sum(f['failed'] for f in s['per_strategy'].values())
    return 1 if failed else 0
