"""The emulator against real PX4 on the same setpoint streams.

A companion flight log (`companion run --log`, MCAP) of a real PX4 flight holds what was streamed
(`/setpoint`, 20 Hz), when each plan was made (`/plan`) and how PX4 flew it (`/vehicle/local_position_ned`,
`/vehicle/attitude`).
`replay` flies that setpoint stream through the emulator's controller and JSBSim vehicle, offline and
faster than real time, from a hover at PX4's position when following began. The companion starts
every plan from the vehicle it flies, so a stream recorded behind PX4 carries PX4's own drift; the
replay removes it the same way: at each replan the rest of the stream is shifted by (emulator
position - PX4 position) at that instant, i.e. the same plans anchored on the emulated vehicle.
`compare` computes tracking.py's statistics for PX4 (against what PX4 received) and for the emulator
(against what the emulator received). `python -m sitl_harness calibrate LOG.mcap... --out DIR` writes
calibration.json, calibration.md (table) and calibration.png (per flight, PX4 beside the emulator).

A trace is a plain dict (JSON-serialisable): `sp_t, sp_pos, sp_vel, sp_acc, sp_yaw` (NED) and
`veh_t, veh_pos, veh_vel` (PX4's estimate, NED), `yaw_t, yaw` (PX4's heading, when logged) and `replans`
(plan start times), times in seconds
of PX4's own clock from the start of following, and `realtime_factor` (PX4 seconds per wall second).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .control import MulticopterController, Setpoint
from .frames import wrap_pi
from .params import Params
from .tracking import tracking_stats
from .vehicle import QuadFDM

HOVER_SETTLE_S = 8.0      # emulator take-off and settle before the stream starts


def load_flight(path) -> dict:
    """Trace of one companion flight log, from its `follow` phase to `stopping`."""
    from mcap.reader import make_reader

    from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame

    sp, veh, phases, plans, att = [], [], {}, [], []
    topics = ["/setpoint", "/vehicle/local_position_ned", "/vehicle/attitude", "/events", "/plan"]
    with open(path, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(topics=topics):
            if ch.topic == "/plan":
                pl = PosesInFrame()
                pl.ParseFromString(msg.data)
                plans.append(pl.timestamp.seconds + pl.timestamp.nanos * 1e-9)
                continue
            d = json.loads(msg.data)
            if ch.topic == "/setpoint":
                ned = d["ned"]
                # What was sent; logs that predate `ned.acceleration` sent the reference's (ENU) as is.
                a = ned.get("acceleration") or [d["acceleration"][1], d["acceleration"][0], -d["acceleration"][2]]
                sp.append((d["stamp"], *ned["position"], *ned["velocity"], *a, ned["yaw"]))
            elif ch.topic == "/vehicle/attitude":
                att.append((d["stamp"], d["yaw"]))
            elif ch.topic == "/events":
                if d.get("event") == "phase":
                    phases.setdefault(d["to"], d["stamp"])
            else:
                veh.append((d["stamp"], d["x"], d["y"], d["z"], d["vx"], d["vy"], d["vz"], d.get("time_boot_ms")))
    if "follow" not in phases:
        raise ValueError(f"{path}: the flight never reached the follow phase")
    t0 = phases["follow"]
    t1 = phases.get("stopping", math.inf)
    sp = np.array([s for s in sp if t0 <= s[0] <= t1])
    veh = [v for v in veh if t0 - 0.5 <= v[0] <= t1]
    if len(sp) < 10 or len(veh) < 10:
        raise ValueError(f"{path}: too few setpoints ({len(sp)}) or positions ({len(veh)}) while following")
    # PX4 flies in its own clock. SITL on a busy machine runs slower than the wall clock, and the
    # stream, stamped on the wall, then reaches PX4 faster than its velocities say. Every time is put
    # on PX4's clock (time_boot_ms against the stamps), so the comparison measures control, not CPU.
    wall = np.array([v[0] for v in veh])
    boot = np.array([np.nan if v[7] is None else v[7] * 1e-3 for v in veh])
    known = np.isfinite(boot)
    rtf = None
    if known.sum() >= 2 and np.ptp(wall[known]) > 0:
        w, b = wall[known], boot[known]
        rtf = float((b[-1] - b[0]) / (w[-1] - w[0]))
        clock = lambda t: np.interp(np.asarray(t, dtype=float), w, b) + (np.asarray(t, dtype=float) - np.clip(t, w[0], w[-1])) * rtf
    else:
        clock = lambda t: np.asarray(t, dtype=float)
    veh = np.array([v[:7] for v in veh])
    c0 = float(clock(t0))
    att = np.array([a for a in att if t0 - 0.5 <= a[0] <= t1]).reshape(-1, 2)
    return {"yaw_t": (clock(att[:, 0]) - c0).tolist(), "yaw": att[:, 1].tolist(),
            "name": Path(path).name.split(".")[0], "sp_t": (clock(sp[:, 0]) - c0).tolist(), "sp_pos": sp[:, 1:4].tolist(),
            "sp_vel": sp[:, 4:7].tolist(), "sp_acc": sp[:, 7:10].tolist(), "sp_yaw": sp[:, 10].tolist(),
            "veh_t": (clock(veh[:, 0]) - c0).tolist(), "veh_pos": veh[:, 1:4].tolist(), "veh_vel": veh[:, 4:7].tolist(),
            "replans": [float(clock(t)) - c0 for t in plans if t0 <= t <= t1], "realtime_factor": rtf}


def replay(trace: dict, params: Params | None = None, record_hz: float = 50.0) -> dict:
    """Fly the trace's setpoint stream, re-anchored at each replan, through the emulator; returns the
    emulator's `veh_t, veh_pos, veh_vel` and the stream it received (`sp_t, sp_pos, sp_vel, sp_acc`)."""
    params = params or Params()
    sp_t = np.asarray(trace["sp_t"])
    sp_pos, sp_vel, sp_acc = (np.asarray(trace[k]) for k in ("sp_pos", "sp_vel", "sp_acc"))
    sp_yaw = np.asarray(trace["sp_yaw"])
    start = np.asarray(trace["veh_pos"])[int(np.searchsorted(trace["veh_t"], 0.0).clip(0, len(trace["veh_t"]) - 1))]
    offset = np.array([start[0], start[1], 0.0])     # the FDM boots at (0, 0); fly the stream shifted
    fdm = QuadFDM(params, yaw_ned=float(sp_yaw[0]))
    ctl = MulticopterController(params.control, params.airframe)
    dt = fdm.dt
    hold = Setpoint.hold((0.0, 0.0, start[2]), float(sp_yaw[0]))
    state = fdm.state()
    for _ in range(int(HOVER_SETTLE_S / dt)):
        fdm.step(ctl.update(state, hold, dt, armed=True, idle=False))
        state = fdm.state()
    veh_t, veh_pos = np.asarray(trace["veh_t"]), np.asarray(trace["veh_pos"])
    replans = sorted(trace.get("replans", []))
    anchor = np.zeros(3)          # emulator - PX4 at the latest replan
    out_t, out_p, out_v, out_yaw, got = [], [], [], [], np.zeros((len(sp_t), 3))
    every = max(1, int(round(1.0 / (record_hz * dt))))
    n = int(math.ceil(sp_t[-1] / dt))
    j, r = -1, 0
    for k in range(n + 1):
        t = k * dt
        while r < len(replans) and replans[r] <= t:
            px4 = np.array([np.interp(replans[r], veh_t, veh_pos[:, i]) for i in range(3)])
            anchor = state.pos + offset - px4
            r += 1
        while j + 1 < len(sp_t) and sp_t[j + 1] <= t:
            j += 1
            got[j] = sp_pos[j] + anchor
        if j >= 0:
            sp = Setpoint(pos=got[j] - offset, vel=sp_vel[j].copy(), acc=sp_acc[j].copy(), yaw=float(sp_yaw[j]))
        else:
            sp = hold
        if k % every == 0:
            out_t.append(t)
            out_p.append(state.pos + offset)
            out_v.append(state.vel.copy())
            out_yaw.append(float(state.euler[2]))
        fdm.step(ctl.update(state, sp, dt, armed=True, idle=False))
        state = fdm.state()
    return {"veh_t": out_t, "veh_pos": np.array(out_p).tolist(), "veh_vel": np.array(out_v).tolist(),
            "yaw_t": out_t, "yaw": out_yaw, "sp_t": trace["sp_t"], "sp_pos": got.tolist(), "sp_vel": trace["sp_vel"],
            "sp_acc": trace["sp_acc"], "sp_yaw": trace["sp_yaw"]}


