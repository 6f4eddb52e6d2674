# A rig nobody tuned for, for benchmarks off the default one (drop_trial --params-file): forest soil
# (the controller is not told), a 10.5 kg hip (8 kg in Table 2), one step of extra command latency and
# 10 x the load cell's noise. Use with --heights 180.
/**:
  ros__parameters:
    leg:
      hip_mass: 10.5
leg_sim_bridge:
  ros__parameters:
    contact:
      terrain: forest_soil
    delay:
      steps: [1]
      weights: [1.0]
    sensors:
      load_cell:
        noise_stddev: 0.03
