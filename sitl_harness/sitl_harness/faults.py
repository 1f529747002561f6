"""Fault injection in flight: scripted faults the runner executes during the episode, each with a
measured pass criterion (docs/RELIABILITY.md, "Fault injection in flight").

| scenario | fault (rollout time) | pass |
|---|---|---|
| kill | SIGKILL the companion at `at_s`; restart it (same command line) `restart_after_s` after the autopilot's offboard-loss failsafe engaged | failsafe within COM_OF_LOSS_T + margin of the kill; vehicle never lands; no collision from the kill until OFFBOARD is back; OFFBOARD re-entered and plan setpoints again before the episode ends; the restarted companion never arms |
| link-drop | the internal autopilot drops every MAVLink datagram both ways for `duration_s` | companion logs `link_lost` and counts a loss and a resume; OFFBOARD back within `offboard_bound_s` and plan following within `follow_bound_s` of the link's return; no collision from the drop until 2 s after following resumed |
| zenoh-restart | the harness closes its Zenoh session (the listen side), reopens it `duration_s` later | companion holds (every setpoint `hold`) while its inputs are stale; both inputs arrive again within `resume_bound_s` of the reopen; no collision from the close until 2 s after following resumed |
| flood | target and lidar at 100 Hz for the whole episode | setpoint inter-arrival at the autopilot p99 <= `p99_bound_s`; companion RSS growth after the warm-up < `rss_bound_mib` |

CLI: `python -m sitl_harness faults --scenario kill|link-drop|zenoh-restart|flood|all --reps 20 --out DIR`.
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np

from .frames import ned_to_enu
from .geometry import clearance
from .px4_modes import MAIN_OFFBOARD, MAIN_POSCTL, decode_custom_mode

SCENARIOS = ("kill", "link-drop", "zenoh-restart", "flood")


# ---- reading what happened ------------------------------------------------------------------------
def read_mcap(path) -> list[tuple[str, float, bytes]]:
    """(topic, log_time s, data) of every message, also from a file cut by a kill (docs/RELIABILITY.md)."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    out = []
    try:
        with open(path, "rb") as f:
            try:
                for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                    out.append((channel.topic, message.log_time * 1e-9, message.data))
            except (McapError, EOFError, ValueError, Exception):  # noqa: BLE001 - the cut tail of a killed log
                pass
    except OSError:
        return []
    out.sort(key=lambda m: m[1])
    return out


class CompanionLog:
    """The parts of a companion flight.mcap the criteria use (Unix times)."""

    def __init__(self, path):
        self.path = Path(path)
        msgs = read_mcap(path)
        self.exists = self.path.exists()
        self.setpoints = [(t, json.loads(d)) for tp, t, d in msgs if tp == "/setpoint"]
        self.events = [(t, json.loads(d)) for tp, t, d in msgs if tp == "/events"]
        self.status = [(t, json.loads(d)) for tp, t, d in msgs if tp == "/status"]
        self.tracks = [t for tp, t, _ in msgs if tp == "/input/target_track"]
        self.clouds = [t for tp, t, _ in msgs if tp == "/input/lidar"]

    def phases(self):
        return [(t, e["from"], e["to"]) for t, e in self.events if e.get("event") == "phase"]

    def commands(self):
        return [(t, e["command"]) for t, e in self.events if e.get("event") == "command"]

    def first_plan_after(self, t0: float):
        return next((t for t, s in self.setpoints if t >= t0 and s.get("source") == "plan"), None)

    def counters(self) -> dict:
        return self.status[-1][1].get("counters", {}) if self.status else {}


def _first(ts, t0):
    return next((t for t in ts if t >= t0), None)


def _main_modes(truth):
    return np.array([decode_custom_mode(s.custom_mode)[0] for s in truth])


