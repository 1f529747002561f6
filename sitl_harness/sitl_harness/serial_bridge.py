"""A serial line for the companion's MAVLink link, as on a vehicle (companion ↔ flight controller
TELEM port): a pseudo-terminal pair whose far end is bridged to the autopilot's UDP link.

The companion opens the pty's device (`serial:/dev/pts/N:921600`); the bridge binds the UDP port the
autopilot sends to (the port the companion would bind on UDP), writes every datagram's bytes to the
pty and sends whatever the companion writes back to the autopilot's address. MAVLink is a byte
stream on a serial line; both parsers keep partial frames across reads.
"""

from __future__ import annotations

import os
import select
import socket
import threading
import tty

BAUD = 921600


class PtyUdpBridge:
    def __init__(self, udp_port: int, host: str = "127.0.0.1"):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)              # no echo, no line discipline before the companion opens it
        self.device = os.ttyname(self.slave)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, udp_port))
        self.peer = None                    # the autopilot's address: the last datagram's source
        self.counts = {"udp_to_serial_bytes": 0, "serial_to_udp_bytes": 0, "dropped_no_peer": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="pty-udp-bridge", daemon=True)

    @property
    def url(self) -> str:
        return f"serial:{self.device}:{BAUD}"

    def start(self) -> "PtyUdpBridge":
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.sock, self.master], [], [], 0.05)
            if self.sock in ready:
                data, self.peer = self.sock.recvfrom(65535)
                try:
                    os.write(self.master, data)
                    self.counts["udp_to_serial_bytes"] += len(data)
                except OSError:
                    pass
            if self.master in ready:
                try:
                    data = os.read(self.master, 65535)
                except OSError:             # the companion closed its end (EIO): nothing to read now
                    data = b""
                    self._stop.wait(0.05)
                if data and self.peer is not None:
                    self.sock.sendto(data, self.peer)
                    self.counts["serial_to_udp_bytes"] += len(data)
                elif data:
                    self.counts["dropped_no_peer"] += len(data)

    def stop(self) -> dict:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.sock.close()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        return dict(self.counts, device=self.device)
