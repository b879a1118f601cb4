<?xml version="1.0" encoding="UTF-8"?>
<!--
  twor_sim's default Fast DDS profile (docs/networking.md, "The late match"): every participant
  announces itself every 0.5 s instead of Fast DDS's 3 s. Fast DDS 3.2.2 sends a new
  participant's first announcement before it can receive; the one reply a running participant
  sends back may be dropped, and the two then meet at the running participant's next periodic
  announcement. With 0.5 s that is at most ~0.9 s late instead of up to 3 s.

  Only the announcement period is set: no transport, no peers, no QoS. rmw_fastrtps loads this
  file (FASTDDS_DEFAULT_PROFILES_FILE) first and applies ROS_AUTOMATIC_DISCOVERY_RANGE,
  ROS_STATIC_PEERS and its own QoS on top, so LOCALHOST stays LOCALHOST.
  The project's starters name this file only when neither FASTDDS_DEFAULT_PROFILES_FILE nor
  FASTRTPS_DEFAULT_PROFILES_FILE is set (twor_sim.discovery).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="twor_sim_discovery" is_default_profile="true">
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
  </profiles>
</dds>
