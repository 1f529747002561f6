"""CLI: `python -m sitl_harness run ...` (scenario runner) and `python -m sitl_harness autopilot ...`
(the PX4-compatible emulator on its own, e.g. to fly it with QGroundControl or MAVSDK)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from .runner import COMPANION_CMD, SCENE_CMD, RunConfig, Runner


def px4_setup(a) -> int | None:
    """`--autopilot px4`: check the build, then move this process into a private network namespace
    (before any socket or thread exists). Returns an exit status on failure."""
    if getattr(a, "autopilot", None) != "px4":
        return None
    from .px4_sitl import Px4Error, enter_private_netns, only_loopback, resolve_build
    try:
        a.px4_build = str(resolve_build(a.px4_build))
        if not only_loopback():
            enter_private_netns()
    except Px4Error as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return None


def estimator_error(flag: bool | None, autopilot: str) -> bool:
    """`run`'s estimator model: as asked, else on for the internal autopilot (real PX4 has its own)."""
    return (autopilot == "internal") if flag is None else flag


def _run(a) -> int:
    if (rc := px4_setup(a)) is not None:
        return rc
    cfg = RunConfig(out=Path(a.out), companion=a.companion or "", mission=a.mission, episode=a.episode,
                    scene=a.scene, scene_cmd=a.scene_cmd, companion_cmd=a.companion_cmd,
                    companion_args=a.companion_arg, autopilot=a.autopilot, px4_build=a.px4_build,
                    mavlink_url=a.mavlink,
                    mavlink_port=a.mavlink_port, mavlink_link=a.mavlink_link, autopilot_port=a.autopilot_port,
                    zenoh_endpoint=a.zenoh,
                    prefix=a.prefix, profile=a.profile, target_rate_hz=a.target_rate,
                    lidar_rate_hz=a.lidar_rate, target_latency_s=a.target_latency,
                    lidar_latency_s=a.lidar_latency,
                    ready_timeout_s=a.ready_timeout, seed=a.seed, mavlink_signing_key=a.mavlink_signing_key,
                    estimator_error=estimator_error(a.estimator_error, a.autopilot))
    result = Runner(cfg).run()
    m = result.get("metrics") or {}
    summary = {k: m.get(k) for k in ("reference_rmse_m", "target_rmse_m", "cr", "stt@8", "str@8")} if m else {}
    print(json.dumps({"status": result["status"], "message": result["message"], **summary}))
    return 0 if result["status"] == "ok" else 1


def _faults(a) -> int:
    from .faults import SCENARIOS, sweep

    scenarios = list(SCENARIOS) if a.scenario == "all" else [a.scenario]
    if a.autopilot == "px4":
        scenarios = [s for s in scenarios if s != "link-drop"] if a.scenario == "all" else scenarios
        if scenarios == ["link-drop"]:
            print("error: link-drop cuts the emulated autopilot's own link; with --autopilot px4 use kill, "
                  "zenoh-restart or flood", file=sys.stderr)
            return 2
    if (rc := px4_setup(a)) is not None:
        return rc
    command = "python -m sitl_harness " + " ".join(a.argv)
    summary = sweep(scenarios, a.reps, Path(a.out), companion=a.companion, mission=a.mission,
                    first_episode=a.first_episode, ports=(a.mavlink_port, a.autopilot_port, a.zenoh_port),
                    command=command, autopilot=a.autopilot, px4_build=a.px4_build)
    for sc, s in summary.items():
        print(f"{sc}: {s['passes']} / {s['runs']} passed")
    return 0 if all(s["passes"] == s["runs"] for s in summary.values()) else 1


