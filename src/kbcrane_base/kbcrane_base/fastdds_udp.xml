<?xml version="1.0" encoding="UTF-8"?>
<!-- kbcrane's default Fast DDS profile (kbcrane_base.dds.use_udp_user_traffic_by_default).
     User data travels over UDP (every interface, so remote tools still work under SUBNET
     discovery), never over shared memory: over shared memory a peer killed while it holds its
     receive port's inter-process mutex stalls every publisher to it for 1-3 s inside publish().
     A participant announces itself every second, not every 3 s (Fast DDS's default): when a
     new participant's first exchange misses, it matches on the next announcement, so a new
     subscriber, a command line call or the live view waits at most about one period for its
     first sample (figures: bench/results.md, 'Discovery').
     Use your own file via FASTRTPS_DEFAULT_PROFILES_FILE; keep this locator list and the
     announcement period in it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="kbcrane_udp_user_traffic" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>0.0.0.0</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