def stats(run: dict) -> dict:
    """tracking.py's statistics of one record holding a setpoint stream and a vehicle track, and the
    heading error's p95 (degrees; NaN without a heading log)."""
    s = tracking_stats(run["sp_t"], run["sp_pos"], run["sp_vel"], run["sp_acc"],
                       run["veh_t"], run["veh_pos"], run["veh_vel"])
    s["p95_yaw_error_deg"] = yaw_error_p95(run.get("sp_t"), run.get("sp_yaw"), run.get("yaw_t"), run.get("yaw"))
    return s


def yaw_error_p95(sp_t, sp_yaw, yaw_t, yaw) -> float:
    """p95 of |heading setpoint held at the time − heading| in degrees, over the stream's span."""
    if not sp_t or not sp_yaw or not yaw_t or not yaw:
        return float("nan")
    sp_t, sp_yaw, yaw_t, yaw = (np.asarray(v, dtype=float) for v in (sp_t, sp_yaw, yaw_t, yaw))
    inside = (yaw_t >= sp_t[0]) & (yaw_t <= sp_t[-1])
    if inside.sum() < 10:
        return float("nan")
    held = sp_yaw[np.searchsorted(sp_t, yaw_t[inside], side="right") - 1]
    err = wrap_pi(held - yaw[inside])
    return float(np.degrees(np.percentile(np.abs(err), 95)))


def compare(trace: dict, params: Params | None = None) -> dict:
    emu = replay(trace, params)
    return {"name": trace["name"], "px4": stats(trace), "emulator": stats(emu), "emulator_track": emu, "trace": trace}


