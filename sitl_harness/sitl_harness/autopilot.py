"""PX4-compatible autopilot: MAVLink links + commander + controller + JSBSim, stepped in real time.

A background thread steps the physics at `physics_rate_hz`, drains the UDP links between steps,
answers commands as PX4 v1.16 does (see commander.py and ../shared/STACK.md) and streams
telemetry. The harness reads the true state through `snapshot()` / `drain_truth()`.
"""

from __future__ import annotations

import math
import select
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .commander import SEV_WARNING, Commander, Result
from .estimator import EstimatorError
from .control import MulticopterController
from .mavlink_link import UdpLink
from .offboard_codec import SetpointRefused, decode_position_target
from .params import Params
from .peer_record import PeerRecord
from .px4_modes import base_mode, custom_mode
from .vehicle import QuadFDM

MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4 = 2, 12
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
CMD_ARM, CMD_SET_MODE, CMD_TAKEOFF, CMD_LAND = 400, 176, 22, 21
CMD_REQUEST_MESSAGE, CMD_REQUEST_CAPS, CMD_SET_INTERVAL, CMD_GET_HOME = 512, 520, 511, 410
FORCE_MAGIC = 21196
# SYS_STATUS sensors: gyro, accel, mag, baro, GPS, rate/attitude/yaw/z/xy control, motors, AHRS, prearm.
SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x400 | 0x800 | 0x1000 | 0x2000 | 0x4000 | 0x8000 | 0x200000 | 0x10000000
# MISSION_FLOAT, PARAM_FLOAT, MISSION_INT, COMMAND_INT, PARAM_ENCODE_BYTEWISE, SET_ATTITUDE_TARGET,
# SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT, MAVLINK2.
CAPABILITIES = 1 | 2 | 4 | 8 | 16 | 64 | 128 | 256 | 8192
PX4_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 255      # v1.16.0 official

# message id -> default interval (s); SET_MESSAGE_INTERVAL changes these.
DEFAULT_STREAMS = {0: 1.0, 1: 0.5, 24: 0.2, 30: 1 / 30, 31: 1 / 30, 32: 1 / 30, 33: 0.1,
                   85: 0.1, 147: 1.0, 242: 0.5, 245: 0.5}


@dataclass
class Truth:
    """One true-state sample (NED, PX4 local frame) stamped with Unix time."""

    stamp: float
    sim_t: float
    pos: np.ndarray
    vel: np.ndarray
    quat: np.ndarray
    euler: np.ndarray
    armed: bool
    custom_mode: int
    landed: bool


@dataclass
class SetpointRecord:
    stamp: float
    pos: np.ndarray     # NED; NaN where not commanded
    vel: np.ndarray
    yaw: float


class Autopilot:
    def __init__(self, params: Params | None = None, *, bind=("127.0.0.1", 14580),
                 remote=("127.0.0.1", 14540), gcs: tuple | None = None, sysid: int = 1,
                 yaw_ned: float = 0.0, truth_rate_hz: float = 100.0, signing_key: bytes | None = None,
                 record: PeerRecord | None = None, seed: int = 0):
        """`signing_key` (32 bytes): require MAVLink 2 signing on every link, as PX4 with MAV_SIGN_CFG;
        unsigned / badly signed commands and setpoints are ignored and counted (`signing_counts()`).
        `record`: also note what the peer sent and what was answered (peer_record.py). With
        `params.estimator.enabled` the controller, commander and telemetry see the state as PX4's
        estimator would (estimator.py, drawn from `seed`); the harness's truth stays exact."""
        self.record = record
        self.params = params or Params()
        self.sysid, self.compid = sysid, 1
        self.fdm = QuadFDM(self.params, yaw_ned=yaw_ned)
        self.ctl = MulticopterController(self.params.control, self.params.airframe)
        self.cmd = Commander(self.params.commander, self.params.control)
        self.links = [UdpLink(bind, remote, sysid, self.compid, signing_key=signing_key)]
        if gcs is not None:
            self.links.append(UdpLink(gcs[0], gcs[1], sysid, self.compid, signing_key=signing_key, link_id=1))
        self.streams = {mid: [iv, 0.0] for mid, iv in DEFAULT_STREAMS.items()}
        self.params_table = _param_table(self.params)
        self._lock = threading.Lock()
        self._truth = deque(maxlen=200000)
        self._estimates = deque(maxlen=200000)   # only with the estimator model
        self._setpoints = deque(maxlen=200000)
        self._truth_every = max(1, int(round(self.params.physics_rate_hz / truth_rate_hz)))
        self._pending: list[tuple[float, UdpLink, object]] = []   # delayed messages (sim time)
        self._state = self.fdm.state()
        self._estimator = EstimatorError(self.params.estimator, seed) if self.params.estimator.enabled else None
        self._est = self._estimate()
        self._snapshot = self._true_snapshot = None
        self._refused_last = -math.inf
        self._stop = threading.Event()
        self._thread = None
        self.overruns = 0
        self.steps = 0
        self.received = 0
        self._record(time.time())

    # ---- lifecycle ----------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.links[0].port

    def start(self) -> "Autopilot":
        self._thread = threading.Thread(target=self._run, name="autopilot", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for link in self.links:
            link.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ---- harness access -----------------------------------------------------------------------
    def snapshot(self) -> Truth:
        """The latest state as the vehicle reports it (PX4's estimate; the truth without the
        estimator model), as ExternalVehicle.snapshot is for real PX4."""
        with self._lock:
            return self._snapshot

    def drain_estimate(self) -> list[Truth]:
        """The estimate the vehicle reported, where it differs from the truth (with the estimator model;
        else nothing), as ExternalVehicle.drain_estimate: the metrics measure the reference RMSE in the
        setpoints' own frame, as for real PX4."""
        with self._lock:
            out = list(self._estimates)
            self._estimates.clear()
        return out

    @property
    def estimator_level(self) -> int | None:
        """Which of EstimatorParams.levels this flight drew (0 = the larger error), None without the model."""
        return None if self._estimator is None else self._estimator.level_index

    def true_snapshot(self) -> Truth:
        """The latest true state (what drain_truth records)."""
        with self._lock:
            return self._true_snapshot

    def drain_truth(self) -> list[Truth]:
        with self._lock:
            out = list(self._truth)
            self._truth.clear()
        return out

    def set_link_blackout(self, on: bool) -> None:
        """Fault injection: drop every MAVLink datagram, both ways, on every link while `on`
        (the vehicle keeps flying; the commander sees no setpoints, as with a cut radio/UART)."""
        for link in self.links:
            link.blackout = bool(on)

    def blackout_counts(self) -> dict:
        return {k: sum(link.blackout_dropped[k] for link in self.links) for k in ("in", "out")}

    def signing_counts(self) -> dict:
        """Messages ignored by the signing policy, summed over links: {"unsigned": {name: n},
        "bad_signature": {name: n}} (empty dicts when signing is off or nothing was ignored)."""
        unsigned, bad = {}, {}
        for link in self.links:
            for name, n in list(link.ignored_unsigned.items()):
                unsigned[name] = unsigned.get(name, 0) + n
            for name, n in list(link.ignored_bad_signature.items()):
                bad[name] = bad.get(name, 0) + n
        return {"unsigned": unsigned, "bad_signature": bad}

    def drain_setpoints(self) -> list[SetpointRecord]:
        with self._lock:
            out = list(self._setpoints)
            self._setpoints.clear()
        return out

    # ---- loop ---------------------------------------------------------------------------------
    def _run(self) -> None:
        dt = self.fdm.dt
        socks = [link.sock for link in self.links]
        next_t = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_t:
                ready, _, _ = select.select(socks, [], [], next_t - now)
                if ready:
                    self._receive()
                continue
            self._receive()
            self._step(dt)
            next_t += dt
            if now - next_t > 0.25:          # far behind (CPU starved): re-anchor, do not spiral
                self.overruns += 1
                next_t = now

    def _step(self, dt: float) -> None:
        t = self.fdm.t
        state = self._est
        sp, idle = self.cmd.update(t, state)
        thrust = self.ctl.update(state, sp, dt, self.cmd.armed, idle)
        self.fdm.step(thrust)
        self._state = self.fdm.state()
        if self._estimator is not None:
            self._estimator.step(dt)
        self._est = self._estimate()
        self.steps += 1
        if self.steps % self._truth_every == 0:
            self._record(time.time())
        self._flush_pending()
        self._send_events()
        self._send_streams()

    def _estimate(self):
        """What PX4 flies and reports: the true state, or with the estimator model its estimate."""
        return self._state if self._estimator is None else self._estimator.estimate(self._state)

    def _record(self, stamp: float) -> None:
        def snap(s):
            return Truth(stamp, s.t, s.pos.copy(), s.vel.copy(), s.quat, s.euler.copy(), self.cmd.armed,
                         custom_mode(self.cmd.nav), self.cmd.landed)
        truth = snap(self._state)
        with self._lock:
            self._true_snapshot = truth
            self._snapshot = truth if self._estimator is None else snap(self._est)
            self._truth.append(truth)
            if self._estimator is not None:
                self._estimates.append(self._snapshot)
        if self.record is not None:
            self.record.on_state(stamp, self.cmd.armed, self.cmd.nav.name == "OFFBOARD")

    # ---- receive ------------------------------------------------------------------------------
    def _receive(self) -> None:
        for link in self.links:
            for msg in link.receive():
                self.received += 1
                if self.record is not None:
                    self.record.on_message(msg.rx_stamp, msg)
                try:
                    self._handle(link, msg)
                except Exception as exc:      # a malformed message must never kill the autopilot
                    self._statustext(link, SEV_WARNING, f"dropped {msg.get_type()}: {exc}"[:50])

    def _handle(self, link: UdpLink, msg) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(link, msg)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._on_position_target(link, msg)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                link.send(link.mav.timesync_encode(time.monotonic_ns(), msg.ts1))
        elif kind == "PARAM_REQUEST_LIST":
            for i, name in enumerate(self.params_table):
                self._send_param(link, name, i)
        elif kind == "PARAM_REQUEST_READ":
            self._on_param_read(link, msg)
        elif kind == "PARAM_SET":
            self._on_param_set(link, msg)

    def _for_me(self, msg) -> bool:
        return msg.target_system in (0, self.sysid) and getattr(msg, "target_component", 0) in (0, self.compid)

    def _on_position_target(self, link: UdpLink, msg) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        t = self.fdm.t
        try:
            sp = decode_position_target(msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
                                        (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz),
                                        msg.yaw, msg.yaw_rate, float(self._est.euler[2]))
        except SetpointRefused as why:
            if t - self._refused_last > 0.1:   # PX4 repeats this at the setpoint rate; cap at 10 Hz
                self._refused_last = t
                self._statustext(link, SEV_WARNING, str(why))
            return
        self.cmd.on_offboard_setpoint(t, sp)
        with self._lock:
            self._setpoints.append(SetpointRecord(time.time(), sp.pos.copy(), sp.vel.copy(), sp.yaw))

    def _on_command(self, link: UdpLink, msg) -> None:
        if not self._for_me(msg):
            return
        c = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        p7 = msg.param7 if msg.get_type() == "COMMAND_LONG" else msg.z
        t, state = self.fdm.t, self._est

        def ack(result, to=link):
            self._send_reply(to, to.mav.command_ack_encode(c, int(result), 0, 0, msg.get_srcSystem(),
                                                           msg.get_srcComponent()))

        if c == CMD_ARM:
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            ack(self.cmd.arm(t) if p[0] > 0.5 else self.cmd.disarm(t, force))
        elif c == CMD_SET_MODE:
            # PX4 answers twice: an immediate ACCEPTED, then the commander's real result.
            ack(Result.ACCEPTED)
            result = self.cmd.request_mode(t, int(p[0]), int(p[1]), int(p[2]), state)
            self._pending.append((t + 0.02, link, link.mav.command_ack_encode(
                c, int(result), 0, 0, msg.get_srcSystem(), msg.get_srcComponent())))
        elif c == CMD_TAKEOFF:
            alt = p7 - self.params.home_alt_m if math.isfinite(p7) else None
            ack(self.cmd.takeoff(t, state, alt))
        elif c == CMD_LAND:
            ack(self.cmd.land(t, state))
        elif c == CMD_REQUEST_MESSAGE:
            out = self._message(link, int(p[0]))
            ack(Result.ACCEPTED if out is not None else Result.UNSUPPORTED)
            if out is not None:
                link.send(out)
        elif c == CMD_REQUEST_CAPS:
            ack(Result.ACCEPTED)
            link.send(self._message(link, 148))
        elif c == CMD_GET_HOME:
            ack(Result.ACCEPTED)
            link.send(self._message(link, 242))
        elif c == CMD_SET_INTERVAL:
            mid, us = int(p[0]), p[1]
            if mid not in self.streams and mid not in DEFAULT_STREAMS:
                ack(Result.UNSUPPORTED)
                return
            if us < 0:
                self.streams.pop(mid, None)
            else:
                iv = DEFAULT_STREAMS.get(mid, 1.0) if us == 0 else us * 1e-6
                self.streams[mid] = [iv, 0.0]
            ack(Result.ACCEPTED)
        else:
            ack(Result.UNSUPPORTED)

    def _on_param_read(self, link: UdpLink, msg) -> None:
        names = list(self.params_table)
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="ignore")
        name = name.rstrip("\x00")
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._send_param(link, names[msg.param_index], msg.param_index)
        elif name in self.params_table:
            self._send_param(link, name, names.index(name))

    def _on_param_set(self, link: UdpLink, msg) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="ignore")
        name = name.rstrip("\x00")
        if name in self.params_table:
            ptype = self.params_table[name][1]
            value = msg.param_value
            if ptype == 6:       # INT32, PX4 encodes bytewise
                value = struct.unpack("<i", struct.pack("<f", value))[0]
            self.params_table[name] = (value, ptype)
            self._send_param(link, name, list(self.params_table).index(name))

    def _send_param(self, link: UdpLink, name: str, index: int) -> None:
        value, ptype = self.params_table[name]
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if ptype == 6 else float(value)
        link.send(link.mav.param_value_encode(name.encode(), wire, ptype, len(self.params_table), index))

    # ---- send ---------------------------------------------------------------------------------
    def _flush_pending(self) -> None:
        if not self._pending:
            return
        t = self.fdm.t
        keep = []
        for due, link, msg in self._pending:
            if due <= t:
                self._send_reply(link, msg)
            else:
                keep.append((due, link, msg))
        self._pending = keep

    def _send_reply(self, link: UdpLink, msg) -> None:
        link.send(msg)
        if self.record is not None and msg.get_type() == "COMMAND_ACK":
            self.record.on_ack(time.time(), msg.command, msg.result)

    def _send_events(self) -> None:
        while self.cmd.events:
            sev, text = self.cmd.events.pop(0)
            for link in self.links:
                self._statustext(link, sev, text)

    def _statustext(self, link: UdpLink, severity: int, text: str) -> None:
        link.send(link.mav.statustext_encode(severity, text.encode()[:50]))

    def _send_streams(self) -> None:
        t = self.fdm.t
        for mid, entry in self.streams.items():
            if t >= entry[1]:
                entry[1] = t + entry[0]
                for link in self.links:
                    msg = self._message(link, mid)
                    if msg is not None:
                        link.send(msg)

    def _message(self, link: UdpLink, mid: int):
        """Encode message `mid` from the current state, or None if this autopilot has no such message."""
        m, s, p, cmd = link.mav, self._est, self.params, self.cmd
        boot_ms = int(self.fdm.t * 1000) & 0xFFFFFFFF
        lat, lon, alt = self._geodetic(s.pos)
        if mid == 0:
            return m.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base_mode(cmd.nav, cmd.armed),
                                      custom_mode(cmd.nav), MAV_STATE_ACTIVE if cmd.armed else MAV_STATE_STANDBY)
        if mid == 1:
            return m.sys_status_encode(SENSORS, SENSORS, SENSORS, 200, 16200, 500, 90, 0, 0, 0, 0, 0, 0)
        if mid == 24:
            vel = math.hypot(s.vel[0], s.vel[1])
            cog = int(math.degrees(math.atan2(s.vel[1], s.vel[0])) % 360 * 100) if vel > 0.2 else 65535
            return m.gps_raw_int_encode(int(self.fdm.t * 1e6), 3, lat, lon, alt, 80, 120, int(vel * 100), cog, 14)
        if mid == 30:
            return m.attitude_encode(boot_ms, *map(float, s.euler), *map(float, s.rates))
        if mid == 31:
            return m.attitude_quaternion_encode(boot_ms, *map(float, s.quat), *map(float, s.rates))
        if mid == 32:
            return m.local_position_ned_encode(boot_ms, *map(float, s.pos), *map(float, s.vel))
        if mid == 33:
            hdg = int(math.degrees(s.euler[2]) % 360 * 100)
            return m.global_position_int_encode(boot_ms, lat, lon, alt, int(-s.pos[2] * 1000),
                                                *(int(v * 100) for v in s.vel), hdg)
        if mid == 85:
            sp = cmd.offboard_sp
            if sp is None or cmd.nav.name != "OFFBOARD":
                return None
            f = lambda v: float(v)  # noqa: E731 (NaN passes through, as PX4 echoes it)
            return m.position_target_local_ned_encode(boot_ms, 1, 0x0800 if math.isfinite(sp.yaw) else 0x0C00,
                                                      *map(f, sp.pos), *map(f, sp.vel), *map(f, sp.acc),
                                                      f(sp.yaw), 0.0)
        if mid == 147:
            return m.battery_status_encode(0, 0, 1, 2500, [4050] * 4 + [65535] * 6, 500, -1, -1, 90)
        if mid == 148:
            return m.autopilot_version_encode(CAPABILITIES, PX4_VERSION, PX4_VERSION, 0, 0, [0] * 8, [0] * 8,
                                              [0] * 8, 0, 0, 0x0FAF0001)
        if mid == 242:
            return m.home_position_encode(int(p.home_lat_deg * 1e7), int(p.home_lon_deg * 1e7),
                                          int(p.home_alt_m * 1000), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                          0.0, 0.0, 0.0, int(self.fdm.t * 1e6))
        if mid == 245:
            return m.extended_sys_state_encode(0, int(cmd.landed_state()))
        return None

    def _geodetic(self, pos_ned) -> tuple[int, int, int]:
        p = self.params
        lat = p.home_lat_deg + math.degrees(pos_ned[0] / 6378137.0)
        lon = p.home_lon_deg + math.degrees(pos_ned[1] / (6378137.0 * math.cos(math.radians(p.home_lat_deg))))
        return int(lat * 1e7), int(lon * 1e7), int((p.home_alt_m - pos_ned[2]) * 1000)


