"""Checks on a set of trials before their figures are compared (pure, no rclpy).

* ``rig_signature``: what makes two trials comparable besides the drop height: the leg (masses,
  lengths, gravity, touchdown pose), the foot pad and ground (contact model), the actuator and the
  command delay, from the parameters the bag recorded (else only what the reader knows: the leg).
  F / none is a ratio to the no-buffer trial of the same height AND rig: a 12 kg none beside an 8 kg
  cubic says nothing about the cubic. ``rig_groups`` numbers the rigs and says how they differ.
* ``free_run_after_release``: a lockstep bridge that lost lockstep after the release (a node stalled
  for longer than ``lockstep.timeout``) stepped the physics on the wall clock while the loop was not
  answering, so the drop measured the stall, not the strategy. Read from the bridge's latched
  /leg_sim_bridge/state (source ``free_run``) or its /diagnostics physics status (``state``,
  ``free_run_entries``), when the bag holds them.
"""
from __future__ import annotations

import math

# Parameters (as recorded under metadata['parameters'][section]) that define the rig. Drop height is
# compared separately (F / none pairs trials of one height).
_LEG_KEYS = ('leg.hip_mass', 'leg.thigh_mass', 'leg.shank_mass', 'leg.thigh_length', 'leg.shank_length',
             'leg.gravity', 'joints.touchdown_position', 'actuator.name', 'actuator.bus_delay')
_SIM_PREFIXES = ('contact.', 'model.', 'actuator.', 'motors.', 'delay.', 'physics.time_step')
_LABELS = {'mass': 'leg mass [kg]'}


def _rounded(value):
    if isinstance(value, float):
        return float(f'{value:.6g}') if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return tuple(_rounded(v) for v in value)
    return value


def rig_signature(data) -> tuple:
    """Sorted ((name, value), ...) of what defines ``data``'s rig (a TrialData)."""
    parameters = (data.metadata or {}).get('parameters') or {}
    items = {'mass': _rounded(float(data.mass))}
    leg = parameters.get('leg') or {}
    for key in _LEG_KEYS:
        if key in leg:
            items[key] = _rounded(leg[key])
    if data.link_masses is not None and 'leg.hip_mass' not in items:
        items.update(zip(('leg.hip_mass', 'leg.thigh_mass', 'leg.shank_mass'),
                         (_rounded(float(m)) for m in data.link_masses)))
    if not leg:
        items.update({'leg.thigh_length': _rounded(float(data.thigh_length)),
                      'leg.shank_length': _rounded(float(data.shank_length)),
                      'leg.gravity': _rounded(float(data.gravity))})
    sim = parameters.get('sim') or {}
    for key, value in sim.items():
        if key.startswith(_SIM_PREFIXES):
            items[f'sim.{key}'] = _rounded(value)
    return tuple(sorted(items.items()))


def _describe(value) -> str:
    if isinstance(value, tuple):
        return '[' + ', '.join(_describe(v) for v in value) + ']'
    return f'{value:g}' if isinstance(value, float) else str(value)


def rig_differences(a: tuple, b: tuple) -> list[str]:
    """'name: A vs B' for every rig parameter the two signatures disagree on (or only one has)."""
    first, second = dict(a), dict(b)
    lines = []
    for key in sorted(set(first) | set(second)):
        x, y = first.get(key, '(not recorded)'), second.get(key, '(not recorded)')
        if x != y:
            lines.append(f'{_LABELS.get(key, key)}: {_describe(x)} vs {_describe(y)}')
    return lines


def rig_groups(trials) -> tuple[list[int], list[str]]:
    """(rig number per trial, warnings): one warning line per rig beyond the first, saying how it
    differs from rig 1, and which trials it holds."""
    signatures: list[tuple] = []
    numbers = []
    for data in trials:
        signature = rig_signature(data)
        if signature not in signatures:
            signatures.append(signature)
        numbers.append(signatures.index(signature) + 1)
    warnings = []
    if len(signatures) > 1:
        def members(n):
            return ', '.join(f'{d.strategy} ({_source_name(d)})' for d, k in zip(trials, numbers) if k == n)
        warnings.append(f'the bags come from {len(signatures)} different rigs; F / none and tau / none are '
                        'computed only between trials of the same rig and drop height')
        warnings.append(f'rig 1: {members(1)}')
        for n in range(2, len(signatures) + 1):
            warnings.append(f'rig {n}: {members(n)}; differs from rig 1 in '
                            + '; '.join(rig_differences(signatures[0], signatures[n - 1])))
    return numbers, warnings


def _source_name(data) -> str:
    source = str(data.source).rstrip('/')
    return source.rsplit('/', 1)[-1] or source


FREE_RUN = 'free_run'
TRIAL_WINDOW = 1.0      # [s] after the release, when no end of buffering is recorded


def free_run_after_release(states, physics, phases, release: float | None = None) -> str:
    """'' if the bridge stayed in lockstep from the release to the end of buffering, else what it did.

    ``states``: [(stamp, source, release_time)] from /leg_sim_bridge/state; ``physics``: [(time,
    state, free_run_entries)] from the bridge's /diagnostics; ``phases``: [(time, phase)] of the
    controller (for the release and the end when the state topic is absent). Times in bag time (sim).
    """
    if release is None:
        releases = [r for _, _, r in states if r and r > 0.0]
        release = max(releases) if releases else None
    if release is None:
        falling = [t for t, p in phases if p in ('FALLING', 'BUFFERING')]
        release = falling[0] if falling else None
    if release is None:
        return ''
    ends = [t for t, p in phases if p == 'HOLD' and t > release]
    end = ends[0] if ends else release + TRIAL_WINDOW
    for stamp, source, _ in states:
        if source == FREE_RUN and release <= stamp <= end:
            return (f'the sim bridge free-ran (lost lockstep) {stamp - release:.3f} s after the release, '
                    'before the buffer ended: the physics did not wait for the loop')
    before = [entries for t, _, entries in physics if t < release and entries is not None]
    baseline = before[-1] if before else None
    for t, state, entries in physics:
        if t < release or t > end + TRIAL_WINDOW:      # diagnostics come at most once a period
            continue
        if state == FREE_RUN or (baseline is not None and entries is not None and entries > baseline):
            return (f'the sim bridge reported free-running (lost lockstep) after the release (its '
                    f'/diagnostics at {t - release:.3f} s: state {state}, free_run_entries {entries}): the '
                    'physics did not wait for the loop')
    return ''
