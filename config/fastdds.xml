<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every imp_ros process (FASTRTPS_DEFAULT_PROFILES_FILE: tools/env.sh, the
     bringup, the tests). A reliable writer sends a heartbeat every 0.1 s instead of Fast DDS's 3 s,
     so a subscriber that fell behind (the recorder, starved on a loaded machine) has what it missed
     repaired, and a stopping node has its messages acknowledged (nodes/runner.py), within 0.1 s. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="imp_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