def _collisions(runner, t_from: float, t_to: float) -> dict:
    """Truth samples (100 Hz, <= 4 cm apart at 4 m/s) inside [t_from, t_to] (Unix) touching an obstacle."""
    scene = runner.scene
    sel = [s for s in runner.truth if t_from <= s.stamp <= t_to]
    if not sel:
        return {"samples": 0, "collisions": 0, "min_clearance_m": None}
    pos = np.array([ned_to_enu(s.pos, scene.home_enu) for s in sel])
    c = clearance(scene, pos, ground=True)
    return {"samples": len(sel), "collisions": int((c < scene.uav_radius).sum()),
            "min_clearance_m": round(float(c.min()), 3) if np.isfinite(c.min()) else None}


def _r(x, nd=3):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else round(float(x), nd)


def _target_distance(runner, stamp):
    if stamp is None or not runner.truth:
        return None
    s = min(runner.truth, key=lambda s: abs(s.stamp - stamp))
    p = ned_to_enu(s.pos, runner.scene.home_enu)
    tgt, _ = runner.scene.target_at(stamp - runner.wall_zero)
    return float(np.linalg.norm(p - tgt))


# ---- the faults -----------------------------------------------------------------------------------
class Fault:
    """Interface the runner calls: `tick` ~20 Hz during the episode (t = rollout time), `report` once
    after everything is stopped (returns the measurements, `pass` and `why`)."""

    name = "none"

    def __init__(self, at_s: float = 8.0):
        self.at_s = at_s
        self.marks: dict[str, float] = {}        # Unix times of what the harness did
        self.notes: list[str] = []

    def companion_down(self) -> bool:
        return False

    def tick(self, runner, vehicle, t: float) -> None:
        pass

    def report(self, runner, result: dict) -> dict:
        raise NotImplementedError

    def _base(self, runner, result) -> dict:
        m = result.get("metrics") or {}
        return {"scenario": self.name, "status": result.get("status"), "message": result.get("message"),
                "marks": {k: _r(v - runner.wall_zero) if runner.wall_zero else None for k, v in self.marks.items()},
                "episode_cr": m.get("cr"), "episode_min_clearance_m": m.get("min_clearance_m"),
                "stt@8": m.get("stt@8"), "notes": self.notes}

    @staticmethod
    def _window_collisions(runner, start: float, recovered, after_s: float = 2.0) -> dict:
        """Collisions in the fault window [fault, recovery + after_s] (the criterion; recovery =
        first plan setpoint again, else the episode end) and in the whole episode (reported: the
        planner alone grazes trees in some of these scenes, docs/RELIABILITY.md)."""
        end = runner.wall_zero + runner.scene.duration
        w = _collisions(runner, start, min(end, recovered + after_s) if recovered else end)
        e = _collisions(runner, runner.wall_zero, end)
        return {"collisions": w["collisions"], "window_min_clearance_m": w["min_clearance_m"],
                "window_end_t_s": _r((min(end, recovered + after_s) if recovered else end) - runner.wall_zero),
                "episode_collision_samples": e["collisions"]}

    @staticmethod
    def _verdict(out: dict, checks: dict) -> dict:
        out["checks"] = {k: bool(v) for k, v in checks.items()}
        out["pass"] = all(out["checks"].values()) and out.get("status") == "ok"
        out["why"] = [k for k, v in out["checks"].items() if not v] + ([] if out.get("status") == "ok" else [f"status {out.get('status')}"])
        return out


