<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profiles of xy-contour's ROS processes (FASTRTPS_DEFAULT_PROFILES_FILE, set by
     xy_graph.core.environment unless the user set a file of their own).

     /xy/run_end: a node waits, before it exits, until every reader acknowledged its
     run-end markers (LockstepNode.flush_run_end). A reliable reader acknowledges when its
     writer's heartbeat asks it to, and Fast DDS's default heartbeat is seconds apart: the
     last node to exit waited its whole bound (0.5 s) on every run. A heartbeat every 20 ms
     on this topic's writers only (a marker or two per node a run) makes it milliseconds;
     no other topic's writers change.

     The log: Fast DDS's warnings and errors to stderr, not stdout (its default consumer
     writes them to stdout, where they mixed with what xyc prints there: a stopped peer's
     shared-memory port once put an error line before `xyc param get`'s value). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <publisher profile_name="/xy/run_end">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
      </times>
    </publisher>
  </profiles>
  <log>
    <use_default>FALSE</use_default>
    <consumer>
      <class>StdoutErrConsumer</class>
      <property>
        <name>stderr_threshold</name>
        <value>Log::Kind::Warning</value>
      </property>
    </consumer>
  </log>
</dds>