def _calibrate(a) -> int:
    from .calibration import compare, load_flight, report

    files = []
    for p in a.logs:
        p = Path(p)
        files += sorted(p.rglob("*flight.mcap")) if p.is_dir() else [p]   # companion logs, not truth.mcap
    if not files:
        print("error: no flight logs (*.mcap) given", file=sys.stderr)
        return 2
    rows = []
    for i, f in enumerate(files, 1):
        try:
            trace = load_flight(f)
        except (OSError, ValueError, KeyError) as e:
            print(f"error: {f}: {e}", file=sys.stderr)
            return 2
        rows.append(compare(trace))
        p, e = rows[-1]["px4"], rows[-1]["emulator"]
        print(f"[{i}/{len(files)}] {trace['name']}: reference RMSE PX4 {p['reference_rmse_m']:.2f} m, emulator "
              f"{e['reference_rmse_m']:.2f} m; p95 turn error {p['p95_turn_error_m']:.2f} / {e['p95_turn_error_m']:.2f} m",
              flush=True)
    doc = report(rows, Path(a.out), "python -m sitl_harness " + " ".join(a.argv))
    print((Path(a.out) / "calibration.md").read_text())
    return 0 if doc["flights"] else 1


def _autopilot(a) -> int:
    from .autopilot import Autopilot
    from .peer_record import PeerRecord
    from .mavlink_link import SigningKeyError, load_signing_key

    key = None
    if a.mavlink_signing_key:
        try:
            key = load_signing_key(a.mavlink_signing_key, "--mavlink-signing-key")
        except SigningKeyError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    gcs = (("127.0.0.1", a.gcs_bind), ("127.0.0.1", a.gcs_port)) if a.gcs_port else None
    record = PeerRecord() if a.record else None
    # SIGTERM ends the run as Ctrl-C does, so the record is written either way.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    ap = Autopilot(bind=("127.0.0.1", a.bind), remote=("127.0.0.1", a.remote), gcs=gcs, signing_key=key,
                   record=record).start()
    print(f"autopilot: bound udp {ap.port}, sending to 127.0.0.1:{a.remote}"
          + (f", GCS link {a.gcs_bind} -> {a.gcs_port}" if gcs else "")
          + (", MAVLink 2 signing required" if key else ""), flush=True)
    try:
        end = time.time() + a.duration if a.duration > 0 else float("inf")
        while time.time() < end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        ap.stop()
        if record is not None:
            record.write(a.record)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sitl_harness")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="fly one episode and write DIR/result.json, truth.mcap, top_view.png")
    r.add_argument("--mission", type=Path, help="mission TOML (passed to `companion scene`)")
    r.add_argument("--episode", type=int, default=0)
    r.add_argument("--companion", help="path of the companion binary")
    r.add_argument("--out", required=True)
    r.add_argument("--scene", type=Path, help="use this scene JSON instead of running `companion scene`")
    r.add_argument("--scene-cmd", default=SCENE_CMD, help="template, default: %(default)s")
    r.add_argument("--companion-cmd", default=COMPANION_CMD, help="template, default: %(default)s")
    r.add_argument("--companion-arg", action="append", default=[], help="extra argument appended (repeatable)")
    r.add_argument("--autopilot", choices=["internal", "px4", "external"], default="internal",
                   help="internal: the PX4-compatible emulator (JSBSim SIH quad); px4: start real PX4 SITL "
                        "(SIH quadrotor) from --px4-build for this run, in a private network namespace; "
                        "external: a PX4 you started yourself (telemetry from --mavlink)")
    r.add_argument("--px4-build", default=None, metavar="DIR",
                   help="px4 mode: PX4 build directory holding bin/px4 and etc/ (default: $FAFP_PX4_BUILD)")
    r.add_argument("--mavlink", default="udpin:127.0.0.1:14550", help="external mode: PX4 telemetry URL")
    r.add_argument("--mavlink-port", type=int, default=14540, help="UDP port the autopilot sends to (companion binds it)")
    r.add_argument("--mavlink-link", choices=["udp", "serial"], default="udp",
                   help="the companion's MAVLink link: udp (udpin on --mavlink-port), or serial as on a vehicle "
                        "(a pseudo-terminal, serial:/dev/pts/N:921600, bridged to --mavlink-port)")
    r.add_argument("--autopilot-port", type=int, default=14580, help="UDP port the internal autopilot binds")
    r.add_argument("--zenoh", default="tcp/127.0.0.1:7447", help="Zenoh endpoint the harness listens on")
    r.add_argument("--prefix", default="fafp/uav0")
    r.add_argument("--profile", default="nominal", help="sensor profile: nominal, degraded (L2), l1-target-noise, l1-cloud, l1-mild")
    r.add_argument("--target-rate", type=float, default=10.0)
    r.add_argument("--lidar-rate", type=float, default=10.0)
    r.add_argument("--target-latency", type=float, default=0.0, help="s, delay before each target sample is sent")
    r.add_argument("--lidar-latency", type=float, default=0.0, help="s, delay before each lidar scan is sent")
    r.add_argument("--ready-timeout", type=float, default=60.0)
    r.add_argument("--seed", type=int, default=0)
    est = r.add_mutually_exclusive_group()
    est.add_argument("--estimator-error", dest="estimator_error", action="store_const", const=True, default=None,
                     help="internal autopilot: fly and report the state with PX4's EKF2 error (position bias + wander "
                          "and a velocity error at one of two levels, fitted to real PX4 SIH flights; "
                          "sitl_harness/estimator.py). The default for the internal autopilot")
    est.add_argument("--exact-estimate", dest="estimator_error", action="store_const", const=False,
                     help="internal autopilot: report the exact state instead (optimistic: through it the companion "
                          "touches far less often than through real PX4; docs/results/estimator_v2)")
    r.add_argument("--mavlink-signing-key", type=Path, metavar="FILE",
                   help="internal autopilot requires MAVLink 2 signing with this key (64 hex characters); "
                        "configure the companion with [mavlink] signing_key_file (e.g. --companion-arg --config ...)")
    r.set_defaults(fn=_run)
    fa = sub.add_parser("faults", help="fault injection in flight (docs/RELIABILITY.md): DIR/faults.json, faults.md")
    fa.add_argument("--scenario", choices=["kill", "link-drop", "zenoh-restart", "flood", "all"], default="all")
    fa.add_argument("--reps", type=int, default=20, help="runs per scenario, episodes first-episode.. (resumable)")
    fa.add_argument("--first-episode", type=int, default=0)
    fa.add_argument("--out", required=True)
    fa.add_argument("--companion", default="target/release/companion")
    fa.add_argument("--mission", type=Path, default=Path("mission_configs/fcitl_id_forest_medium.toml"))
    fa.add_argument("--mavlink-port", type=int, default=34540)
    fa.add_argument("--autopilot-port", type=int, default=34640)
    fa.add_argument("--zenoh-port", type=int, default=34740)
    fa.add_argument("--autopilot", choices=["internal", "px4"], default="internal",
                    help="px4: a fresh real PX4 SITL per run (link-drop is emulator-only)")
    fa.add_argument("--px4-build", default=None, metavar="DIR", help="PX4 build directory (default: $FAFP_PX4_BUILD)")
    fa.set_defaults(fn=_faults)
    ca = sub.add_parser("calibrate", help="the emulator against real PX4 on the setpoint streams of companion flight logs",
                        description="Replays the setpoint stream of each companion flight log (MCAP of a flight "
                                    "against real PX4) through the emulator and writes OUT/calibration.{json,md,png}: "
                                    "reference RMSE, p95 turn error, lag, cross-track error, speed ratio, side by side.")
    ca.add_argument("logs", nargs="+", help="companion flight logs (MCAP) or folders searched for *flight.mcap")
    ca.add_argument("--out", required=True)
    ca.set_defaults(fn=_calibrate)
    ap = sub.add_parser("autopilot", help="run the PX4-compatible emulator alone")
    ap.add_argument("--bind", type=int, default=14580)
    ap.add_argument("--remote", type=int, default=14540)
    ap.add_argument("--gcs-bind", type=int, default=18570)
    ap.add_argument("--gcs-port", type=int, default=0, help="also stream to this GCS port (PX4: 14550)")
    ap.add_argument("--duration", type=float, default=0.0, help="s, 0 = until Ctrl-C or SIGTERM")
    ap.add_argument("--record", type=Path, metavar="FILE",
                    help="at exit, write what the peer sent (setpoints with kernel receive stamps, commands, "
                         "heartbeats) and what was answered, as JSON (sitl_harness/peer_record.py)")
    ap.add_argument("--mavlink-signing-key", type=Path, metavar="FILE",
                    help="require MAVLink 2 signing with this key (file of 64 hex characters), as PX4 MAV_SIGN_CFG")
    ap.set_defaults(fn=_autopilot)
    a = p.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    return a.fn(a)


if __name__ == "__main__":
    sys.exit(main())
