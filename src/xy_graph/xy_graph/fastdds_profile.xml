<?xml version="1.0" encoding="UTF-8"?>
<!--
  The Fast DDS profile of the recorder's process (FASTRTPS_DEFAULT_PROFILES_FILE, set by
  xy_graph.core.environment.receive_over_loopback_udp unless the caller set a profile).

  Its participant receives its topics over UDP on the loopback interface only, not over
  Fast DDS's shared-memory transport, which rmw_fastrtps_cpp adds beside UDP under
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The reason: in Fast DDS 2.14 a listener that
  stops for longer than the shared-memory health check (1 s, fixed under LOCALHOST) has its
  port marked dead by its peers, who make new ports under the same name; when the stopped
  process resumes it makes its own, and a writer can be left sending into a port file that
  is already deleted, for good: the reliable protocol cannot repair what never arrives.
  A frozen (SIGSTOP) or starved recorder lost one writer's messages so. Over UDP a stopped
  listener's socket overflows instead and the reliable protocol sends again what it missed.
  The other nodes keep shared memory: with every node on UDP the lockstep ran 18 % slower
  here, and a stopped node other than the recorder ends the run anyway.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="xy_contour_loopback" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
</profiles>
