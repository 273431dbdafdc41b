<?xml version="1.0" encoding="UTF-8"?>
<!-- Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0. -->
<!--
  Fast DDS profile for a lossy network between hosts (docs/network.md):
  FASTDDS_DEFAULT_PROFILES_FILE=<share>/config/dds/fastdds_lossy_udp.xml.
  UDPv4 only (no shared memory: processes in network namespaces of one machine talk through
  the network), and reliable writers that announce what they sent every 20 ms instead of the
  default 3 s, readers that answer at once: a lost sample of a reliable topic (lockstep
  reports, team messages, assignments) is re-sent within ~20-40 ms, not seconds.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_only</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="omni_mm_lossy_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udp_only</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="omni_mm_lossy_writer" is_default_profile="true">
      <times>
        <initial_heartbeat_delay><sec>0</sec><nanosec>5000000</nanosec></initial_heartbeat_delay>
        <heartbeat_period><sec>0</sec><nanosec>20000000</nanosec></heartbeat_period>
        <nack_response_delay><sec>0</sec><nanosec>0</nanosec></nack_response_delay>
        <nack_supression_duration><sec>0</sec><nanosec>0</nanosec></nack_supression_duration>
      </times>
    </data_writer>
    <data_reader profile_name="omni_mm_lossy_reader" is_default_profile="true">
      <times>
        <initial_acknack_delay><sec>0</sec><nanosec>0</nanosec></initial_acknack_delay>
        <heartbeat_response_delay><sec>0</sec><nanosec>0</nanosec></heartbeat_response_delay>
      </times>
    </data_reader>
  </profiles>
</dds>