KEYS = ("reference_rmse_m", "p95_turn_error_m", "p95_error_m", "lag_s", "p95_cross_track_m", "overshoot_m",
        "speed_ratio", "p95_yaw_error_deg")


def report(rows: list[dict], out: Path, command: str) -> dict:
    """calibration.json / .md / .png for a list of `compare` results."""
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for k in KEYS:
        px4 = np.array([r["px4"][k] for r in rows])
        emu = np.array([r["emulator"][k] for r in rows])
        ok = np.isfinite(px4) & np.isfinite(emu)
        if not ok.any():
            summary[k] = {"px4_mean": float("nan"), "emulator_mean": float("nan"), "ratio_of_means": float("nan")}
            continue
        summary[k] = {"px4_mean": float(px4[ok].mean()), "emulator_mean": float(emu[ok].mean()),
                      "ratio_of_means": float(emu[ok].mean() / px4[ok].mean()) if px4[ok].mean() else float("nan")}
    doc = {"command": command, "clock": "px4",
           "flights": [{**{k: r[k] for k in ("name", "px4", "emulator")},
                        "px4_realtime_factor": r.get("trace", {}).get("realtime_factor")} for r in rows],
           "summary": summary}
    (out / "calibration.json").write_text(json.dumps(doc, indent=2))
    lines = [f"Emulator vs real PX4 on the same setpoint streams (`{command}`).", "",
             "| flight | ref RMSE PX4 / emu (m) | p95 turn error PX4 / emu (m) | lag PX4 / emu (s) | "
             "p95 cross-track PX4 / emu (m) | speed ratio PX4 / emu | p95 heading error PX4 / emu (°) | "
             "PX4 real-time factor |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p, e = r["px4"], r["emulator"]
        lines.append(f"| {r['name']} | {p['reference_rmse_m']:.2f} / {e['reference_rmse_m']:.2f} | "
                     f"{p['p95_turn_error_m']:.2f} / {e['p95_turn_error_m']:.2f} | {p['lag_s']:.2f} / {e['lag_s']:.2f} | "
                     f"{p['p95_cross_track_m']:.2f} / {e['p95_cross_track_m']:.2f} | "
                     f"{p['speed_ratio']:.2f} / {e['speed_ratio']:.2f} | "
                     f"{p['p95_yaw_error_deg']:.0f} / {e['p95_yaw_error_deg']:.0f} | {_rtf(r)} |")
    s = summary
    lines.append(f"| **mean** | {s['reference_rmse_m']['px4_mean']:.2f} / {s['reference_rmse_m']['emulator_mean']:.2f} | "
                 f"{s['p95_turn_error_m']['px4_mean']:.2f} / {s['p95_turn_error_m']['emulator_mean']:.2f} | "
                 f"{s['lag_s']['px4_mean']:.2f} / {s['lag_s']['emulator_mean']:.2f} | "
                 f"{s['p95_cross_track_m']['px4_mean']:.2f} / {s['p95_cross_track_m']['emulator_mean']:.2f} | "
                 f"{s['speed_ratio']['px4_mean']:.2f} / {s['speed_ratio']['emulator_mean']:.2f} | "
                 f"{s['p95_yaw_error_deg']['px4_mean']:.0f} / {s['p95_yaw_error_deg']['emulator_mean']:.0f} | |")
    lines += ["", "Emulator / PX4 ratio of the means: " + ", ".join(
        f"{k} {v['ratio_of_means']:.2f}" for k, v in summary.items())]
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    _plot(rows, out / "calibration.png")
    return doc


def _rtf(row: dict) -> str:
    r = row.get("trace", {}).get("realtime_factor")
    return "—" if r is None else f"{r:.2f}"


def _plot(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    x = np.arange(len(rows))
    for ax, k, label in ((axes[0], "reference_rmse_m", "reference RMSE (m)"),
                         (axes[1], "p95_turn_error_m", "p95 tracking error in turns (m)")):
        ax.bar(x - 0.2, [r["px4"][k] for r in rows], 0.4, label="real PX4 v1.16 SIH")
        ax.bar(x + 0.2, [r["emulator"][k] for r in rows], 0.4, label="emulator")
        ax.set_xticks(x, [r["name"].replace("fcitl_", "").replace("_flight", "") for r in rows], rotation=60,
                      ha="right", fontsize=7)
        ax.set_title(label)
        ax.legend(fontsize=8)
    worst = max(rows, key=lambda r: r["px4"]["reference_rmse_m"])
    ax = axes[2]
    tr = worst["trace"]
    sp = np.asarray(tr["sp_pos"])
    ax.plot(sp[:, 1], sp[:, 0], "k-", lw=1, label="setpoint to PX4")
    vp = np.asarray(tr["veh_pos"])
    ax.plot(vp[:, 1], vp[:, 0], "-", lw=1.2, label="real PX4")
    ep = np.asarray(worst["emulator_track"]["veh_pos"])
    ax.plot(ep[:, 1], ep[:, 0], "-", lw=1.2, label="emulator")
    ax.set_aspect("equal")
    ax.set_title(f"{worst['name']} (largest PX4 RMSE), top view NED")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
