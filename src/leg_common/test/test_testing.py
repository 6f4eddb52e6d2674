"""leg_common.testing's UDP ports: a udp_multicast bus opened on one never meets an ephemeral socket."""
import itertools
import socket

from leg_common import testing
from leg_common.testing import ephemeral_port_range, free_udp_port


def dds_well_known(port: int) -> bool:
    """RTPS ports of domains 0..232 with participant ids below 95 (7400 + 250 d + {0, 1, 10 + 2p, 11 + 2p})."""
    offset = (port - 7400) % 250
    return port >= 7400 and (offset in (0, 1) or 10 <= offset < 200)


def test_ports_are_below_the_ephemeral_range_and_between_the_dds_ports():
    low, _ = ephemeral_port_range()
    ports = [free_udp_port() for _ in range(50)]
    assert len(set(ports)) == 50
    assert all(1024 <= port < low and not dds_well_known(port) for port in ports), ports


def test_a_port_someone_holds_is_passed_over(monkeypatch):
    held = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        held.bind(('', 0))          # an ephemeral socket, as Fast DDS's send sockets are
        port = held.getsockname()[1]
        # The quiet ports, with the held one first in line.
        monkeypatch.setattr(testing, '_quiet_udp_ports', lambda: [port, port + 1])
        monkeypatch.setattr(testing, '_port_counter', itertools.count())
        assert free_udp_port() == port + 1
    finally:
        held.close()
