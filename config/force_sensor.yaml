# Foot load cell: calibration (Eq. 14, from Table 3 by `force_sensor_calibrate`), ADC range, input source.
# The calibration and ADC sections are shared (/**): the sim bridge turns the axial load into volts
# through the inverse of the same fit, so driver and sim always agree.
/**:
  ros__parameters:
    calibration:
      gain: 67.3999            # [N/V]  Eq. 14: F = gain * V + offset
      offset: 4.0161           # [N]
      gravity: 9.806           # [m/s^2] used for the fit (Harbin, the paper's Table 3)
      r_squared: 0.962651      # fit statistics of Table 3, for the record
      rms_residual: 1.895106   # [N]
      max_residual: 3.525133   # [N]
      range_min: 4.903         # [N] the calibration's loads (Table 3: 0.5 .. 3.5 kg): the driver counts
      range_max: 34.321        # [N] samples beyond them on /diagnostics (Eq. 14 extrapolated there)
    adc:
      # The paper's cell was calibrated up to 34 N (Table 3); the rig's amplifier range must cover the
      # impact (thousands of N unbuffered), so the default range spans -0.5 .. 45 V (about -30 .. 3037 N).
      min_voltage: -0.5        # [V] readings below are flagged saturated
      max_voltage: 45.0        # [V] readings above are flagged saturated
      bits: 16                 # ADC resolution over [min_voltage, max_voltage]
force_sensor_driver:
  ros__parameters:
    source: topic              # topic (geometry_msgs/Vector3Stamped on foot_load_cell/voltage, volts in vector.z) or can (ADC board via python-can)
    frame_id: foot_load_cell
    sensor_data_qos: false     # true: best-effort sensor-data QoS on voltage in / force out
    input_timeout: 0.1         # [s] no sample for longer -> diagnostics ERROR
    max_stamp_lead: 1.0        # [s] a voltage stamped this far past the last one is rejected as from the future
                               #     (unless the stream goes on from there); stamps that go back and stay
                               #     (the sim bridge restarted) resynchronise, with an ERROR
    tare_samples: 100          # samples averaged by ~/tare
    zero_offset: 0.0           # [N] subtracted after calibration (set by ~/tare at run time)
    diagnostics_period: 1.0    # [s]
    can:
      interface: virtual       # python-can interface (socketcan on the robot)
      channel: adc0
      bitrate: 1000000
      port: 43114              # udp_multicast only (tests, bench): UDP port of the group, not the motors' 43113
      frame_id: 0x120          # arbitration id of the ADC frame
      extended_id: false
      byte_offset: 0           # where the sample starts in the data field
      data_type: int16         # int16, uint16, int32, uint32, float32
      byte_order: little       # little or big
      scale: 0.001             # [V per count] voltage = raw * scale + voltage_offset
      voltage_offset: 0.0      # [V]
