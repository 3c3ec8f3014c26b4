"""A Fast DDS profile that keeps ROS 2 processes on this machine, over UDP only.

``lfd demo`` must keep its simulated robot's commands on the machine it runs on, and off
Fast DDS's shared-memory transport (``docs/transport.md``: a peer killed under load can
leave a shared-memory lock that blocks ``publish()`` for 1 s). The obvious setting,
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, does the first but undoes the second:
with that range rmw_fastrtps chooses the participant's transports itself, loopback UDP
*and* shared memory, whatever ``FASTDDS_BUILTIN_TRANSPORTS`` or a profile says (checked on
the 2-core machine: the nodes then map ``/dev/shm/fastrtps_*``; its sockets are bound to
every interface).

This profile does both: its participants' only transport is UDPv4 on the loopback
interface (``interfaceWhiteList`` 127.0.0.1), so every socket is bound to 127.0.0.1 — none
can send on another interface — and there is no shared memory. Discovery is Fast DDS's
usual multicast, on the loopback interface. Processes with default settings on the same
machine still find these (checked both ways, a few seconds to discover).

Fast DDS 2.x (ROS 2 Jazzy) reads the profile named by ``FASTRTPS_DEFAULT_PROFILES_FILE``
when a process makes its first participant.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["LOOPBACK_UDP_PROFILE", "PROFILE_VARIABLE", "write_loopback_profile"]

#: Fast DDS's environment variable naming the XML profile file it loads.
PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"

#: The profile: UDPv4 bound to the loopback interface, no builtin (shared-memory) transport.
LOOPBACK_UDP_PROFILE = """\
<?xml version="1.0" encoding="UTF-8" ?>
<!-- lfd_ros: ROS 2 participants on this machine only, over UDPv4, without shared memory
     (lfd_ros/nodes/loopback_transport.py, docs/transport.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def write_loopback_profile(directory: Path) -> Path:
    """Write :data:`LOOPBACK_UDP_PROFILE` to ``directory/fastdds_udp_loopback.xml``
    (created if missing) and return the file's absolute path, for
    :data:`PROFILE_VARIABLE`."""
    directory.mkdir(parents=True, exist_ok=True)
    path = (directory / "fastdds_udp_loopback.xml").resolve()
    path.write_text(LOOPBACK_UDP_PROFILE)
    return path
