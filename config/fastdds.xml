<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for running the ego2hands_ros nodes on one machine (see docs/transport.md).

  Fast DDS's built-in shared-memory transport has a 512 KB segment: an 800x448 rgb8 Image (1.08 MB)
  does not fit, so it is fragmented and sent over UDP instead (slow; with best-effort QoS most frames
  are lost at 30 Hz). This profile replaces the built-in transports with
    * a shared-memory transport with a 32 MB segment (about 30 full images in flight per participant), and
    * UDPv4 bound to the loopback interface only (used for what SHM cannot do; traffic never leaves the host).
  Consequence: processes using this profile only talk to processes on the same machine. For a
  multi-machine setup disable it (EGO2HANDS_FASTDDS_PROFILE=0).

  Enable: FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/fastdds.xml (Fast DDS 2.x, ROS 2 Jazzy);
          Fast DDS 3.x reads FASTDDS_DEFAULT_PROFILES_FILE. ego2hands_ros.transport.ros_env() sets both.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ego2hands_shm</transport_id>
        <type>SHM</type>
        <!-- 32 MiB (built-in: 512 KB). Holds every sample in flight from this participant. -->
        <segment_size>33554432</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>ego2hands_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="ego2hands_local" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>ego2hands_shm</transport_id>
          <transport_id>ego2hands_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
