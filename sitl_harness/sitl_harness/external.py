"""Vehicle state from a real PX4 (e.g. `make px4_sitl sihsim_quadx`) over MAVLink telemetry.

Same read interface as Autopilot (snapshot / drain_truth / drain_setpoints), filled from
HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE and POSITION_TARGET_LOCAL_NED. Listen on PX4's GCS link
(default `udpin:127.0.0.1:14550`) so the companion keeps the offboard link (14540) to itself.
PX4's local origin is taken as the scene's home (the vehicle must boot at uav_start).

With `ground_truth_url` (SIH's display link, `udpin:127.0.0.1:19410`, HIL_STATE_QUATERNION at 25 Hz),
`drain_truth()` returns the simulator's true state (NED from the first sample, where the vehicle rests
after boot), so contacts are judged on where the vehicle really was; `snapshot()` stays PX4's own
estimate, the state the flight stack and the companion see. Without it both are the estimate.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np

from .autopilot import SetpointRecord, Truth
from .frames import euler_to_quat


class ExternalVehicle:
    def __init__(self, url: str = "udpin:127.0.0.1:14550", source_system: int = 245,
                 ground_truth_url: str | None = None):
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(url, source_system=source_system, dialect="common")
        self.gt_conn = (mavutil.mavlink_connection(ground_truth_url, source_system=source_system, dialect="common")
                        if ground_truth_url else None)
        self._gt = deque(maxlen=200000)
        self._gt_ref = None
        self._gt_last = None
        self.ground_truth_samples = 0
        self._gt_thread = threading.Thread(target=self._run_gt, name="px4-ground-truth", daemon=True)
        self._lock = threading.Lock()
        self._truth = deque(maxlen=200000)
        self._setpoints = deque(maxlen=200000)
        self._snapshot = None
        self._armed, self._custom_mode = False, 0
        self._euler = np.zeros(3)
        self._landed = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="px4-telemetry", daemon=True)
        self.messages = 0

    def start(self):
        self._thread.start()
        if self.gt_conn is not None:
            self._gt_thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=3.0)
        self.conn.close()
        if self.gt_conn is not None:
            self._gt_thread.join(timeout=3.0)
            self.gt_conn.close()

    @property
    def truth_source(self) -> str:
        return "sih_ground_truth" if self.ground_truth_samples else "px4_estimate"

    def snapshot(self):
        with self._lock:
            return self._snapshot

    def true_snapshot(self):
        """The latest SIH ground-truth sample, or None without one."""
        with self._lock:
            return self._gt_last

    def drain_truth(self):
        """Ground truth when SIH reports it, else PX4's estimate."""
        with self._lock:
            src = self._gt if self.ground_truth_samples else self._truth
            out = list(src)
            src.clear()
        return out

    def drain_estimate(self):
        """PX4's own estimate, while ground truth is what drain_truth returns (else nothing)."""
        with self._lock:
            if not self.ground_truth_samples:
                return []
            out = list(self._truth)
            self._truth.clear()
        return out

    def _run_gt(self) -> None:
        while not self._stop.is_set():
            msg = self.gt_conn.recv_match(type="HIL_STATE_QUATERNION", blocking=True, timeout=0.1)
            if msg is not None:
                self.handle_ground_truth(msg, time.time())

    def handle_ground_truth(self, msg, stamp: float) -> None:
        """Fold one HIL_STATE_QUATERNION (SIH's true state) into the ground-truth record (public for tests)."""
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        if self._gt_ref is None:
            self._gt_ref = (lat, lon, alt)
        lat0, lon0, alt0 = self._gt_ref
        r = 6371000.0             # PX4 MapProjection's earth radius: the EKF's local frame uses the same
        pos = np.array([math.radians(lat - lat0) * r, math.radians(lon - lon0) * r * math.cos(math.radians(lat0)),
                        -(alt - alt0)])
        vel = np.array([msg.vx, msg.vy, msg.vz]) * 1e-2
        w, x, y, z = msg.attitude_quaternion
        euler = np.array([math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                          math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
                          math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])
        t = Truth(stamp, msg.time_usec * 1e-6, pos, vel, np.array([w, x, y, z]), euler, self._armed,
                  self._custom_mode, self._landed)
        with self._lock:
            self._gt.append(t)
            self._gt_last = t
            self.ground_truth_samples += 1

    def drain_setpoints(self):
        with self._lock:
            out = list(self._setpoints)
            self._setpoints.clear()
        return out

    def _run(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            now = time.time()
            if now - last_hb > 1.0:          # announce ourselves as a GCS so PX4 keeps the link
                last_hb = now
                try:
                    self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
                except OSError:
                    pass
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            self.messages += 1
            self.handle(msg, time.time())

    def handle(self, msg, stamp: float) -> None:
        """Fold one telemetry message into the state (public for tests)."""
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.autopilot == 12:
            self._armed = bool(msg.base_mode & 128)
            self._custom_mode = msg.custom_mode
        elif kind == "ATTITUDE":
            self._euler = np.array([msg.roll, msg.pitch, msg.yaw])
        elif kind == "EXTENDED_SYS_STATE":
            self._landed = msg.landed_state == 1
        elif kind == "LOCAL_POSITION_NED":
            t = Truth(stamp, msg.time_boot_ms * 1e-3, np.array([msg.x, msg.y, msg.z]),
                      np.array([msg.vx, msg.vy, msg.vz]), euler_to_quat(*self._euler), self._euler.copy(),
                      self._armed, self._custom_mode, self._landed)
            with self._lock:
                self._snapshot = t
                self._truth.append(t)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            ign = msg.type_mask
            pos = np.array([msg.x, msg.y, msg.z]) if not ign & 0x7 else np.full(3, math.nan)
            vel = np.array([msg.vx, msg.vy, msg.vz]) if not ign & 0x38 else np.full(3, math.nan)
            with self._lock:
                self._setpoints.append(SetpointRecord(stamp, pos, vel, msg.yaw))
