# The stopping guidance's opt-in fall extension (docs/leg_buffer_control.md, "Fall extension"): the foot
# moves away from the hip at the fall speed for 20 mm as the fall begins, then retracts. A controller
# setting, not a rig: use with drop_trial --params-file on any rig (drops shorter than ~45 mm land above
# the cubic with it).
buffer_controller:
  ros__parameters:
    stopping_guidance:
      fall_extension: 0.02
      fall_extension_share: 1.0
