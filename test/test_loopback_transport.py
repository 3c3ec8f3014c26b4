"""The loopback-only UDP profile of ``lfd demo`` (lfd_ros.nodes.loopback_transport): a node
started with it binds every socket to 127.0.0.1 and maps no Fast DDS shared memory, and a
peer on default settings on the same machine still receives its messages; the demo uses
it unless the user chose the discovery."""

from __future__ import annotations

import os
import socket
import struct
from pathlib import Path

import pytest
from node_processes import BIN, stop
from sensor_msgs.msg import JointState

from lfd_ros.nodes import demo
from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.loopback_transport import PROFILE_VARIABLE, write_loopback_profile
from lfd_ros.nodes.qos import STATE_QOS

ROOT = Path(__file__).resolve().parents[1]


def udp_addresses(pid: int) -> list[str]:
    """The local addresses (ip:port) of process ``pid``'s UDP sockets."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    addresses = []
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            ip, port = fields[1].split(":")
            addresses.append(f"{socket.inet_ntoa(struct.pack('<I', int(ip, 16)))}:{int(port, 16)}")
    return sorted(addresses)


def shared_memory(pid: int) -> list[str]:
    lines = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return sorted({line.split()[-1] for line in lines if "/dev/shm/fastrtps_" in line})


@pytest.mark.skipif(not Path("/proc/self/net/udp").exists(), reason="needs Linux /proc")
def test_a_node_on_the_profile_stays_on_loopback_without_shared_memory(tmp_path: Path) -> None:
    import subprocess

    profile = write_loopback_profile(tmp_path)
    with unique_domain_id() as domain_id:
        # This process's participant: default settings (no profile), as another stack's.
        harness = RosHarness(domain_id=domain_id)
        states: list[JointState] = []
        harness.node("observer").create_subscription(JointState, "/joint_states",
                                                     states.append, STATE_QOS)
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), PROFILE_VARIABLE: str(profile)}
        for name in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
            env.pop(name, None)
        robot = subprocess.Popen([str(BIN / "sim_robot")], cwd=ROOT, env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            assert harness.spin_until(lambda: len(states) >= 5, 60), len(states)
            addresses = udp_addresses(robot.pid)
            mapped = shared_memory(robot.pid)
        finally:
            harness.shutdown()
            output = stop([robot])[0]
    assert addresses and all(a.startswith(("127.0.0.1:", "239.255.0.1:")) for a in addresses), (
        addresses)
    assert mapped == [], mapped
    assert robot.returncode == 0, output


def test_the_demo_uses_the_profile_unless_the_user_chose_the_discovery(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in demo.DISCOVERY_CHOICES:
        monkeypatch.delenv(name, raising=False)
    with demo._ros_domain(tmp_path) as (_, env):
        assert Path(env[PROFILE_VARIABLE]).read_text() == (
            tmp_path / "fastdds_udp_loopback.xml").read_text()
        assert "127.0.0.1" in Path(env[PROFILE_VARIABLE]).read_text()
        assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert PROFILE_VARIABLE not in os.environ  # restored afterwards
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    with demo._ros_domain(tmp_path / "chosen") as (_, env):
        assert PROFILE_VARIABLE not in env and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
