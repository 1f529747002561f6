"""One UDP MAVLink 2 link as PX4 runs it: bind an own port, send to a configured remote, and
switch the remote to whoever last sent us a packet."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import common as mavlink2


class UdpLink:
    def __init__(self, bind: tuple[str, int], remote: tuple[str, int], sysid: int, compid: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.remote = remote
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.sent = 0
        self.send_errors = 0

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, msg) -> None:
        try:
            self.sock.sendto(msg.pack(self.mav), self.remote)
            self.sent += 1
        except OSError:
            # Nobody listening yet (ICMP port unreachable on loopback): PX4 keeps sending too.
            self.send_errors += 1

    def receive(self):
        """All complete messages waiting on the socket (non-blocking)."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out          # e.g. ECONNREFUSED reported for an earlier send
            self.remote = addr
            try:
                msgs = self.mav.parse_buffer(data) or []
            except mavlink2.MAVError:
                continue
            out.extend(m for m in msgs if m.get_type() != "BAD_DATA")

    def close(self) -> None:
        self.sock.close()
