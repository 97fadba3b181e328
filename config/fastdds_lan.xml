<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for running the ego2hands_ros nodes on a robot that other hosts talk to (RViz,
  Foxglove bridges, camera drivers in another container or on a laptop). See docs/ros.md, "DDS profiles".

  Same large shared-memory transport as config/fastdds.xml (32 MB segment: full images between the
  processes on this host without fragmentation), plus UDPv4 on every interface, so participants on
  other hosts discover and reach the nodes. Fast DDS announces SHM locators only to participants on
  the same host; everything else goes over UDP. Large raw images sent across a network are fragmented
  into UDP datagrams: prefer image_transport's compressed topics across hosts.

  Enable: FASTRTPS_DEFAULT_PROFILES_FILE (Fast DDS 2.x, Jazzy) / FASTDDS_DEFAULT_PROFILES_FILE (3.x);
          `ego2hands run` and the launch file choose it with dds_profile:=lan (or auto, outside LOCALHOST).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ego2hands_shm</transport_id>
        <type>SHM</type>
        <segment_size>33554432</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>ego2hands_udp</transport_id>
        <type>UDPv4</type>
        <!-- larger socket buffers for the fragments of big messages (the kernel caps them at net.core.*mem_max) -->
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="ego2hands_lan" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>ego2hands_shm</transport_id>
          <transport_id>ego2hands_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