class KillRestart(Fault):
    name = "kill"

    def __init__(self, at_s=8.0, restart_after_s=1.0, failsafe_margin_s=0.5, max_wait_s=4.0):
        super().__init__(at_s)
        self.restart_after_s, self.failsafe_margin_s, self.max_wait_s = restart_after_s, failsafe_margin_s, max_wait_s
        self.state = "armed"

    def companion_down(self) -> bool:
        return self.state == "down"

    def tick(self, runner, vehicle, t):
        now = time.time()
        if self.state == "armed" and t >= self.at_s:
            proc = runner.proc
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                self.notes.append("companion already gone at the kill")
            proc.wait(timeout=5.0)
            self.marks["kill"] = now
            runner.event("fault_kill", pid=proc.pid)
            self.state = "down"
            # Keep the cut log of the killed companion; the restart (same command line) writes a new one.
            log = runner.out / "flight.mcap"
            if log.exists():
                log.rename(runner.out / "flight.killed.mcap")
        elif self.state == "down":
            snap = vehicle.snapshot()
            main = decode_custom_mode(snap.custom_mode)[0] if snap is not None else None
            if "failsafe_seen" not in self.marks and main is not None and main != MAIN_OFFBOARD:
                self.marks["failsafe_seen"] = now
            due = self.marks.get("failsafe_seen", math.inf) + self.restart_after_s
            if now >= min(due, self.marks["kill"] + self.max_wait_s):
                runner.proc = runner._start_companion(runner.companion_log)
                self.marks["restart"] = time.time()
                runner.event("fault_restart", pid=runner.proc.pid)
                self.state = "restarted"

    def report(self, runner, result):
        out = self._base(runner, result)
        kill = self.marks.get("kill")
        if kill is None:
            out["why"] = ["fault never injected"]
            out["pass"] = False
            return out
        truth = [s for s in runner.truth if s.stamp >= kill]
        modes = _main_modes(truth)
        sp_before = [s.stamp for s in runner.setpoints if s.stamp <= kill]
        last_sp = sp_before[-1] if sp_before else None
        fs = next((s.stamp for s, m in zip(truth, modes) if m != MAIN_OFFBOARD), None)
        fs_mode = next((int(m) for m in modes if m != MAIN_OFFBOARD), None)
        back = next((s.stamp for s, m in zip(truth, modes) if fs is not None and s.stamp > fs and m == MAIN_OFFBOARD and s.armed), None)
        restart = self.marks.get("restart")
        log = CompanionLog(runner.out / "flight.mcap")
        follow_t = log.first_plan_after(back) if back is not None else None
        landed = any(s.landed for s in truth)
        min_alt = min((-s.pos[2] + runner.scene.home_enu[2] for s in truth), default=None)
        arms = [c for _, c in log.commands() if c == "Arm"]
        hold = _collisions(runner, kill, back if back is not None else runner.wall_zero + runner.scene.duration)
        z = runner.wall_zero
        out.update({
            "failsafe_delay_s": _r(fs - kill) if fs else None,
            "failsafe_after_last_setpoint_s": _r(fs - last_sp) if fs and last_sp else None,
            "failsafe_mode": {MAIN_POSCTL: "POSCTL"}.get(fs_mode, fs_mode),
            "restart_t_s": _r(restart - z) if restart else None,
            "offboard_back_after_kill_s": _r(back - kill) if back else None,
            "offboard_back_after_restart_s": _r(back - restart) if back and restart else None,
            "follow_after_restart_s": _r(follow_t - restart) if follow_t and restart else None,
            "follow_t_s": _r(follow_t - z) if follow_t else None,
            "landed": landed, "min_altitude_m": _r(min_alt), "arm_commands_after_restart": len(arms),
            "hold_collisions": hold["collisions"], "hold_min_clearance_m": hold["min_clearance_m"],
            "target_distance_at_offboard_m": _r(_target_distance(runner, back)),
            "target_distance_at_end_m": _r((result.get("metrics") or {}).get("final_distance_m")),
            "restarted_phases": [p[2] for p in log.phases()],
        })
        com_of_loss = com_of_loss_t()
        return self._verdict(out, {
            "failsafe_in_time": fs is not None and fs - kill <= com_of_loss + self.failsafe_margin_s,
            "no_collision_in_hold": hold["collisions"] == 0,
            "never_landed": not landed,
            "offboard_reentered": back is not None,
            "following_resumed": follow_t is not None and follow_t <= z + runner.scene.duration,
            "no_arm_after_restart": not arms,
        })


