import socket
import time
from pathlib import Path

import pytest

from sitl_harness.ports import free_port

FIXTURES = Path(__file__).parent / "fixtures"



class GroundClient:
    """A bare pymavlink offboard client on loopback: binds a port the autopilot sends to."""

    def __init__(self, port: int):
        from pymavlink.dialects.v20 import common as mavlink2

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.02)
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.peer = None
        self.heartbeat = None
        self.acks = []
        self.texts = []

    def poll(self, duration: float = 0.0):
        """Receive for `duration` seconds (at least one read); returns the messages."""
        out = []
        end = time.time() + duration
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
                self.peer = addr
                for m in self.mav.parse_buffer(data) or []:
                    out.append(m)
                    kind = m.get_type()
                    if kind == "HEARTBEAT":
                        self.heartbeat = m
                    elif kind == "COMMAND_ACK":
                        self.acks.append(m)
                    elif kind == "STATUSTEXT":
                        self.texts.append(m.text)
            except socket.timeout:
                pass
            if time.time() >= end:
                return out

    def wait(self, pred, timeout: float, what: str = "condition", tick=None):
        end = time.time() + timeout
        while time.time() < end:
            if tick is not None:
                tick()
            self.poll(0.02)
            if pred():
                return True
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def send(self, msg):
        self.sock.sendto(msg.pack(self.mav), self.peer)

    def command(self, cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))

    def setpoint(self, n=0.0, e=0.0, d=-2.0, frame=1, mask=0x09F8, yaw=0.0):
        self.send(self.mav.set_position_target_local_ned_encode(0, 1, 1, frame, mask, n, e, d,
                                                                0, 0, 0, 0, 0, 0, yaw, 0))

    def close(self):
        self.sock.close()


@pytest.fixture
def fixture_scene_path():
    return FIXTURES / "line_scene.json"


@pytest.fixture
def link():
    """(autopilot factory, client): the autopilot sends to the client's port, as PX4 sends to 14540."""
    from sitl_harness.autopilot import Autopilot

    port = free_port()
    client = GroundClient(port)
    started = []

    def make(params=None):
        ap = Autopilot(params, bind=("127.0.0.1", 0), remote=("127.0.0.1", port)).start()
        started.append(ap)
        client.wait(lambda: client.heartbeat is not None, 5.0, "first heartbeat")
        return ap

    yield make, client
    for ap in started:
        ap.stop()
    client.close()
