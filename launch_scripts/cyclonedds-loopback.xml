<?xml version="1.0" encoding="UTF-8"?>
<!-- vsmsync's Cyclone DDS configuration: all traffic stays on this machine.
     Interface lo only, no multicast, discovery by unicast to 127.0.0.1 over the port range of
     participant indices 0..MaxAutoParticipantIndex (a run of N nodes needs N+1 indices; 119
     is the largest index whose ports, 7410 + 250 d + 2 i, stay inside domain d's range), and
     a short lease so a killed process is noticed within 2 s.
     Every vsmsync binary uses this file (it is compiled in) unless CYCLONEDDS_URI is set. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
      <LeaseDuration>1.5s</LeaseDuration>
    </Discovery>
    <Sizing>
      <!-- Each receive thread's buffer: 256 kB instead of Cyclone's 1 MB. Over a run the
           thread writes through all of it, so it is resident memory of every process (two
           receive threads each); a run's datagrams are small (a lockstep sample is well under
           1 kB) and Cyclone adds a buffer when one is full. The chunk size (128 kB, the most
           one datagram may take) is Cyclone's default, so a foreign peer's 64 kB datagrams
           still fit. Measured in bench/README.md ("Memory"). -->
      <ReceiveBufferSize>256kB</ReceiveBufferSize>
    </Sizing>
    <Internal>
      <!-- A writer-history limit that does not adapt: every writer keeps Cyclone's initial
           one, WhcHighInit (30 kB), for its life; WhcHigh (VSM_BUS_WHC_BYTES in
           transport/vsm_bus.h) is only the ceiling an adaptive one would grow to. A node
           computes in Cyclone's receive thread, where a write must never block: there it
           writes with vsm_bus_try_write and hands a write the full history refused to its
           main thread (docs/protocol.md, section 3). WhcHighInit 4MB was measured
           (bench/README.md): fewer acknowledgements, slower steps. -->
      <Watermarks>
        <WhcAdaptive>false</WhcAdaptive>
        <WhcHigh>4MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
