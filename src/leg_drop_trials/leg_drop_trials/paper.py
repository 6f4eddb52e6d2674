"""The paper's reported figures, printed beside ours (seed paper, Sections 3)."""
from __future__ import annotations

# Experiment (Figs. 12-13): velocity planning peak contact force / no-buffer peak.
FORCE_RATIO_VELOCITY_PLANNING = 0.671
# ADAMS simulation (Fig. 6): velocity planning peak knee torque / no-buffer peak.
TORQUE_RATIO_VELOCITY_PLANNING = 0.583
# Experiment: peak contact force in units of the leg weight ("1.5505 g"), and VMC of ref. [20] ("1.7 g").
PEAK_W_VELOCITY_PLANNING = 1.5505
PEAK_W_VMC = 1.7

PAPER_ROWS = {
    'velocity_planning': {'peak_force_vs_none': FORCE_RATIO_VELOCITY_PLANNING,
                          'peak_knee_torque_vs_none': TORQUE_RATIO_VELOCITY_PLANNING,
                          'peak_force_W': PEAK_W_VELOCITY_PLANNING},
    'vmc': {'peak_force_W': PEAK_W_VMC},
}
