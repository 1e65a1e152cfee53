<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings for the cartpole graph (graph.py points FASTRTPS_DEFAULT_PROFILES_FILE here).
  Fast DDS's defaults lose samples between processes at lockstep speed: a participant's
  shared-memory port queue overflows when a reader (the recorder) falls behind on many small
  messages, and reliable recovery then waits for the writer's heartbeat (3 s by default).
  A larger segment and port queue keep the samples; a 20 ms heartbeat recovers any loss fast.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cartpole_shm</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
      <port_queue_capacity>4096</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>cartpole_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cartpole_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cartpole_shm</transport_id>
        <transport_id>cartpole_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="cartpole_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
