"""One UDP MAVLink 2 link as PX4 runs it: bind an own port, send to a configured remote, and
switch the remote to whoever last sent us a packet.

Optional MAVLink 2 message signing, as PX4 with `MAV_SIGN_CFG` set: every frame we send is signed;
incoming frames must be signed with the same key (and newer than their stream's last timestamp),
except the few message ids PX4 accepts unsigned (RADIO_STATUS, ADSB_VEHICLE, COLLISION). Everything
else unsigned or badly signed is ignored and counted per message name (`ignored_unsigned`,
`ignored_bad_signature`); with signing on, only a datagram carrying an accepted message moves the
reply address.
"""

from __future__ import annotations

import socket
import struct
import time
from collections import Counter
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

# PX4 mavlink_sign_control.cpp: accepted unsigned even when signing is required.
UNSIGNED_ALLOWED = frozenset({109, 246, 247})      # RADIO_STATUS, ADSB_VEHICLE, COLLISION
SIGNING_EPOCH = 1420070400                          # 1 Jan 2015; signing timestamps in 10 us since then


class SigningKeyError(ValueError):
    pass


def parse_signing_key(content: bytes, what: str = "signing key file") -> bytes:
    """Key file content -> 32-byte key: exactly 64 hex characters, surrounding whitespace ignored.
    The error never echoes the content."""
    want = f"{what} must hold the 32-byte secret key as exactly 64 hex characters"
    try:
        text = content.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SigningKeyError(f"{want} (it is not text; a raw binary key is not accepted)") from None
    if len(text) != 64 or any(c not in "0123456789abcdefABCDEF" for c in text):
        raise SigningKeyError(f"{want} (found {len(text)} characters)")
    return bytes.fromhex(text)


def load_signing_key(path, what: str = "signing key file") -> bytes:
    try:
        content = Path(path).read_bytes()
    except OSError as e:
        raise SigningKeyError(f"{what} {path}: {e.strerror or e}") from None
    return parse_signing_key(content, f"{what} {path}")


def signing_timestamp(now: float | None = None) -> int:
    return int(((time.time() if now is None else now) - SIGNING_EPOCH) * 100_000)


def message_name(msg_id: int) -> str:
    cls = mavlink2.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else f"MSG_{msg_id}"


# Linux's SO_TIMESTAMPNS (= its SCM_TIMESTAMPNS control message); Python's socket module lacks the name.
SO_TIMESTAMPNS = 35
_STAMP_SPACE = socket.CMSG_SPACE(struct.calcsize("qq"))


def _kernel_stamp(ancillary) -> float:
    """Unix time at which the kernel received the datagram; now, if it gave no stamp."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= 16:
            sec, nsec = struct.unpack("qq", data[:16])
            return sec + nsec * 1e-9
    return time.time()


class UdpLink:
    def __init__(self, bind: tuple[str, int], remote: tuple[str, int], sysid: int, compid: int,
                 signing_key: bytes | None = None, link_id: int = 0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        # The kernel stamps each datagram on arrival (read back in receive() as `msg.rx_stamp`).
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.sock.setblocking(False)
        self.remote = remote
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.sent = 0
        self.send_errors = 0
        # Fault injection (sitl_harness.faults): while set, every datagram in and out is dropped.
        self.blackout = False
        self.blackout_dropped = {"in": 0, "out": 0}
        self.ignored_unsigned: Counter = Counter()
        self.ignored_bad_signature: Counter = Counter()
        self._badsig_seen = 0
        if signing_key is not None:
            self.setup_signing(signing_key, link_id)

    @property
    def signing(self) -> bool:
        return self.mav.signing.secret_key is not None

    def setup_signing(self, key: bytes, link_id: int = 0) -> None:
        """What pymavlink's `mavfile.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=...)`
        does, on the bare MAVLink object (its timestamp is kept at wall-clock time, as PX4's is)."""
        if len(key) != 32:
            raise SigningKeyError("signing key must be 32 bytes")
        s = self.mav.signing
        s.secret_key = bytes(key)
        s.link_id = int(link_id)
        s.sign_outgoing = True
        s.timestamp = signing_timestamp()
        s.allow_unsigned_callback = self._allow_unsigned

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        # pymavlink calls this for unsigned frames and, right after counting it, for bad signatures.
        bad = mav.signing.badsig_count != self._badsig_seen
        self._badsig_seen = mav.signing.badsig_count
        if msg_id in UNSIGNED_ALLOWED:
            return True
        (self.ignored_bad_signature if bad else self.ignored_unsigned)[message_name(msg_id)] += 1
        return False

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, msg) -> None:
        if self.blackout:
            self.blackout_dropped["out"] += 1
            return
        if self.signing:
            # Never behind the wall clock: a receiver refuses a new stream over a minute old.
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, signing_timestamp())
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
                data, anc, _flags, addr = self.sock.recvmsg(65535, _STAMP_SPACE)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out          # e.g. ECONNREFUSED reported for an earlier send
            if self.blackout:
                self.blackout_dropped["in"] += 1
                continue
            if not self.signing:
                self.remote = addr
            try:
                msgs = self.mav.parse_buffer(data) or []
            except mavlink2.MAVError:
                continue
            good = [m for m in msgs if m.get_type() != "BAD_DATA"]
            stamp = _kernel_stamp(anc)
            for m in good:
                m.rx_stamp = stamp
            if good and self.signing:
                self.remote = addr
            out.extend(good)

    def close(self) -> None:
        self.sock.close()