class LinkDrop(Fault):
    name = "link-drop"

    def __init__(self, at_s=8.0, duration_s=3.0, offboard_bound_s=3.0, follow_bound_s=5.0):
        super().__init__(at_s)
        self.duration_s, self.offboard_bound_s, self.follow_bound_s = duration_s, offboard_bound_s, follow_bound_s

    def tick(self, runner, vehicle, t):
        if "drop" not in self.marks and t >= self.at_s:
            vehicle.set_link_blackout(True)
            self.marks["drop"] = time.time()
            runner.event("fault_link_drop", seconds=self.duration_s)
        elif "drop" in self.marks and "restore" not in self.marks and time.time() >= self.marks["drop"] + self.duration_s:
            vehicle.set_link_blackout(False)
            self.marks["restore"] = time.time()
            runner.event("fault_link_restore", dropped=vehicle.blackout_counts())
            self.dropped = vehicle.blackout_counts()

    def report(self, runner, result):
        out = self._base(runner, result)
        drop, restore = self.marks.get("drop"), self.marks.get("restore")
        if drop is None or restore is None:
            return {**out, "pass": False, "why": ["fault never injected"]}
        truth = [s for s in runner.truth if s.stamp >= drop]
        modes = _main_modes(truth)
        fs = next((s.stamp for s, m in zip(truth, modes) if m != MAIN_OFFBOARD), None)
        back = next((s.stamp for s, m in zip(truth, modes) if s.stamp >= restore and m == MAIN_OFFBOARD and s.armed
                     and (fs is not None and s.stamp > fs)), None)
        log = CompanionLog(runner.out / "flight.mcap")
        ph = log.phases()
        lost = next((t for t, _, to in ph if to == "link_lost" and t >= drop), None)
        refollow = next((t for t, _, to in ph if to == "follow" and lost is not None and t > lost), None)
        follow_t = log.first_plan_after(refollow) if refollow else None
        c = log.counters()
        col = self._window_collisions(runner, drop, follow_t)
        out.update({
            "dropped_datagrams": getattr(self, "dropped", None),
            "failsafe_delay_s": _r(fs - drop) if fs else None,
            "loss_detected_after_s": _r(lost - drop) if lost else None,
            "offboard_back_after_restore_s": _r(back - restore) if back else None,
            "follow_after_restore_s": _r(follow_t - restore) if follow_t else None,
            "link_losses": c.get("link_losses"), "link_resumes": c.get("link_resumes"),
            "phases_after_drop": [to for t, _, to in ph if t >= drop],
            **col,
            "target_distance_at_end_m": _r((result.get("metrics") or {}).get("final_distance_m")),
        })
        return self._verdict(out, {
            "loss_logged": lost is not None and (c.get("link_losses") or 0) >= 1,
            "recovery_logged": (c.get("link_resumes") or 0) >= 1,
            "offboard_back_in_bound": back is not None and back - restore <= self.offboard_bound_s,
            "following_in_bound": follow_t is not None and follow_t - restore <= self.follow_bound_s,
            "no_collision_in_window": col["collisions"] == 0,
        })


