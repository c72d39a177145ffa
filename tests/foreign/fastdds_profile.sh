#!/usr/bin/env bash
# fastdds_profile.sh: a Fast DDS (2.x) XML profile that keeps a Fast DDS participant on this
# machine, the counterpart of launch_scripts/cyclonedds-loopback.xml for a foreign client
# (docs/protocol.md, "Reading a run from your own program"):
#   - one UDPv4 transport whitelisted to 127.0.0.1, the builtin transports (UDPv4 on every
#     interface, shared memory) off;
#   - unicast locators on 127.0.0.1 only and no multicast locator, so nothing is sent to or
#     joined on a multicast group;
#   - initial peers: 127.0.0.1 on the unicast discovery port of every participant index
#     0..119 of the domain (7410 + 250 D + 2 i, the RTPS port mapping Cyclone uses too), as the
#     shipped Cyclone configuration does;
#   - a participant announcement every second (Fast DDS: 3 s): a run's processes send discovery
#     only to each other and answer others, so a run that starts after this participant finds
#     it at its next announcement;
#   - a 3 s lease (Fast DDS: 20 s), near the run's own 1.5 s: a client that is stopped or
#     killed is dropped within 3 s.
#   tests/foreign/fastdds_profile.sh DOMAIN > profile.xml     (profile name: vsm_loopback)
set -euo pipefail
usage() { echo "usage: fastdds_profile.sh DOMAIN   (a DDS domain id, 0..229)" >&2; exit 2; }
(($# == 1)) || usage
if ! [[ $1 =~ ^[0-9]+$ ]] || (($1 > 229)); then usage; fi
domain=$1
cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback-only, multicast-free Fast DDS profile for vsmsync's DDS domain $domain
     (made by tests/foreign/fastdds_profile.sh). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>vsm_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="vsm_loopback">
      <domainId>$domain</domainId>
      <rtps>
        <userTransports>
          <transport_id>vsm_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>3</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
XML
for ((i = 0; i <= 119; i++)); do
  echo "            <locator><udpv4><address>127.0.0.1</address><port>$((7410 + 250 * domain + 2 * i))</port></udpv4></locator>"
done
cat <<XML
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
XML
