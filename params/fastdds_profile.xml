<?xml version="1.0" encoding="UTF-8" ?>
<!-- fjedr_ros's Fast DDS profile: fjedr-experiment gives it to its nodes (FASTRTPS_DEFAULT_PROFILES_FILE)
     unless the environment names a profile already; for `ros2 run`, export it yourself.
     Only two timings change, both for a graph of a few nodes that start and stop in seconds
     (docs/graph.md, "Discovery and stopping"; bench/dds_profile.py measures the difference):
     - a participant announces itself every 0.5 s, not 3 s: one whose first announcements another
       missed (both starting at once on a busy machine) is found within half a second;
     - a reliable writer asks for acknowledgements every 0.1 s, not 3 s: a stopping node waits for
       its readers' acknowledgements (nodes/process.py), which otherwise came with the next 3 s
       heartbeat. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fjedr_ros_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="fjedr_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