class ZenohRestart(Fault):
    name = "zenoh-restart"

    def __init__(self, at_s=8.0, duration_s=1.0, resume_bound_s=2.0, stale_detect_s=1.0):
        super().__init__(at_s)
        self.duration_s, self.resume_bound_s, self.stale_detect_s = duration_s, resume_bound_s, stale_detect_s

    def tick(self, runner, vehicle, t):
        from .zenoh_io import open_session

        if "close" not in self.marks and t >= self.at_s:
            runner.sensors.detach()
            runner.session.close()
            self.marks["close"] = time.time()
            runner.event("fault_zenoh_close")
        elif "close" in self.marks and "reopen" not in self.marks and time.time() >= self.marks["close"] + self.duration_s:
            runner.session = open_session(listen=[runner.cfg.zenoh_endpoint])
            runner.sensors.attach(runner.session)
            self.marks["reopen"] = time.time()
            runner.event("fault_zenoh_reopen")

    def report(self, runner, result):
        out = self._base(runner, result)
        close, reopen = self.marks.get("close"), self.marks.get("reopen")
        if close is None or reopen is None:
            return {**out, "pass": False, "why": ["fault never injected"]}
        log = CompanionLog(runner.out / "flight.mcap")
        track_back, cloud_back = _first(log.tracks, reopen), _first(log.clouds, reopen)
        resumed = max(track_back, cloud_back) if track_back and cloud_back else None
        # Hold from when the staleness must have been noticed until the inputs are back.
        window = [s for t, s in log.setpoints if close + self.stale_detect_s <= t <= (resumed or reopen)]
        not_hold = [s for s in window if s.get("source") != "hold"]
        follow_t = log.first_plan_after(resumed) if resumed else None
        col = self._window_collisions(runner, close, follow_t)
        out.update({
            "track_resume_s": _r(track_back - reopen) if track_back else None,
            "lidar_resume_s": _r(cloud_back - reopen) if cloud_back else None,
            "input_resume_s": _r(resumed - reopen) if resumed else None,
            "last_track_before_close_s": _r(close - max((t for t in log.tracks if t <= close), default=math.nan)),
            "hold_window_setpoints": len(window), "non_hold_in_window": len(not_hold),
            "follow_after_reopen_s": _r(follow_t - reopen) if follow_t else None,
            "dropped_while_closed": runner.sensors.dropped_detached if runner.sensors else None,
            **col,
        })
        return self._verdict(out, {
            "held_while_stale": len(window) > 0 and not not_hold,
            "inputs_resumed_in_bound": resumed is not None and resumed - reopen <= self.resume_bound_s,
            "no_collision_in_window": col["collisions"] == 0,
        })


