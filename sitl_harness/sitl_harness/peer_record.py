"""What the emulator saw of its peer on the wire, for tests that check a companion's MAVLink
behaviour (`python -m sitl_harness autopilot --record FILE`): every SET_POSITION_TARGET_LOCAL_NED
as received (refused ones too), every command and the results answered, the peer's heartbeats,
and when the vehicle first armed and first entered OFFBOARD. Times are Unix seconds; a datagram's
time is the kernel's receive stamp (SO_TIMESTAMPNS), so the interval between setpoints is what
arrived at the socket, not when this process got round to reading it.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path


class PeerRecord:
    def __init__(self):
        self._lock = threading.Lock()
        self.setpoints: list[dict] = []
        self.commands: list[list] = []           # [t, command id]
        self.acks: list[list] = []               # [t, command id, MAV_RESULT]
        self.heartbeats: list[list] = []         # [t, MAV_TYPE, component id]
        self.armed_at: float | None = None
        self.offboard_since: float | None = None

    def on_message(self, t: float, msg) -> None:
        kind = msg.get_type()
        with self._lock:
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                self.setpoints.append({"t": t, "pos": [msg.x, msg.y, msg.z], "vel": [msg.vx, msg.vy, msg.vz],
                                       "yaw": msg.yaw, "type_mask": msg.type_mask,
                                       "frame": msg.coordinate_frame})
            elif kind in ("COMMAND_LONG", "COMMAND_INT"):
                self.commands.append([t, msg.command])
            elif kind == "HEARTBEAT":
                self.heartbeats.append([t, msg.type, msg.get_srcComponent()])

    def on_ack(self, t: float, command: int, result: int) -> None:
        with self._lock:
            self.acks.append([t, int(command), int(result)])

    def on_state(self, t: float, armed: bool, offboard: bool) -> None:
        if armed and self.armed_at is None:
            self.armed_at = t
        if offboard and self.offboard_since is None:
            self.offboard_since = t

    def to_json(self) -> dict:
        with self._lock:
            return {"setpoints": list(self.setpoints), "commands": list(self.commands), "acks": list(self.acks),
                    "heartbeats": list(self.heartbeats), "armed_at": self.armed_at,
                    "offboard_since": self.offboard_since}

    def write(self, path: Path) -> None:
        tmp = Path(str(path) + ".tmp")
        tmp.write_text(json.dumps(self.to_json()))
        tmp.replace(path)