def _param_table(params: Params) -> dict:
    """PX4 parameters a client may read or set (value, MAV_PARAM_TYPE: 9 REAL32, 6 INT32)."""
    c, k = params.control, params.commander
    return {
        "COM_OF_LOSS_T": (k.COM_OF_LOSS_T, 9),
        "COM_DISARM_PRFLT": (k.COM_DISARM_PRFLT, 9),
        "COM_DISARM_LAND": (k.COM_DISARM_LAND, 9),
        "COM_FAIL_ACT_T": (k.COM_FAIL_ACT_T, 9),
        "COM_OBL_RC_ACT": (0, 6),
        "MIS_TAKEOFF_ALT": (c.MIS_TAKEOFF_ALT, 9),
        "MPC_XY_VEL_MAX": (c.MPC_XY_VEL_MAX, 9),
        "MPC_Z_VEL_MAX_UP": (c.MPC_Z_VEL_MAX_UP, 9),
        "MPC_Z_VEL_MAX_DN": (c.MPC_Z_VEL_MAX_DN, 9),
        "MPC_TILTMAX_AIR": (math.degrees(c.MPC_TILTMAX_AIR), 9),
        "MPC_LAND_SPEED": (c.MPC_LAND_SPEED, 9),
        "RTL_RETURN_ALT": (30.0, 9),
        "SYS_AUTOSTART": (10040, 6),
        "MAV_SYS_ID": (params and 1, 6),
    }