class Flood(Fault):
    """Inputs at `rate_hz` (set through RunConfig by `configure`); samples the companion's RSS."""

    name = "flood"

    def __init__(self, rate_hz=100.0, p99_bound_s=0.075, rss_bound_mib=8.0, warmup_s=5.0, sample_s=0.25):
        super().__init__(0.0)
        self.rate_hz, self.p99_bound_s, self.rss_bound_mib = rate_hz, p99_bound_s, rss_bound_mib
        self.warmup_s, self.sample_s = warmup_s, sample_s
        self.rss: list[tuple[float, float]] = []     # (rollout t, MiB)
        self._next = -math.inf

    def configure(self, cfg) -> None:
        cfg.target_rate_hz = cfg.lidar_rate_hz = self.rate_hz

    def tick(self, runner, vehicle, t):
        if t >= self._next:
            self._next = t + self.sample_s
            mib = rss_mib(runner.proc.pid)
            if mib is not None:
                self.rss.append((t, mib))

    def report(self, runner, result):
        out = self._base(runner, result)
        z = runner.wall_zero
        st = np.array([s.stamp for s in runner.setpoints if z is not None and z <= s.stamp <= z + runner.scene.duration])
        dt = np.diff(st) if len(st) > 1 else np.array([])
        rss = np.array(self.rss) if self.rss else np.zeros((0, 2))
        warm = rss[rss[:, 0] <= self.warmup_s, 1] if len(rss) else []
        after = rss[rss[:, 0] >= self.warmup_s, 1] if len(rss) else []
        base = float(warm[-1]) if len(warm) else None
        growth = float(after.max() - base) if len(after) and base is not None else None
        sensors = result.get("sensors") or {}
        dur = runner.scene.duration
        out.update({
            "setpoints": int(len(st)),
            "interval_p50_s": _r(np.percentile(dt, 50), 4) if len(dt) else None,
            "interval_p99_s": _r(np.percentile(dt, 99), 4) if len(dt) else None,
            "interval_max_s": _r(dt.max(), 4) if len(dt) else None,
            "rss_warm_mib": _r(base, 1), "rss_peak_mib": _r(after.max(), 1) if len(after) else None,
            "rss_growth_mib": _r(growth, 1), "rss_samples": int(len(rss)),
            "rss_series_mib": [[_r(t, 2), _r(m, 1)] for t, m in rss[:: max(1, len(rss) // 40)]] if len(rss) else [],
            "sent_track": sensors.get("track"), "sent_lidar": sensors.get("lidar"),
            "lidar_cpu_s": sensors.get("lidar_cpu_s"),
        })
        log = CompanionLog(runner.out / "flight.mcap")
        c = log.counters()
        in_ep = lambda ts: sum(1 for t in ts if z <= t <= z + dur) / dur if z else None  # noqa: E731
        out.update({"lidar_rx_hz": _r(in_ep(log.clouds), 1), "track_rx_hz": _r(in_ep(log.tracks), 1),
                    "companion_tracks": c.get("tracks"), "companion_clouds": c.get("clouds"),
                    "companion_tick_overruns": c.get("tick_overruns")})
        return self._verdict(out, {
            "setpoint_p99_in_bound": len(dt) > 100 and float(np.percentile(dt, 99)) <= self.p99_bound_s,
            "rss_bounded": growth is not None and growth < self.rss_bound_mib,
        })


def rss_mib(pid: int):
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def com_of_loss_t() -> float:
    from .params import CommanderParams

    return CommanderParams().COM_OF_LOSS_T       # the internal autopilot's (PX4 default 1 s)


def make(name: str) -> Fault:
    return {"kill": KillRestart, "link-drop": LinkDrop, "zenoh-restart": ZenohRestart, "flood": Flood}[name]()


# ---- the sweep ------------------------------------------------------------------------------------
def run_one(scenario: str, episode: int, out: Path, *, companion: str, mission: Path, ports: tuple[int, int, int],
            ready_timeout_s: float = 60.0, autopilot: str = "internal", px4_build: str | None = None) -> dict:
    from .runner import RunConfig, Runner

    fault = make(scenario)
    mav, ap, zen = ports
    cfg = RunConfig(out=out, companion=companion, mission=mission, episode=episode, mavlink_port=mav,
                    autopilot_port=ap, zenoh_endpoint=f"tcp/127.0.0.1:{zen}", ready_timeout_s=ready_timeout_s,
                    autopilot=autopilot, px4_build=px4_build)
    if hasattr(fault, "configure"):
        fault.configure(cfg)
    result = Runner(cfg, faults=fault).run()
    rep = result.get("fault") or {"scenario": scenario, "pass": False, "why": [f"status {result.get('status')}"],
                                   "status": result.get("status"), "message": result.get("message")}
    rep["episode"] = episode
    return rep


SUMMARY_KEYS = {
    "kill": ["failsafe_delay_s", "offboard_back_after_restart_s", "follow_after_restart_s", "hold_min_clearance_m"],
    "link-drop": ["failsafe_delay_s", "loss_detected_after_s", "offboard_back_after_restore_s", "follow_after_restore_s"],
    "zenoh-restart": ["input_resume_s", "track_resume_s", "lidar_resume_s", "follow_after_reopen_s"],
    "flood": ["interval_p50_s", "interval_p99_s", "interval_max_s", "rss_growth_mib", "lidar_rx_hz", "track_rx_hz"],
}


def _stats(vals):
    v = [x for x in vals if x is not None]
    if not v:
        return None
    return {"n": len(v), "median": _r(float(np.median(v))), "min": _r(min(v)), "max": _r(max(v))}


def summarise(rows: list[dict]) -> dict:
    out = {}
    for sc in SCENARIOS:
        rs = [r for r in rows if r["scenario"] == sc]
        if not rs:
            continue
        out[sc] = {"runs": len(rs), "passes": sum(bool(r.get("pass")) for r in rs),
                   "failed": [{"episode": r["episode"], "why": r.get("why")} for r in rs if not r.get("pass")],
                   "episode_collisions": sum(1 for r in rs if r.get("episode_cr")),
                   "measured": {k: _stats([r.get(k) for r in rs]) for k in SUMMARY_KEYS[sc]}}
    return out


def write_summary(out: Path, rows: list[dict], meta: dict) -> dict:
    summary = summarise(rows)
    (out / "faults.json").write_text(json.dumps({"schema": "fafp.faults.v1", "meta": meta, "summary": summary,
                                                  "runs": rows}, indent=2))
    lines = ["# Fault injection in flight", "", f"`{meta.get('command', '')}`", "",
             "| scenario | passes / runs | measured (median [min, max] over runs) | failures |", "|---|---|---|---|"]
    for sc, s in summary.items():
        meas = "; ".join(f"{k} {v['median']} [{v['min']}, {v['max']}]" for k, v in s["measured"].items() if v)
        fails = "; ".join(f"ep {f['episode']}: {', '.join(f['why'] or [])}" for f in s["failed"]) or "—"
        lines.append(f"| {sc} | {s['passes']} / {s['runs']} | {meas} | {fails} |")
    lines += ["", "Per run: runs/<scenario>/ep_XX/fault.json (measurements), result.json, companion.log, flight.mcap."]
    (out / "faults.md").write_text("\n".join(lines) + "\n")
    return summary


def port_triple(base: tuple[int, int, int], k: int) -> tuple[int, int, int]:
    """Run k's ports: the base ports shifted by 3*(k % 30), so back-to-back flights never wait for the
    previous run's TCP TIME_WAIT (the runner's preflight refuses a busy Zenoh port)."""
    return tuple(p + 3 * (k % 30) for p in base)


def sweep(scenarios, reps: int, out: Path, *, companion: str, mission: Path, first_episode: int = 0,
          ports=(34540, 34640, 34740), command: str = "", autopilot: str = "internal",
          px4_build: str | None = None) -> dict:
    """`autopilot="px4"`: every run starts a fresh real PX4 (the caller is already in a private network
    namespace); link-drop needs the emulator's link blackout and is refused there."""
    if autopilot == "px4" and "link-drop" in scenarios:
        raise ValueError("link-drop cuts the emulated autopilot's own link; with real PX4 use kill, zenoh-restart or flood")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(sc, first_episode + i) for sc in scenarios for i in range(reps)]
    rows, t_start, done_here = [], time.time(), 0
    for k, (sc, ep) in enumerate(jobs, 1):
        d = out / "runs" / sc / f"ep_{ep:02d}"
        f = d / "fault.json"
        if f.exists():
            rows.append(json.loads(f.read_text()))
            print(f"[{k}/{len(jobs)}] {sc} ep {ep}: {'PASS' if rows[-1].get('pass') else 'FAIL'} (kept)", flush=True)
            continue
        t0 = time.time()
        kw = {"companion": companion, "mission": mission, "autopilot": autopilot, "px4_build": px4_build}
        rep = run_one(sc, ep, d, ports=port_triple(ports, k), **kw)
        if rep.get("status") == "error" and "ports in use" in (rep.get("message") or ""):
            time.sleep(5.0)
            rep = run_one(sc, ep, d, ports=port_triple(ports, k + 15), **kw)
        d.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps(rep, indent=2))
        rows.append(rep)
        done_here += 1
        left = len(jobs) - k
        eta = (time.time() - t_start) / done_here * left
        keys = SUMMARY_KEYS[sc]
        meas = ", ".join(f"{key} {rep.get(key)}" for key in keys if key in rep)
        print(f"[{k}/{len(jobs)}] {sc} ep {ep}: {'PASS' if rep.get('pass') else 'FAIL ' + ','.join(rep.get('why') or [])}"
              f" ({time.time() - t0:.0f} s; {meas}) eta {eta / 60:.0f} min", flush=True)
        write_summary(out, rows, {"command": command, "companion": companion, "mission": str(mission), "reps": reps})
    return write_summary(out, rows, {"command": command, "companion": companion, "mission": str(mission), "reps": reps})
