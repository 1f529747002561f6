"""A minimal stand-in companion speaking the same interfaces as the Rust one (for harness tests
and as a worked example of the protocol). It does not avoid obstacles.

    python -m sitl_harness.reference_companion run --scene S --mavlink udpin:127.0.0.1:14540 \
        --zenoh-connect tcp/127.0.0.1:7447 --prefix fafp/uav0 --out DIR [--die-after S]

Protocol, as the harness expects from any companion:
1. bind the MAVLink port, wait for the autopilot's HEARTBEAT (it replies to the sender);
2. stream SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED, type_mask 0x09F8) at 20 Hz at the start
   position and flight altitude; after >= 1 s, arm (400) and request OFFBOARD (176, 1, 6);
3. trust the heartbeat's custom_mode, not the first COMMAND_ACK; retry the request until it shows;
4. follow `<prefix>/target/track` (here: chase the target's position, `standoff` m behind it).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time

import numpy as np

from .frames import enu_to_ned, yaw_enu_to_ned
from .px4_modes import MAIN_OFFBOARD, decode_custom_mode
from .scene import load_scene
from .zenoh_io import open_session

MASK_POS_YAW = 0x09F8


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["run"])
    p.add_argument("--scene", required=True)
    p.add_argument("--mavlink", required=True)
    p.add_argument("--arm", action="store_true",
                   help="accepted as `companion run` takes it; this reference companion always arms the vehicle")
    p.add_argument("--zenoh-connect", required=True)
    p.add_argument("--prefix", default="fafp/uav0")
    p.add_argument("--out", default=".")
    p.add_argument("--standoff", type=float, default=2.0)
    p.add_argument("--die-after", type=float, default=0.0, help="exit(3) this many s after the first target sample")
    a = p.parse_args(argv)

    from pymavlink import mavutil

    scene = load_scene(a.scene)
    home = scene.home_enu
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    conn = mavutil.mavlink_connection(a.mavlink, source_system=191, source_component=191, dialect="common")
    track = {"pos": None, "vel": None, "first": None}
    session = open_session(connect=[a.zenoh_connect])

    def on_track(sample):
        doc = json.loads(sample.payload.to_bytes())
        track["pos"], track["vel"] = np.array(doc["position"]), np.array(doc["velocity"])
        if track["first"] is None:
            track["first"] = time.time()

    sub = session.declare_subscriber(f"{a.prefix}/target/track", on_track)
    goal = np.array([scene.uav_start[0], scene.uav_start[1], scene.flight_altitude])
    yaw = scene.uav_start_yaw
    hb = None
    pos_ned = None
    t_start = time.time()
    last_sp = last_req = 0.0
    try:
        while not stop.is_set():
            now = time.time()
            while (msg := conn.recv_match(blocking=False)) is not None:
                kind = msg.get_type()
                if kind == "HEARTBEAT" and msg.autopilot == 12:
                    hb = msg
                elif kind == "LOCAL_POSITION_NED":
                    pos_ned = np.array([msg.x, msg.y, msg.z])
            if a.die_after > 0 and track["first"] is not None and now - track["first"] > a.die_after:
                print("reference companion: dying on purpose", flush=True)
                return 3
            if track["pos"] is not None:
                tp, tv = track["pos"], track["vel"]
                vh = np.array([tv[0], tv[1], 0.0])
                n = np.linalg.norm(vh)
                goal = tp - (a.standoff * vh / n if n > 0.1 else 0.0)
                goal[2] = scene.flight_altitude
                if pos_ned is not None:
                    here = np.array([pos_ned[1], pos_ned[0], -pos_ned[2]]) + home
                    d = tp - here
                    if math.hypot(d[0], d[1]) > 0.5:
                        yaw = math.atan2(d[1], d[0])
            if hb is not None and now - last_sp >= 0.05:
                last_sp = now
                sp = enu_to_ned(goal, home)
                conn.mav.set_position_target_local_ned_send(
                    int((now - t_start) * 1000), hb.get_srcSystem(), hb.get_srcComponent(), 1, MASK_POS_YAW,
                    *map(float, sp), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_enu_to_ned(yaw), 0.0)
            if hb is not None and now - t_start > 1.5 and now - last_req > 1.0:
                main_mode, _ = decode_custom_mode(hb.custom_mode)
                armed = bool(hb.base_mode & 128)
                if not armed:
                    last_req = now
                    conn.mav.command_long_send(hb.get_srcSystem(), 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                elif main_mode != MAIN_OFFBOARD:
                    last_req = now
                    conn.mav.command_long_send(hb.get_srcSystem(), 1, 176, 0, 1, MAIN_OFFBOARD, 0, 0, 0, 0, 0)
            time.sleep(0.01)
    finally:
        sub.undeclare()
        session.close()
        conn.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
