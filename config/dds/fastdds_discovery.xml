<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults for the project's processes (scripts/env.sh and drop_trial export
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set). Only discovery timing: a
  participant that misses another's start-up announcements otherwise waits for the next periodic one,
  3 s by default, which was most of a drop trial's start-up (measured 3.8-4.1 s to see the driver,
  controller and recorder, 1.1-3.1 s with this file). Transports and the discovery range stay as the
  rmw sets them (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: nothing leaves the machine).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="leg_buffer_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
          <leaseDuration><sec>10</sec></leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
