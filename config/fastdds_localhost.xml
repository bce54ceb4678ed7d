<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14) participant profile for rov_control on one machine.

  Used through FASTRTPS_DEFAULT_PROFILES_FILE by `rov run` and by the node tests, together with
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (which keeps discovery on loopback).

  With the defaults (one participant announcement every 3 s, 5 initial announcements 100 ms
  apart) a late-joining subscriber can wait about 3 s for its first message. Announcing every
  250 ms, with 10 fast initial announcements 20 ms apart, makes discovery on loopback take tens of
  milliseconds. The lease (how long a silent participant is kept) is 5 s, so a killed process is
  forgotten quickly.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rov_control_localhost" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>5</sec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period>
              <sec>0</sec>
              <nanosec>20000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
