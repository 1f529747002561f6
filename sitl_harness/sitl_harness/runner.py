"""Scenario runner: scene -> autopilot + sensors + companion -> episode in real time -> result.json.

Phases (each bounded by a timeout, everything torn down in `finally`):
1. scene: run the companion's `scene` subcommand (or take --scene), validate it;
2. start the vehicle (internal JSBSim autopilot, or telemetry from an external PX4), the Zenoh
   publishers and the companion process;
3. wait until the vehicle is armed, in OFFBOARD and within `ready_alt_tol` of flight altitude;
4. send the target history [t0, 0) at once (stamped in the past), play the track in real time from 0 and run for replans*k_exec*dt seconds;
5. stop the companion, then everything else; write result.json, truth.mcap and top_view.png.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .frames import ned_to_enu, vec_ned_to_enu, yaw_enu_to_ned, yaw_ned_to_enu
from .geometry import clearance
from .lidar import PROFILES
from .metrics import compute_metrics
from .px4_modes import MAIN_OFFBOARD, decode_custom_mode
from .scene import SceneError, load_scene

SCENE_CMD = "{companion} scene --mission {mission} --episode {episode} --out {scene}"
COMPANION_CMD = ("{companion} run --arm --scene {scene} --mavlink {companion_mavlink} "
                 "--zenoh-connect {zenoh_endpoint} --prefix {prefix} --out {out}")



# Below this real-time factor a run is flagged (result.json "warnings", the sweep's table).
RTF_WARN = 0.95


def realtime_factor(samples, t_start: float, t_end: float) -> float | None:
    """Simulated seconds per wall second over [t_start, t_end] from samples carrying both clocks
    (`stamp` wall, `sim_t` the flight stack's); None with fewer than two samples in the window."""
    win = [t for t in samples if t_start <= t.stamp <= t_end and t.sim_t is not None]
    if len(win) < 2 or win[-1].stamp - win[0].stamp <= 0:
        return None
    return float((win[-1].sim_t - win[0].sim_t) / (win[-1].stamp - win[0].stamp))

class RunError(RuntimeError):
    pass


@dataclass
class RunConfig:
    out: Path
    companion: str = ""
    mission: Path | None = None
    episode: int = 0
    scene: Path | None = None                 # use this scene file instead of `companion scene`
    scene_cmd: str = SCENE_CMD
    companion_cmd: str = COMPANION_CMD
    companion_args: list = field(default_factory=list)
    autopilot: str = "internal"               # "internal" (emulator), "px4" (starts real PX4 SITL) or "external"
    px4_build: str | None = None              # px4 mode: PX4 build directory (else $FAFP_PX4_BUILD)
    mavlink_url: str = "udpin:127.0.0.1:14550"  # external mode: PX4 telemetry (GCS link)
    mavlink_port: int = 14540                 # where the autopilot sends (the companion binds it)
    mavlink_link: str = "udp"                 # the companion's link: "udp", or "serial" (a pty bridged to mavlink_port)
    autopilot_port: int = 14580               # the internal autopilot's own port, as PX4's
    zenoh_endpoint: str = "tcp/127.0.0.1:7447"
    prefix: str = "fafp/uav0"
    profile: str = "nominal"
    target_rate_hz: float = 10.0
    lidar_rate_hz: float = 10.0
    target_latency_s: float = 0.0
    lidar_latency_s: float = 0.0
    ready_timeout_s: float = 60.0
    ready_alt_tol_m: float = 0.35
    seed: int = 0
    after_death_s: float = 3.0                # keep recording this long after the companion dies
    scene_timeout_s: float = 120.0
    mavlink_signing_key: Path | None = None   # internal autopilot requires MAVLink 2 signing with this key
    estimator_error: bool = False             # internal autopilot flies and reports PX4's estimate error (estimator.py)


def _port_free(port: int, kind=socket.SOCK_DGRAM) -> bool:
    s = socket.socket(socket.AF_INET, kind)
    if kind == socket.SOCK_STREAM:
        # As Zenoh's listener does: connections of the previous run in TIME_WAIT do not hold the port.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def _fmt(template: str, values: dict) -> list[str]:
    try:
        return shlex.split(template.format(**values))
    except KeyError as e:
        raise RunError(f"command template {template!r} uses unknown placeholder {e}") from None


class Runner:
    def __init__(self, cfg: RunConfig, faults=None):
        """`faults`: optional fault schedule (sitl_harness.faults) ticked during the episode; it may
        replace `self.proc` (companion restart) and `self.session` (Zenoh restart)."""
        self.cfg = cfg
        self.faults = faults
        self.proc = self.session = self.sensors = self.companion_log = None
        self.out = Path(cfg.out)
        self.events: list[dict] = []
        self.truth, self.setpoints, self.estimate = [], [], []   # estimate: only where it differs from truth
        self.scene = None
        self.wall_zero = None

    def event(self, what: str, **kw) -> None:
        self.events.append({"stamp": time.time(), "event": what, **kw})

    # ---- phase 1 ------------------------------------------------------------------------------
    def prepare_scene(self):
        cfg = self.cfg
        self.out.mkdir(parents=True, exist_ok=True)
        scene_path = self.out / "scene.json"
        if cfg.scene is not None:
            src = Path(cfg.scene)
            self.scene = load_scene(src)
            if src.resolve() != scene_path.resolve():
                scene_path.write_bytes(src.read_bytes())
        else:
            if cfg.mission is None or not cfg.companion:
                raise RunError("either --scene, or --mission and --companion, are required")
            try:
                tomllib.loads(Path(cfg.mission).read_text(encoding="utf-8"))
            except FileNotFoundError:
                raise RunError(f"{cfg.mission}: no such mission file") from None
            except tomllib.TOMLDecodeError as e:
                raise RunError(f"{cfg.mission}: not valid TOML ({e})") from None
            cmd = _fmt(cfg.scene_cmd, {"companion": cfg.companion, "mission": cfg.mission,
                                        "episode": cfg.episode, "scene": scene_path, "out": self.out})
            try:
                res = subprocess.run(cmd, capture_output=True, text=True, timeout=cfg.scene_timeout_s)
            except FileNotFoundError:
                raise RunError(f"companion not found: {cmd[0]}") from None
            except subprocess.TimeoutExpired:
                raise RunError(f"`{' '.join(cmd)}` timed out after {cfg.scene_timeout_s} s") from None
            if res.returncode != 0:
                # The companion validates the mission strictly; pass its message (naming the field) on.
                raise RunError(f"`{' '.join(cmd)}` failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
            self.scene = load_scene(scene_path)
        self.scene_path = scene_path
        return self.scene

    # ---- phases 2-5 ---------------------------------------------------------------------------
    def run(self) -> dict:
        cfg = self.cfg
        result = {"schema": "fafp.sitl_result.v1", "status": "error", "message": "", "config": _jsonable(asdict(cfg))}
        vehicle = session = sensors = proc = None
        log = None
        self.px4 = self.bridge = None
        try:
            scene = self.prepare_scene()
            result.update(mission=scene.mission, episode=scene.episode, seed=scene.seed, profile=cfg.profile)
            if cfg.autopilot == "px4":
                from .px4_sitl import OFFBOARD_PORT
                cfg.mavlink_port = OFFBOARD_PORT    # PX4 instance 0 sends there; the run has its own netns
            if cfg.profile not in PROFILES:
                raise RunError(f"unknown sensor profile {cfg.profile!r} (choose from {sorted(PROFILES)})")
            self._preflight()
            if cfg.mavlink_link == "serial":
                from .serial_bridge import PtyUdpBridge
                self.bridge = PtyUdpBridge(cfg.mavlink_port).start()
                self.event("serial_bridge", device=self.bridge.device, udp_port=cfg.mavlink_port)
            elif cfg.mavlink_link != "udp":
                raise RunError(f"--mavlink-link must be udp or serial, got {cfg.mavlink_link!r}")
            vehicle = self._start_vehicle(scene)
            from .zenoh_io import EpisodeClock, SensorPublisher, open_session
            session = self.session = open_session(listen=[cfg.zenoh_endpoint])
            self.clock = EpisodeClock()
            sensors = SensorPublisher(session, cfg.prefix, scene, lambda: self._pose(vehicle), self.clock,
                                      PROFILES[cfg.profile], target_rate_hz=cfg.target_rate_hz,
                                      lidar_rate_hz=cfg.lidar_rate_hz, target_latency_s=cfg.target_latency_s,
                                      lidar_latency_s=cfg.lidar_latency_s,
                                      seed=cfg.seed).start()
            self.sensors = sensors
            log = self.companion_log = open(self.out / "companion.log", "wb")
            proc = self.proc = self._start_companion(log)
            status, message = self._fly(vehicle, proc)
            result.update(status=status, message=message)
        except (RunError, SceneError) as e:
            result.update(status="error", message=str(e))
            self.event("error", message=str(e))
        except KeyboardInterrupt:
            result.update(status="interrupted", message="interrupted")
        finally:
            result["companion"] = self._stop_companion(self.proc or proc)
            if sensors is not None:
                sensors.stop()
                result["sensors"] = {**sensors.counts, "lidar_cpu_s": round(sensors.lidar_seconds, 3)}
            if self.session is not None:
                self.session.close()
            if vehicle is not None:
                self._collect(vehicle)
                if cfg.autopilot == "internal":
                    result["autopilot"] = {"overruns": vehicle.overruns, "steps": vehicle.steps,
                                           "received": vehicle.received,
                                           "signing_ignored": vehicle.signing_counts()}
                vehicle.stop()
            if self.px4 is not None:
                result["px4"] = {**self.px4.stop(), "build": str(self.px4.build), "log": "px4.log",
                                 "ready_s": getattr(self, "px4_ready_s", None),
                                 "truth_source": vehicle.truth_source if vehicle is not None else None}
            if self.bridge is not None:
                result["serial_bridge"] = self.bridge.stop()
            if log is not None:
                log.close()
        if self.scene is not None:
            self._finish(result)
        if self.faults is not None:
            result["fault"] = self.faults.report(self, result)
        (self.out).mkdir(parents=True, exist_ok=True)
        (self.out / "result.json").write_text(json.dumps(result, indent=2))
        return result

    def _preflight(self) -> None:
        """Refuse to start when a stray process holds our ports (PX4 mavsdk_tests do the same)."""
        cfg = self.cfg
        busy = []
        if cfg.autopilot == "internal" and not _port_free(cfg.autopilot_port):
            busy.append(f"udp {cfg.autopilot_port} (autopilot)")
        if not _port_free(cfg.mavlink_port):
            busy.append(f"udp {cfg.mavlink_port} (companion MAVLink; a stray companion?)")
        host_port = cfg.zenoh_endpoint.rsplit(":", 1)
        if cfg.zenoh_endpoint.startswith("tcp/") and len(host_port) == 2 and host_port[1].isdigit():
            if not _port_free(int(host_port[1]), socket.SOCK_STREAM):
                busy.append(f"tcp {host_port[1]} (zenoh)")
        if busy:
            raise RunError("ports in use: " + ", ".join(busy))

    def _start_vehicle(self, scene):
        cfg = self.cfg
        if cfg.autopilot == "internal":
            from .autopilot import Autopilot
            from .estimator import fitted_summary
            from .mavlink_link import SigningKeyError, load_signing_key
            from .params import Params
            key = None
            if cfg.mavlink_signing_key is not None:
                try:
                    key = load_signing_key(cfg.mavlink_signing_key, "--mavlink-signing-key")
                except SigningKeyError as e:
                    raise RunError(str(e)) from None
            params = Params()
            if cfg.estimator_error:
                params = replace(params, estimator=replace(params.estimator, enabled=True))
            ap = Autopilot(params, bind=("127.0.0.1", cfg.autopilot_port), remote=("127.0.0.1", cfg.mavlink_port),
                           yaw_ned=yaw_enu_to_ned(scene.uav_start_yaw), signing_key=key,
                           seed=cfg.seed * 1_000_003 + scene.episode)
            self.event("autopilot_started", port=ap.port, remote=cfg.mavlink_port, signing=key is not None,
                       estimator_error=fitted_summary(params.estimator) if cfg.estimator_error else None,
                       estimator_level=ap.estimator_level)
            return ap.start()
        if cfg.estimator_error:
            raise RunError("--estimator-error applies to the internal autopilot only (real PX4 has its own estimator)")
        if cfg.mavlink_signing_key is not None:
            raise RunError("--mavlink-signing-key applies to the internal autopilot only "
                           "(a real PX4 keeps its own key: MAV_SIGN_CFG, SETUP_SIGNING)")
        if cfg.autopilot == "external":
            from .external import ExternalVehicle
            self.event("external_autopilot", url=cfg.mavlink_url)
            return ExternalVehicle(cfg.mavlink_url).start()
        if cfg.autopilot == "px4":
            from .external import ExternalVehicle
            from .px4_sitl import GCS_URL, GROUND_TRUTH_URL, Px4Error, Px4Sitl, resolve_build
            vehicle = None
            try:
                self.px4 = Px4Sitl(resolve_build(cfg.px4_build), self.out / "px4", self.out / "px4.log").start()
                self.event("px4_started", pid=self.px4.proc.pid, build=str(self.px4.build))
                vehicle = ExternalVehicle(GCS_URL, ground_truth_url=GROUND_TRUTH_URL).start()
                self.px4_ready_s = self.px4.wait_ready()
            except Px4Error as e:
                if vehicle is not None:      # free its ports for the next run of an in-process sweep (faults)
                    vehicle.stop()
                raise RunError(str(e)) from None
            self.event("px4_ready", after_s=round(self.px4_ready_s, 2))
            return vehicle
        raise RunError(f"--autopilot must be internal, px4 or external, got {cfg.autopilot!r}")

    def _start_companion(self, log):
        cfg = self.cfg
        values = {"companion": cfg.companion, "scene": self.scene_path, "mission": cfg.mission or "",
                  "episode": cfg.episode, "out": self.out, "mavlink_port": cfg.mavlink_port,
                  "companion_mavlink": self.bridge.url if self.bridge is not None else f"udpin:127.0.0.1:{cfg.mavlink_port}",
                  "zenoh_endpoint": cfg.zenoh_endpoint, "prefix": cfg.prefix,
                  "duration": self.scene.duration, "flight_altitude": self.scene.flight_altitude,
                  "mavlink_signing_key": cfg.mavlink_signing_key or ""}
        cmd = _fmt(cfg.companion_cmd, values) + list(cfg.companion_args)
        self.event("companion_start", cmd=cmd)
        try:
            return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        except (FileNotFoundError, PermissionError) as e:
            raise RunError(f"cannot start companion {cmd[0]!r}: {e}") from None

    def _pose(self, vehicle):
        """Where the sensors are: the true pose, plus the offset of the vehicle's estimate from it when
        the vehicle has both (real PX4 with SIH ground truth; the emulator, whose offset is zero without
        its estimator model); else the one state it reports."""
        snap = vehicle.snapshot()
        if snap is None:
            return None
        est = ned_to_enu(snap.pos, self.scene.home_enu)
        true = vehicle.true_snapshot() if hasattr(vehicle, "true_snapshot") else None
        if true is None:
            return est, yaw_ned_to_enu(float(snap.euler[2]))
        pos = ned_to_enu(true.pos, self.scene.home_enu)
        return pos, yaw_ned_to_enu(float(true.euler[2])), est - pos

    def _fly(self, vehicle, proc) -> tuple[str, str]:
        cfg, scene = self.cfg, self.scene
        deadline = time.time() + cfg.ready_timeout_s
        while True:
            self._collect(vehicle)
            if proc.poll() is not None:
                return "companion_died", f"companion exited with {proc.returncode} before the episode started"
            snap = vehicle.snapshot()
            if snap is not None:
                alt = -snap.pos[2] + scene.home_enu[2]
                main, _ = decode_custom_mode(snap.custom_mode)
                if snap.armed and main == MAIN_OFFBOARD and abs(alt - scene.flight_altitude) <= cfg.ready_alt_tol_m \
                        and np.linalg.norm(snap.vel) < 0.5:
                    break
            if time.time() > deadline:
                return "not_ready", (f"vehicle not armed in OFFBOARD within {cfg.ready_alt_tol_m} m of "
                                     f"{scene.flight_altitude} m after {cfg.ready_timeout_s} s")
            time.sleep(0.05)
        # Rollout t = 0 is now: the sensors send the target's history window first (stamped in the
        # past), so the companion starts from the benchmark's start state.
        self.clock.start(0.0)
        self.wall_zero = self.clock.wall_zero
        self.event("episode_start", t0=scene.target_t0, history_backfilled=True, wall_zero=self.wall_zero)
        end = self.wall_zero + scene.duration
        while time.time() < end:
            self._collect(vehicle)
            if self.faults is not None:
                self.faults.tick(self, vehicle, time.time() - self.wall_zero)
                proc = self.proc
                if self.faults.companion_down():
                    time.sleep(0.02)
                    continue
            if proc.poll() is not None:
                died_at = time.time()
                self.event("companion_died", code=proc.returncode)
                while time.time() < min(died_at + cfg.after_death_s, end + cfg.after_death_s):
                    self._collect(vehicle)
                    time.sleep(0.05)
                return "companion_died", f"companion exited with {proc.returncode} during the episode"
            time.sleep(0.05)
        self._collect(vehicle)
        self.event("episode_end")
        return "ok", ""

    def _collect(self, vehicle) -> None:
        self.truth.extend(vehicle.drain_truth())
        self.setpoints.extend(vehicle.drain_setpoints())
        if hasattr(vehicle, "drain_estimate"):
            self.estimate.extend(vehicle.drain_estimate())

    def _stop_companion(self, proc) -> dict:
        if proc is None:
            return {"started": False}
        info = {"started": True, "exit_code": proc.poll()}
        if info["exit_code"] is None:
            info["stopped_by_harness"] = True
            for sig, wait in ((signal.SIGINT, 3.0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
                try:
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    proc.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
            info["exit_code"] = proc.poll()
        return info

    # ---- outputs ------------------------------------------------------------------------------
    def _finish(self, result: dict) -> None:
        scene, home = self.scene, self.scene.home_enu
        stamps = np.array([t.stamp for t in self.truth])
        pos = np.array([ned_to_enu(t.pos, home) for t in self.truth]).reshape(-1, 3)
        sp_stamps = np.array([s.stamp for s in self.setpoints])
        sp_pos = np.array([ned_to_enu(s.pos, home) for s in self.setpoints]).reshape(-1, 3)
        zero = self.wall_zero
        if zero is not None:
            est_t = np.array([t.stamp for t in self.estimate]) - zero if self.estimate else None
            est_p = np.array([ned_to_enu(t.pos, home) for t in self.estimate]) if self.estimate else None
            m = compute_metrics(scene, stamps - zero, pos, sp_stamps - zero if len(sp_stamps) else [], sp_pos,
                                est_t=est_t, est_p=est_p)
            result["metrics"] = m
            # The flight stack's clock against the wall clock over the episode (PX4's own boot time, or
            # the emulator's step clock): below 1 the simulated vehicle lives in slow motion while the
            # target and the companion run in real time, so it falls behind for want of CPU, not control.
            rtf = realtime_factor(self.estimate or self.truth, zero, zero + scene.duration)
            result["realtime_factor"] = rtf
            if rtf is not None and rtf < RTF_WARN:
                msg = (f"the flight stack ran at {rtf:.2f}x real time (below {RTF_WARN}): its vehicle fell "
                       f"behind for want of CPU; fly fewer runs at a time")
                result.setdefault("warnings", []).append(msg)
                print(f"sitl_harness: warning: {msg}", file=sys.stderr)
        else:
            result["metrics"] = None
        if self.truth:
            last = self.truth[-1]
            main, sub = decode_custom_mode(last.custom_mode)
            result["final_vehicle"] = {"armed": last.armed, "main_mode": main, "sub_mode": sub,
                                       "position_enu": ned_to_enu(last.pos, home).tolist(), "landed": last.landed}
        result["files"] = {"scene": "scene.json", "mcap": "truth.mcap", "png": "top_view.png",
                           "companion_log": "companion.log"}
        result["events"] = self.events
        self._write_mcap(stamps, pos, sp_stamps, sp_pos)
        self._write_png(stamps, pos, sp_pos, result)

    def _write_mcap(self, stamps, pos, sp_stamps, sp_pos) -> None:
        from .recorder import McapLog

        scene, zero = self.scene, self.wall_zero
        log = McapLog(str(self.out / "truth.mcap"))
        try:
            for t, p in zip(self.truth, pos):
                log.write("/truth/uav", t.stamp, {
                    "stamp": t.stamp, "t": None if zero is None else t.stamp - zero, "frame": "enu",
                    "position": p.tolist(), "velocity": vec_ned_to_enu(t.vel).tolist(),
                    "yaw": yaw_ned_to_enu(float(t.euler[2])), "armed": t.armed, "custom_mode": t.custom_mode})
            if zero is not None:
                for k in range(int((scene.duration - scene.target_t0) / scene.dt) + 1):
                    t = scene.target_t0 + k * scene.dt
                    p, v = scene.target_at(t)
                    log.write("/truth/target", zero + t, {"stamp": zero + t, "t": t, "frame": "enu",
                                                          "position": p.tolist(), "velocity": v.tolist()})
            for s, p in zip(self.setpoints, sp_pos):
                log.write("/setpoint", s.stamp, {"stamp": s.stamp, "frame": "enu",
                                                 "position": [None if not np.isfinite(x) else float(x) for x in p]})
            for e in self.events:
                log.write("/events", e["stamp"], _jsonable(e))
        finally:
            log.close()

    def _write_png(self, stamps, pos, sp_pos, result) -> None:
        from .plot import top_view

        scene, zero = self.scene, self.wall_zero
        tgt_t = np.arange(scene.target_t0, scene.duration + 1e-9, scene.dt)
        tgt = np.array([scene.target_at(t)[0] for t in tgt_t])
        col = pos[clearance(scene, pos) < scene.uav_radius] if len(pos) else []
        m = result.get("metrics") or {}
        title = (f"{scene.mission} ep {scene.episode}: {result['status']}  "
                 f"STT@8 {m.get('stt@8', float('nan')):.2f}  CR {m.get('cr', float('nan')):.0f}") if m else scene.mission
        top_view(str(self.out / "top_view.png"), scene, pos[:, :2] if len(pos) else [], tgt[:, :2],
                 sp_pos[np.isfinite(sp_pos).all(axis=1)][:, :2] if len(sp_pos) else None,
                 col[:, :2] if len(col) else None, title, uav_t=np.asarray(stamps) - zero if len(pos) and zero is not None else None, target_t=tgt_t)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj
