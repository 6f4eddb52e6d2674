# buffer_controller: strategy, contact detection, profile parameters, VMC gains.
# The leg (geometry, masses, joint names and limits) comes from leg.yaml.
buffer_controller:
  ros__parameters:
    # none | velocity_planning (the paper's cubic, Eq. 12) | sigmoid (the bench's S-curve on the hip)
    # | vmc (virtual spring-damper, ref. [20]) | min_peak_force (constant CoM deceleration planned
    #   through the foot pad: joints start from rest, no ringing; docs/leg_buffer_control.md)
    # | stopping_guidance (constant deceleration to go on the measured state: no pad model)
    strategy: velocity_planning
    start_phase: IDLE            # IDLE (wait for ~/arm or a free fall) or ARMED (trigger on the first touchdown)
    arm_on_free_fall: true       # a free fall seen on /imu arms the touchdown trigger (IDLE/ARMED -> FALLING)
    input_timeout: 0.01          # [s] force or joint data older than this -> zero-velocity hold, FAULT
                                 #     (10 samples at 1 kHz; with check_period the FAULT comes <= 14 ms
                                 #     after the last sample, inside the 20 ms the robot allows)
    max_stamp_lead: 1.0          # [s] a /foot_force stamped this far ahead of the node clock is rejected as
                                 #     from the future; stamps that go back this far behind and stay
                                 #     (the sim bridge restarted) resynchronise the time base
    recover_on_fresh_input: true # a stale-input FAULT clears when both streams are fresh again
    joint_limit_margin: 0.02     # [rad] a joint stops this far before its limit
    plan_fallback: cubic         # cubic | fault: a touchdown the strategy cannot plan for is buffered by the
                                 #   paper's cubic (Eq. 12), never held rigid (fault: the old FAULT + hold)
    command_lead_time: 0.001     # [s] plans are evaluated one control period ahead: a rate commanded
                                 #     at a sample acts over the next period (zero-order hold)
    contact:
      force_threshold: 40.0      # [N] touchdown when the axial load rises above this
      release_threshold: 15.0    # [N] the foot counts as unloaded below this (the trigger re-arms only via reset)
      debounce_samples: 1        # samples above the threshold (1: react on the crossing sample)
      force_rate_threshold: 0.0  # [N/s] also trigger on a steeper rise; 0 disables
      force_rate_min_force: 10.0 # [N] the rate trigger needs at least this load
      persistence_time: 0.0      # [s] the load stays above the threshold this long (0: the debounce alone)
      confirmation: none         # none | imu | imu_or_joints: a load rise counts only if the leg feels it
                                 #   (IMU specific force rises by imu_deceleration, or a joint rate moves)
      confirmation_window: 0.005 # [s] an unconfirmed load rise is rejected as a glitch after this
      imu_deceleration: 1.0      # [m/s^2] ~ 19 N on the 19 kg leg: the IMU rise a real contact gives
      joint_rate_change: 0.05    # [rad/s] joint-rate change of the held joints that confirms (imu_or_joints)
    free_fall:
      acceleration_threshold: 3.0  # [m/s^2] |specific force| below this is free fall (1 g = 9.81)
      min_duration: 0.03           # [s]
    touchdown:
      drop_height: 0.1           # [m] fallback touchdown speed sqrt(2 g h) = 1.40 m/s when no fall was seen
      min_speed: 0.2             # [m/s] clamps of the estimate
      max_speed: 5.0             # [m/s]
    velocity_planning:
      duration: 0.3              # [s] T of Eq. 12
      end_acceleration: 3.0      # [m/s^2] a_end of Eq. 12
    sigmoid:
      duration: 0.3              # [s]
      steepness: 10.0            # logistic k
    min_peak_force:
      stroke: 0.228              # [m] hip travel relative to the foot (the cubic plans 0.2325 m at 1.4 m/s);
                                 #     capped by the joint limits from the touchdown pose
      contact_stiffness: 100000.0  # [N/m] foot pad stiffness the plan assumes: the rubber foot on rigid
                                 #     ground (its own assumption; the sim's terrain is not told to it)
      contact_damping: 0.0       # [N s/m] linear pad damping the plan assumes (a kelvin_voigt sim: contact.damping)
      hunt_crossley_damping: 0.7 # [s/m] Hunt-Crossley pad damping the plan assumes (the same rubber foot)
      end_ramp_time: 0.02        # [s] raised-cosine fall of the force to the weight at the end
      start_time_constant: 0.002 # [s] joint spin-up at touchdown (0 = delta_p / |v|, the fastest without force
                                 #     overshoot, ~2 ms here); a floor of 2 ms is what the 150 N m motors follow
                                 #     on stiffer pads, where faster starts saturate the hip motor and set the
                                 #     pad ringing (bench/results/drop_trial_targets.md)
      estimate_stiffness_samples: 0  # >0: after this many loaded samples re-plan once with the pad stiffness
                                 #     estimated from them (pad_estimate.py); 0: trust contact_stiffness
    stopping_guidance:            # constant deceleration to go, closed on the measured state (no pad model;
                                  #   docs/leg_buffer_control.md); torques from config/actuator.yaml
      stance_control: spin_up_then_force # spin_up_then_force (joint_rates for force_switch_time, then a
                                  #   force source in effort mode: soft ground gets the compression it needs)
                                  #   | joint_rates (velocity mode + feed-forward torque) | task_impedance
                                  #   (effort mode along the hip height only: hip compliant, no force along x1)
      stroke_fraction: 0.9        # of the hip travel the joint limits allow from the touchdown pose
      torque_fraction: 0.9        # of the actuator peak torque after the spin-up
      spin_up_time: 0.005         # [s] the full peak torque may be used this long after touchdown
      retraction_profile: quadratic # pre-contact foot retraction: quadratic (rate v^2 / (4 retraction_foot_speed)
                                  #   of the fall speed v: retracts late, less than half the travel of proportional
                                  #   for the same foot speed at the contact) | proportional (rate = retraction
                                  #   x v, the default until 2026-12-25) | none (the joints hold in the fall)
      retraction_foot_speed: 2.0  # [m/s] quadratic: the foot falls at v - v^2/(4 v_f), at most this (12.5 %
                                  #   of the fall speed retracted at 1 m/s, 25 % at 2 m/s)
      retraction: 0.2             # proportional: share of the fall speed (0: hold in the fall)
      retraction_limit: 0.05      # [m] most retraction before the contact
      fall_extension: 0.0         # [m] foot extension away from the hip early in the fall, before the
                                  #   retraction: off by default (a bet on the drop: ground nearer than it
                                  #   reaches is met faster; bench/results/fall_extension.md)
      fall_extension_share: 1.0   # the foot extends at this share of the fall speed meanwhile
      impedance_damping: 1000.0   # [N s/m] task_impedance: damping of the hip height rate
      force_switch_time: 0.01     # [s] spin_up_then_force: velocity-mode spin-up this long after touchdown
      force_model: inverse_dynamics # effort stances: the push that makes the GROUND force the demand (the
                                  #   pinned-foot leg's inverse dynamics: link masses, the CoM share, the
                                  #   rotors' reflected inertia) | static (the push taken as the ground force,
                                  #   Eq. 4 for a massless leg: the default until 2026-12-25, with damping 300)
      force_damping: 150.0        # [N s/m] spin_up_then_force: damping of the hip height rate in the force phase
      hold_time: 0.6              # [s] after touchdown: stand in the stopped pose, weight fed forward
      hold_stiffness: 20.0        # [1/s] position term of the stand (joint rate per rad of drift)
    vmc:
      stiffness: 800.0           # [N/m] virtual vertical spring at the hip
      damping: 120.0             # [N s/m] virtual damper (peak barely depends on the gains: bench/results)
      duration: 1.0              # [s] under VMC before the zero-velocity hold
      gravity_compensation: true # add the hip + thigh weight to the virtual force
    none:
      duration: 0.3              # [s] BUFFERING (joints held) before HOLD, to compare with the plans
    sensor_data_qos: false
    check_period: 0.004          # [s] staleness check (also fires when /foot_force stops)
    input_alignment_wait: 0.02   # [s wall] sim time only: a force sample waits this long for its step's
                                 #     joint states and IMU (the bridge stamps all of a step alike;
                                 #     DDS may deliver the driver's /foot_force first under load)
    diagnostics_period: 1.0      # [s]
    rehearse_at_start: true      # a synthetic drop through a scratch controller at start-up: the first
                                 #     touchdown then runs warm code (0.3-0.5 ms less on this machine)
    rehearse_while_falling: true # after each falling sample's command, unless the next sample is due:
                                 #     the touchdown's planning on a scratch strategy, so the touchdown
                                 #     sample runs warm (cold it took about twice as long in the loop
                                 #     process); commands unchanged
