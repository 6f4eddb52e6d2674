# The robustness sweep: 200 random rigs x the five strategies, in-process (drop_trial --scenarios FILE).
# Each random scenario draws every range below from the seed (the same file gives the same set);
# the figures, the format and how to bring your own rig: docs/leg_drop_trials.md ("Robustness sweeps").
description: heights 50-200 mm, hip 5-12 kg, every terrain, 0-3 ms command delay, 1-10 x sensor noise
seed: 12
count: 200
strategies: [none, velocity_planning, sigmoid, vmc, min_peak_force]
duration: 1.0                    # [s] after the release: fall (<= 0.2 s) + buffer + settling
params:                          # applied to every scenario (config/ format)
  leg_sim_bridge:
    ros__parameters:
      actuator:
        model: datasheet         # the RS04 of config/actuator.yaml, not PyBullet's ideal motor
ranges:
  - {key: drop_height, uniform: [0.05, 0.20]}                       # [m]
  - {key: '/**:leg.hip_mass', uniform: [5.0, 12.0]}                 # [kg] (default 8)
  - key: 'leg_sim_bridge:terrain'                                   # a ground and its values in range
    terrain: [concrete, wood, rubber_mat, grass_over_soil, forest_soil]
  - {key: 'leg_sim_bridge:delay.steps', integers: [0, 3], list: true}   # [1 ms steps] extra latency
  - {key: 'leg_sim_bridge:sensors.load_cell.noise_stddev', log_uniform: [0.003, 0.03]}   # [V] 1-10 x 0.003
  - {key: 'leg_sim_bridge:sensors.imu.accel_noise_stddev', uniform: [0.0, 0.5]}          # [m/s^2]
  - {key: 'leg_sim_bridge:sensors.seed', integers: [1, 1000000]}
